"""The joint-force regressor of the RRP SCARA: tau = Y(q, qd, qdd) theta, linear in the
dynamic parameters theta (the first step of identifying a robot's model from its logs).

The parameters (``PARAMETERS``; lc_i = c_i L_i, m3 the quill plus any payload, arm_i the
reflected rotor inertias)::

    ZZ1   = I1 + m1 lc1^2 + I2 + m2 (L1^2 + lc2^2) + Izz3 + m3 (L1^2 + L2^2) + arm1   [kg m^2]
    MX2L1 = (m2 lc2 + m3 L2) L1                                                      [kg m^2]
    ZZ2   = I2 + m2 lc2^2 + Izz3 + m3 L2^2                                            [kg m^2]
    JA2   = arm2                                                                      [kg m^2]
    M3A   = m3 + arm3                                                                 [kg]
    M3    = m3 (the mass gravity acts on)                                             [kg]
    S1    = m1 lc1 + (m2 + m3) L1,   S2 = m2 lc2 + m3 L2                              [kg m]
    K1..K3 (spring stiffness), KQ1..KQ3 = K_i q_ref_i, D1..D3 (viscous damping),
    FC1..FC3 (Coulomb friction, the sign(qd) model of MuJoCo's frictionloss)

and, for centres of mass off the links' axes (``OFF_AXIS_PARAMETERS``; 0 on the axes, see
:mod:`scara_mj.model.closed_form` for y_i, x3, y3)::

    MY2L1 = (m2 y2 + m_quill y3) L1,   S1Y = m1 y1,   S2Y = m2 y2 + m_quill y3

(MX2L1 and S2 then hold m_quill x3 too), which add to the equations::

    tau1 += MY2L1 (-s2 (2 qdd1 + qdd2) - c2 (2 qd1 qd2 + qd2^2)) + S1Y (gx c1 + gy s1)
            + S2Y (gx c12 + gy s12)
    tau2 += MY2L1 (-s2 qdd1 + c2 qd1^2) + S2Y (gx c12 + gy s12)

and the equations, with g the (known) gravity vector, s12 = sin(t1 + t2) and so on::

    tau1 = ZZ1 qdd1 + MX2L1 (c2 (2 qdd1 + qdd2) - s2 (2 qd1 qd2 + qd2^2)) + ZZ2 qdd2
           + S1 (gx s1 - gy c1) + S2 (gx s12 - gy c12) + K1 q1 - KQ1 + D1 qd1 + FC1 sign(qd1)
    tau2 = ZZ2 (qdd1 + qdd2) + JA2 qdd2 + MX2L1 (c2 qdd1 + s2 qd1^2)
           + S2 (gx s12 - gy c12) + K2 q2 - KQ2 + D2 qd2 + FC2 sign(qd2)
    tau3 = M3A qdd3 + M3 gz + K3 q3 - KQ3 + D3 qd3 + FC3 sign(qd3)

This is M qdd + C qd + G - tau_passive of :mod:`scara_mj.model.closed_form` regrouped, term
by term (the columns are written there, beside the formulas they regroup:
``closed_form.regressor_columns``); a test proves it equal to the symbolic derivation from the Lagrangian
(:mod:`scara_mj.model.derive`) and to the closed form at random states. With gravity along z
alone, the S1 and S2 columns vanish and M3's (gz, a constant) is collinear with KQ3's: the
identifiable combinations are then fewer (:func:`identifiable`).
"""

from __future__ import annotations

import numpy as np

from . import closed_form as cf
from .params import ScaraParams

__all__ = [
    "PARAMETERS",
    "OFF_AXIS_PARAMETERS",
    "regressor",
    "parameters",
    "inverse_dynamics_many",
    "identifiable",
    "has_off_axis",
    "columns",
]

columns = cf.regressor_columns

PARAMETERS = (
    "ZZ1",
    "MX2L1",
    "ZZ2",
    "JA2",
    "M3A",
    "M3",
    "S1",
    "S2",
    "K1",
    "K2",
    "K3",
    "KQ1",
    "KQ2",
    "KQ3",
    "D1",
    "D2",
    "D3",
    "FC1",
    "FC2",
    "FC3",
)

#: The columns of COMs off the links' axes (appended to ``PARAMETERS`` with ``off_axis=True``).
OFF_AXIS_PARAMETERS = ("MY2L1", "S1Y", "S2Y")


def _names(off_axis: bool) -> tuple[str, ...]:
    return PARAMETERS + OFF_AXIS_PARAMETERS if off_axis else PARAMETERS


def has_off_axis(p: ScaraParams) -> bool:
    """Whether ``p`` has a centre of mass off a link's axis (its model needs the off-axis columns)."""
    return any((p.link1_com_lateral, p.link2_com_lateral, p.quill_com_x, p.quill_com_y))


def regressor(q, qd, qdd, gravity=(0.0, 0.0, -9.81), *, off_axis: bool = False) -> np.ndarray:
    """Y for n samples: q, qd, qdd of shape (n, 3) (or (3,)); returns (n, 3, P) (or (3, P))
    with tau = Y @ theta, P = len(PARAMETERS), plus the off-axis columns
    (``OFF_AXIS_PARAMETERS``, last) when ``off_axis``."""
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    one = q.ndim == 1
    if one:
        q, qd, qdd = q[None], qd[None], qdd[None]
    for name, x in (("q", q), ("qd", qd), ("qdd", qdd)):
        if x.ndim != 2 or x.shape[1] != 3 or x.shape != q.shape:
            raise ValueError(f"{name}: expected shape (n, 3) like q, got {x.shape}")
    cols = columns(np, q.T, qd.T, qdd.T, tuple(float(v) for v in gravity))
    Y = np.stack(
        [np.stack([np.broadcast_to(c, q.shape[:1]) for c in cols[p]], axis=1) for p in _names(off_axis)], axis=2
    )
    return Y[0] if one else Y


def parameters(p: ScaraParams, *, off_axis: bool = False) -> np.ndarray:
    """theta of ``p`` in the order of ``PARAMETERS`` (from the closed form's packed constants),
    then ``OFF_AXIS_PARAMETERS`` when ``off_axis``."""
    k = cf.pack(p)
    extra = [k[cf.BY], k[cf.S1Y], k[cf.S2Y]] if off_axis else []
    return np.array(
        [
            k[cf.M11C],
            k[cf.B],
            k[cf.D],
            k[cf.M22] - k[cf.D],
            k[cf.M33],
            k[cf.M3],
            k[cf.S1],
            k[cf.S2],
            *k[cf.K : cf.K + 3],
            *(k[cf.K : cf.K + 3] * k[cf.QREF : cf.QREF + 3]),
            *k[cf.DAMP : cf.DAMP + 3],
            *k[cf.FRIC : cf.FRIC + 3],
            *extra,
        ]
    )


def inverse_dynamics_many(p: ScaraParams, q, qd, qdd) -> np.ndarray:
    """The joint forces of ``p`` at n states at once, (n, 3): Y(q, qd, qdd) theta(p), i.e.
    M qdd + C qd + G - tau_passive plus Coulomb friction ``frictionloss`` sign(qd) (which
    the drives must overcome in MuJoCo, where it is a constraint force)."""
    off = has_off_axis(p)
    return regressor(q, qd, qdd, p.gravity, off_axis=off) @ parameters(p, off_axis=off)


def identifiable(
    gravity=(0.0, 0.0, -9.81), samples: int = 400, seed: int = 0, tol: float = 1e-9, *, off_axis: bool = False
):
    """The identifiable combinations of theta under ``gravity``: (names of a base set, the
    matrix that maps theta to it; theta with the off-axis parameters when ``off_axis``).
    The base set is taken by a rank-revealing QR of the regressor stacked over random
    states (column pivoting keeps the listed order where it can); a parameter outside it is
    a combination of those inside (e.g. with gravity along z, M3 and KQ3 only as
    M3 gz - KQ3)."""
    import scipy.linalg as sla

    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (samples, 3))
    Y = regressor(q, rng.normal(size=(samples, 3)), rng.normal(size=(samples, 3)), gravity, off_axis=off_axis)
    names = _names(off_axis)
    W = Y.reshape(-1, len(names))
    _, R, piv = sla.qr(W, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    rank = int(np.sum(d > tol * d[0]))
    base = sorted(piv[:rank])
    # theta_base = theta[base] + beta theta[rest]: least squares of the other columns on the base ones.
    rest = [j for j in range(len(names)) if j not in base]
    beta = np.linalg.lstsq(W[:, base], W[:, rest], rcond=None)[0] if rest else np.zeros((rank, 0))
    T = np.zeros((rank, len(names)))
    T[:, base] = np.eye(rank)
    T[:, rest] = beta
    return [names[j] for j in base], T
