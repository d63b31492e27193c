"""The closed-form Euler-Lagrange model of the RRP SCARA: the one place its formulas live::

    tau = M(q) qdd + C(q, qd) qd + G(q) - tau_passive(q, qd)

Every joint axis is vertical, so what acts on the hinges is each body's mass, the horizontal
position of its COM and its moment of inertia Izz about the vertical through the COM. In a
link's frame (x along the link, z up) link i's COM is at (x_i, y_i) = (c_i L_i, lateral_i);
the quill's at (L2 + x3, y3) in link 2's frame; a payload sits on the slide axis at (L2, 0).
With m3 = m_quill + m_payload, Izz3 = quill + payload inertia and the lumped constants::

    a   = I1 + m1 (x1^2 + y1^2) + I2 + m2 (L1^2 + x2^2 + y2^2) + Izz3 + m3 (L1^2 + L2^2) + e3
    d   = I2 + m2 (x2^2 + y2^2) + Izz3 + m3 L2^2 + e3,    e3 = m_quill (2 L2 x3 + x3^2 + y3^2)
    X2  = m2 x2 + m3 L2 + m_quill x3,   Y2 = m2 y2 + m_quill y3   (first moment about joint 2,
                                                                  in link 2's frame)
    b   = L1 X2,   by = L1 Y2
    S1  = m1 x1 + (m2 + m3) L1,  S1y = m1 y1,   S2 = X2,  S2y = Y2   (first moments)

the model is (arm_i: the reflected rotor inertia, ``ScaraParams.armature``)::

    f = b cos t2 - by sin t2,   h = -df/dt2 = b sin t2 + by cos t2
    M11 = a + arm1 + 2 f,  M12 = d + f,  M22 = d + arm2,  M33 = m3 + arm3  (M13 = M23 = 0)
    C = [[-h qd2, -h (qd1 + qd2), 0], [h qd1, 0, 0], [0, 0, 0]]
    G = -sum_k m_k J_ck^T g:
        G2 = g_x (S2 s12 + S2y c12) - g_y (S2 c12 - S2y s12)
        G1 = g_x (S1 s1 + S1y c1) - g_y (S1 c1 - S1y s1) + G2,     G3 = m3 g_z
    tau_passive_i = -K_i (q_i - q_ref_i) - D_i qd_i          (MuJoCo's ``qfrc_passive``)

(on the links' axes, y_i = x3 = y3 = 0, by, S1y and S2y vanish and this is the paper's
model.) The products of inertia and the horizontal moments do not appear: their torques are
about horizontal axes, which the bearings carry; nor do the COMs' heights (gravity's
horizontal part acts on the horizontal COM positions only, its vertical part on the quill
only). C comes from the Christoffel symbols, so Mdot - 2C is skew. Every consumer evaluates
the model through the kernels below: the numpy API (:mod:`scara_mj.model.dynamics`), the SDRE
kernel and the compiled simulation loop. They are numba functions (``cache=True``); without
numba the same code runs as Python.

The packed layout
-----------------
:func:`pack` turns a :class:`~scara_mj.model.params.ScaraParams` into one float64 array of
``N_CONSTANTS`` entries, the layout every kernel reads (index constants below):

=========  =====  =====================================================
name       index  meaning
=========  =====  =====================================================
M11C       0      a + arm1 (M11 without its cos t2 term), kg m^2
B          1      b, kg m^2
D          2      d (M12 without its cos t2 term), kg m^2
M22        3      d + arm2, kg m^2
M33        4      m3 + arm3, kg
M3         5      m3 (quill + payload: the mass gravity acts on), kg
S1, S2     6, 7   first moments, kg m
GX..GZ     8-10   gravity vector, m/s^2
K          11-13  joint stiffness (N m/rad, N m/rad, N/m)
QREF       14-16  spring reference positions
DAMP       17-19  viscous damping (N m s/rad, N m s/rad, N s/m)
FRIC       20-22  Coulomb friction levels (``frictionloss``; MuJoCo only, not in M, C, G)
BY         23     by (the sin t2 part of M12), kg m^2
S1Y, S2Y   24-25  lateral first moments, kg m
=========  =====  =====================================================
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .._numba import njit
from .params import ScaraParams

__all__ = [
    "N_CONSTANTS",
    "LAYOUT",
    "M11C",
    "B",
    "D",
    "M22",
    "M33",
    "M3",
    "S1",
    "S2",
    "GX",
    "GY",
    "GZ",
    "K",
    "QREF",
    "DAMP",
    "FRIC",
    "BY",
    "S1Y",
    "S2Y",
    "N_TERMS",
    "pack",
    "mass_entries",
    "coriolis_entries",
    "gravity_entries",
    "passive_entry",
    "mass_dot_entries",
    "mass_matrix_into",
    "mass_matrix_dot_into",
    "coriolis_matrix_into",
    "gravity_into",
    "passive_into",
    "terms_into",
    "bias_jacobians_into",
    "mass_derivative_t2_into",
    "regressor_columns",
]

M11C, B, D, M22, M33, M3, S1, S2, GX, GY, GZ = range(11)
K, QREF, DAMP, FRIC = 11, 14, 17, 20  # first index of each 3-vector
BY, S1Y, S2Y = 23, 24, 25  # after the rest: the older indices keep their places
N_CONSTANTS = 26
LAYOUT = (
    "M11c",
    "b",
    "d",
    "M22",
    "M33",
    "m3",
    "S1",
    "S2",
    "gx",
    "gy",
    "gz",
    "K1",
    "K2",
    "K3",
    "q_ref1",
    "q_ref2",
    "q_ref3",
    "D1",
    "D2",
    "D3",
    "f_c1",
    "f_c2",
    "f_c3",
    "by",
    "S1y",
    "S2y",
)

#: Layout of :func:`terms_into`'s output: M (9, row-major), C (9), G (3), passive (3), C qd + G (3).
N_TERMS = 27


@lru_cache(maxsize=256)
def _packed(p: ScaraParams) -> tuple[float, ...]:
    L1, L2 = p.link1_length, p.link2_length
    m1, m2, mq = p.link1_mass, p.link2_mass, p.quill_mass
    m3 = p.quill_mass + p.payload_mass
    Iz3 = p.quill_inertia + p.payload_inertia
    lc1, lc2 = p.link1_com * L1, p.link2_com * L2
    y1, y2, x3, y3 = p.link1_com_lateral, p.link2_com_lateral, p.quill_com_x, p.quill_com_y
    # the off-axis terms are added last, so that on the axes (all 0) every constant is the
    # same float as the on-axis formula gives
    e3 = mq * (2.0 * L2 * x3 + x3**2 + y3**2)
    a = p.link1_inertia + m1 * (lc1**2 + y1**2) + p.link2_inertia + m2 * (L1**2 + lc2**2 + y2**2) + Iz3
    a = a + m3 * (L1**2 + L2**2) + e3
    b = m2 * L1 * lc2 + m3 * L1 * L2 + mq * L1 * x3
    d = p.link2_inertia + m2 * (lc2**2 + y2**2) + Iz3 + m3 * L2**2 + e3
    s2y = m2 * y2 + mq * y3
    arm = p.armature
    return tuple(
        float(x)
        for x in (
            a + arm[0],
            b,
            d,
            d + arm[1],
            m3 + arm[2],
            m3,
            m1 * lc1 + (m2 + m3) * L1,
            m2 * lc2 + m3 * L2 + mq * x3,
            *p.gravity,
            *p.stiffness,
            *p.spring_ref,
            *p.damping,
            *p.frictionloss,
            L1 * s2y,
            m1 * y1,
            s2y,
        )
    )


def pack(p: ScaraParams) -> np.ndarray:
    """The model constants of ``p`` in the packed layout, a new array of shape (N_CONSTANTS,)."""
    return np.array(_packed(p))


# ---- the formulas ----------------------------------------------------------------------
@njit
def mass_entries(k, t2):
    """(M11, M12, M22, M33) at theta2 = ``t2``; M13 = M23 = 0."""
    f = k[B] * np.cos(t2) - k[BY] * np.sin(t2)
    return k[M11C] + 2.0 * f, k[D] + f, k[M22], k[M33]


@njit
def coriolis_entries(k, t2, w1, w2):
    """(C11, C12, C21) at theta2 = ``t2``, joint velocities ``w1``, ``w2``; the other entries are 0."""
    h = k[B] * np.sin(t2) + k[BY] * np.cos(t2)
    return -h * w2, -h * (w1 + w2), h * w1


@njit
def gravity_entries(k, t1, t2):
    """(G1, G2, G3) = -sum_k m_k J_ck^T g at (theta1, theta2) (G does not depend on d3)."""
    s12, c12 = np.sin(t1 + t2), np.cos(t1 + t2)
    s1, c1 = np.sin(t1), np.cos(t1)
    g2 = -(k[GX] * (-k[S2] * s12 - k[S2Y] * c12) + k[GY] * (k[S2] * c12 - k[S2Y] * s12))
    g1 = -(k[GX] * (-k[S1] * s1 - k[S1Y] * c1) + k[GY] * (k[S1] * c1 - k[S1Y] * s1)) + g2
    return g1, g2, k[M3] * k[GZ]


@njit
def mass_dot_entries(k, t2, w2):
    """(dM11/dt, dM12/dt) = (-2 h qd2, -h qd2), h = b sin t2 + by cos t2: M's only time
    dependence is t2."""
    s = -(k[B] * np.sin(t2) + k[BY] * np.cos(t2)) * w2
    return 2.0 * s, s


@njit
def passive_entry(k, i, qi, qdi):
    """Spring and damper force on joint ``i``: -K_i (q_i - q_ref_i) - D_i qd_i."""
    return -k[K + i] * (qi - k[QREF + i]) - k[DAMP + i] * qdi


# ---- derivatives (the analytic Jacobians of the linearisation) ----------------------------
@njit
def bias_jacobians_into(k, q, qd, dq, dqd):
    """Partial derivatives of C(q, qd) qd + G(q) - tau_passive(q, qd): with respect to q
    into ``dq`` (3, 3) and to qd into ``dqd`` (3, 3). With h = b sin t2 + by cos t2, the
    Coriolis vector is (-h (2 qd1 qd2 + qd2^2), h qd1^2, 0); G as in the module's text; the
    passive forces are linear (-K, -D)."""
    t1, t2, w1, w2 = q[0], q[1], qd[0], qd[1]
    s2, c2 = np.sin(t2), np.cos(t2)
    h = k[B] * s2 + k[BY] * c2
    dh = k[B] * c2 - k[BY] * s2  # dh / dt2
    s1, c1 = np.sin(t1), np.cos(t1)
    s12, c12 = np.sin(t1 + t2), np.cos(t1 + t2)
    # dG2/dt1 = dG2/dt2 (the lateral terms last: on the axes the sums are the on-axis floats)
    dg2 = k[GX] * k[S2] * c12 - k[GX] * k[S2Y] * s12 + k[GY] * k[S2] * s12 + k[GY] * k[S2Y] * c12
    dg1_1 = k[GX] * k[S1] * c1 - k[GX] * k[S1Y] * s1 + k[GY] * k[S1] * s1 + k[GY] * k[S1Y] * c1 + dg2
    dq[:, :] = 0.0
    dqd[:, :] = 0.0
    dq[0, 0] = dg1_1
    dq[0, 1] = -dh * (2.0 * w1 * w2 + w2 * w2) + dg2
    dq[1, 0] = dg2
    dq[1, 1] = dh * w1 * w1 + dg2
    dqd[0, 0] = -2.0 * h * w2
    dqd[0, 1] = -2.0 * h * (w1 + w2)
    dqd[1, 0] = 2.0 * h * w1
    for i in range(3):
        dq[i, i] += k[K + i]  # - d(passive)/dq = +K
        dqd[i, i] += k[DAMP + i]  # - d(passive)/dqd = +D


@njit
def mass_derivative_t2_into(k, q, out):
    """dM/dtheta2 into ``out`` (3, 3) (M depends on theta2 only)."""
    s = -(k[B] * np.sin(q[1]) + k[BY] * np.cos(q[1]))
    out[:, :] = 0.0
    out[0, 0] = 2.0 * s
    out[0, 1] = s
    out[1, 0] = s


# ---- the same formulas, linear in the dynamic parameters (identification) ----------------
def regressor_columns(xp, q, qd, qdd, g):
    """The formulas above regrouped linearly in the dynamic parameters (the joint-force
    regressor of :mod:`scara_mj.model.regressor`): ``{parameter: (tau1 term, tau2 term,
    tau3 term)}``, for any array module ``xp`` with sin, cos and sign (numpy for numbers,
    sympy for the symbolic proof). The last three (MY2L1, S1Y, S2Y) are the off-axis COMs'
    terms: :data:`scara_mj.model.regressor.OFF_AXIS_PARAMETERS`."""
    t1, t2, t3 = q
    w1, w2, w3 = qd
    a1, a2, a3 = qdd
    gx, gy, gz = g
    s1, c1, s2, c2 = xp.sin(t1), xp.cos(t1), xp.sin(t2), xp.cos(t2)
    s12, c12 = xp.sin(t1 + t2), xp.cos(t1 + t2)
    zero = 0 * t1
    g12 = gx * s12 - gy * c12
    return {
        "ZZ1": (a1, zero, zero),
        "MX2L1": (c2 * (2 * a1 + a2) - s2 * (2 * w1 * w2 + w2 * w2), c2 * a1 + s2 * w1 * w1, zero),
        "ZZ2": (a2, a1 + a2, zero),
        "JA2": (zero, a2, zero),
        "M3A": (zero, zero, a3),
        "M3": (zero, zero, gz + zero),
        "S1": (gx * s1 - gy * c1, zero, zero),
        "S2": (g12, g12, zero),
        "K1": (t1, zero, zero),
        "K2": (zero, t2, zero),
        "K3": (zero, zero, t3),
        "KQ1": (zero - 1, zero, zero),
        "KQ2": (zero, zero - 1, zero),
        "KQ3": (zero, zero, zero - 1),
        "D1": (w1, zero, zero),
        "D2": (zero, w2, zero),
        "D3": (zero, zero, w3),
        "FC1": (xp.sign(w1), zero, zero),
        "FC2": (zero, xp.sign(w2), zero),
        "FC3": (zero, zero, xp.sign(w3)),
        "MY2L1": (-s2 * (2 * a1 + a2) - c2 * (2 * w1 * w2 + w2 * w2), -s2 * a1 + c2 * w1 * w1, zero),
        "S1Y": (gx * c1 + gy * s1, zero, zero),
        "S2Y": (gx * c12 + gy * s12, gx * c12 + gy * s12, zero),
    }


# ---- array forms (what the numpy API and the loops call) --------------------------------
@njit
def mass_matrix_into(k, q, out):
    """M(q) into ``out`` (3, 3)."""
    m11, m12, m22, m33 = mass_entries(k, q[1])
    out[:, :] = 0.0
    out[0, 0] = m11
    out[0, 1] = m12
    out[1, 0] = m12
    out[1, 1] = m22
    out[2, 2] = m33


@njit
def mass_matrix_dot_into(k, q, qd, out):
    """dM/dt into ``out`` (3, 3)."""
    d11, d12 = mass_dot_entries(k, q[1], qd[1])
    out[:, :] = 0.0
    out[0, 0] = d11
    out[0, 1] = d12
    out[1, 0] = d12


@njit
def coriolis_matrix_into(k, q, qd, out):
    """C(q, qd) into ``out`` (3, 3)."""
    c11, c12, c21 = coriolis_entries(k, q[1], qd[0], qd[1])
    out[:, :] = 0.0
    out[0, 0] = c11
    out[0, 1] = c12
    out[1, 0] = c21


@njit
def gravity_into(k, q, out):
    """G(q) into ``out`` (3,)."""
    g1, g2, g3 = gravity_entries(k, q[0], q[1])
    out[0] = g1
    out[1] = g2
    out[2] = g3


@njit
def passive_into(k, q, qd, out):
    """tau_passive(q, qd) into ``out`` (3,)."""
    for i in range(3):
        out[i] = passive_entry(k, i, q[i], qd[i])


@njit
def terms_into(k, q, qd, out):
    """M, C, G, passive and bias C qd + G for one state in one call, into ``out``
    (N_TERMS,): M at [0:9] (row-major), C at [9:18], G at [18:21], passive at [21:24],
    bias at [24:27]. No returned arrays: for the hot paths the dispatch cost dominates."""
    out[:] = 0.0
    m11, m12, m22, m33 = mass_entries(k, q[1])
    out[0] = m11
    out[1] = m12
    out[3] = m12
    out[4] = m22
    out[8] = m33
    c11, c12, c21 = coriolis_entries(k, q[1], qd[0], qd[1])
    out[9] = c11
    out[10] = c12
    out[12] = c21
    g1, g2, g3 = gravity_entries(k, q[0], q[1])
    out[18] = g1
    out[19] = g2
    out[20] = g3
    for i in range(3):
        out[21 + i] = passive_entry(k, i, q[i], qd[i])
    out[24] = c11 * qd[0] + c12 * qd[1] + g1
    out[25] = c21 * qd[0] + g2
    out[26] = g3
