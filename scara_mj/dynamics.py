"""Closed-form Euler-Lagrange dynamics of the RRP SCARA (no MuJoCo inside).

    tau = M(q) qdd + C(q, qd) qd + G(q) - tau_passive(q, qd)

with (DESIGN.md section 1; m3 and Izz3 include the payload):

    M11 = I1 + m1 (c1 L1)^2 + I2 + m2 (L1^2 + (c2 L2)^2 + 2 L1 c2 L2 cos t2)
          + Izz3 + m3 (L1^2 + L2^2 + 2 L1 L2 cos t2)
    M12 = I2 + m2 ((c2 L2)^2 + L1 c2 L2 cos t2) + Izz3 + m3 (L2^2 + L1 L2 cos t2)
    M22 = I2 + m2 (c2 L2)^2 + Izz3 + m3 L2^2,     M33 = m3,   M13 = M23 = 0

    h = (m2 L1 c2 L2 + m3 L1 L2) sin t2
    C = [[-h qd2, -h (qd1 + qd2), 0], [h qd1, 0, 0], [0, 0, 0]]    (Christoffel; Mdot - 2C skew)

    G = -sum_k m_k J_ck^T g      (any gravity vector g; with g = (0, 0, -g0): G = (0, 0, -m3 g0))

    tau_passive = -K (q - q_ref) - D qd     (what MuJoCo puts in qfrc_passive)

All functions take a :class:`~scara_mj.params.ScaraParams` and arrays of shape (3,).
:class:`AnalyticModel` binds the constants once for the hot paths (controllers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .kinematics import com_positions
from .params import ScaraParams

__all__ = ["DynamicsConstants", "constants", "mass_matrix", "coriolis_matrix", "gravity_vector",
           "passive_force", "bias_force", "inverse_dynamics", "forward_dynamics",
           "kinetic_energy", "potential_energy", "mass_matrix_dot", "AnalyticModel"]


@dataclass(frozen=True)
class DynamicsConstants:
    """Lumped inertial constants of the closed form (payload included).

    M11 = a + arm1 + 2 b cos t2, M12 = d + b cos t2, M22 = d + arm2, M33 = m3 + arm3;
    h = b sin t2 (arm: reflected rotor inertia, ``ScaraParams.armature``);
    gravity moments: S1 (about joint 1 from the t1-direction), S2 (t1 + t2 direction).
    """

    a: float
    b: float
    d: float
    m3: float
    S1: float
    S2: float
    gx: float
    gy: float
    gz: float
    K: tuple[float, float, float]
    q_ref: tuple[float, float, float]
    D: tuple[float, float, float]
    arm: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def M11c(self) -> float:   # M11 = M11c + 2 b cos t2
        return self.a + self.arm[0]

    @property
    def M22(self) -> float:
        return self.d + self.arm[1]

    @property
    def M33(self) -> float:
        return self.m3 + self.arm[2]


@lru_cache(maxsize=256)
def constants(p: ScaraParams) -> DynamicsConstants:
    L1, L2 = p.link1_length, p.link2_length
    m1, m2 = p.link1_mass, p.link2_mass
    m3 = p.quill_mass + p.payload_mass
    Iz3 = p.quill_inertia + p.payload_inertia
    lc1, lc2 = p.link1_com * L1, p.link2_com * L2
    a = (p.link1_inertia + m1 * lc1**2 + p.link2_inertia + m2 * (L1**2 + lc2**2)
         + Iz3 + m3 * (L1**2 + L2**2))
    b = m2 * L1 * lc2 + m3 * L1 * L2
    d = p.link2_inertia + m2 * lc2**2 + Iz3 + m3 * L2**2
    S1 = m1 * lc1 + (m2 + m3) * L1
    S2 = m2 * lc2 + m3 * L2
    gx, gy, gz = p.gravity
    return DynamicsConstants(a, b, d, m3, S1, S2, gx, gy, gz, p.stiffness, p.spring_ref, p.damping, p.armature)


def _M(k: DynamicsConstants, t2: float) -> np.ndarray:
    c2 = math.cos(t2)
    m12 = k.d + k.b * c2
    return np.array([[k.M11c + 2.0 * k.b * c2, m12, 0.0], [m12, k.M22, 0.0], [0.0, 0.0, k.M33]])


def _C(k: DynamicsConstants, t2: float, qd1: float, qd2: float) -> np.ndarray:
    h = k.b * math.sin(t2)
    return np.array([[-h * qd2, -h * (qd1 + qd2), 0.0], [h * qd1, 0.0, 0.0], [0.0, 0.0, 0.0]])


def _G(k: DynamicsConstants, t1: float, t2: float) -> np.ndarray:
    s1, c1 = math.sin(t1), math.cos(t1)
    s12, c12 = math.sin(t1 + t2), math.cos(t1 + t2)
    # G_i = -g . d(sum m p_c)/dq_i ; sum m p_c (x, y) = S1 (c1, s1) + S2 (c12, s12)
    g2 = -(k.gx * (-k.S2 * s12) + k.gy * (k.S2 * c12))
    g1 = -(k.gx * (-k.S1 * s1) + k.gy * (k.S1 * c1)) + g2
    return np.array([g1, g2, k.m3 * k.gz])


def _passive(k: DynamicsConstants, q, qd) -> np.ndarray:
    return np.array([-k.K[i] * (q[i] - k.q_ref[i]) - k.D[i] * qd[i] for i in range(3)])


def mass_matrix(p: ScaraParams, q) -> np.ndarray:
    """Joint-space inertia M(q), shape (3, 3), SI units (kg m^2, kg m, kg)."""
    return _M(constants(p), float(q[1]))


def mass_matrix_dot(p: ScaraParams, q, qd) -> np.ndarray:
    """Time derivative dM/dt = (dM/dt2) qd2, shape (3, 3)."""
    k = constants(p)
    s = -k.b * math.sin(float(q[1])) * float(qd[1])
    return np.array([[2.0 * s, s, 0.0], [s, 0.0, 0.0], [0.0, 0.0, 0.0]])


def coriolis_matrix(p: ScaraParams, q, qd) -> np.ndarray:
    """Coriolis/centrifugal matrix C(q, qd), shape (3, 3), from Christoffel symbols."""
    return _C(constants(p), float(q[1]), float(qd[0]), float(qd[1]))


def gravity_vector(p: ScaraParams, q) -> np.ndarray:
    """Generalised gravity G(q) = -sum_k m_k J_ck^T g, shape (3,) (N m, N m, N)."""
    return _G(constants(p), float(q[0]), float(q[1]))


def passive_force(p: ScaraParams, q, qd) -> np.ndarray:
    """Spring and damper forces -K (q - q_ref) - D qd, shape (3,) (MuJoCo's qfrc_passive)."""
    return _passive(constants(p), q, qd)


def bias_force(p: ScaraParams, q, qd) -> np.ndarray:
    """C(q, qd) qd + G(q), shape (3,) (MuJoCo's qfrc_bias)."""
    k = constants(p)
    return _C(k, float(q[1]), float(qd[0]), float(qd[1])) @ np.asarray(qd, float) + _G(k, float(q[0]), float(q[1]))


def inverse_dynamics(p: ScaraParams, q, qd, qdd) -> np.ndarray:
    """Joint forces tau = M qdd + C qd + G - tau_passive, shape (3,) (MuJoCo's qfrc_inverse)."""
    return mass_matrix(p, q) @ np.asarray(qdd, float) + bias_force(p, q, qd) - passive_force(p, q, qd)


def forward_dynamics(p: ScaraParams, q, qd, tau) -> np.ndarray:
    """Joint accelerations qdd = M^-1 (tau + tau_passive - C qd - G), shape (3,)."""
    rhs = np.asarray(tau, float) + passive_force(p, q, qd) - bias_force(p, q, qd)
    return np.linalg.solve(mass_matrix(p, q), rhs)


def kinetic_energy(p: ScaraParams, q, qd) -> float:
    """T = 1/2 qd^T M(q) qd, J."""
    qd = np.asarray(qd, float)
    return 0.5 * float(qd @ mass_matrix(p, q) @ qd)


def potential_energy(p: ScaraParams, q) -> float:
    """V = -g . sum_k m_k p_ck + 1/2 sum_i K_i (q_i - q_ref_i)^2, J.

    Heights are measured from the table (z = 0), as MuJoCo measures them from its world
    origin, so this equals MuJoCo's ``energy[0]`` exactly, not only up to a constant.
    """
    masses = np.array([p.link1_mass, p.link2_mass, p.quill_mass, p.payload_mass])
    g = np.asarray(p.gravity)
    V_grav = -float(masses @ (com_positions(p, q) @ g))
    dq = np.asarray(q, float) - np.asarray(p.spring_ref)
    return V_grav + 0.5 * float(np.asarray(p.stiffness) @ (dq * dq))


_KERNEL: list = []


def _terms_kernel():
    """The compiled fused kernel, imported once (None without numba)."""
    if not _KERNEL:
        from .fast_sdre import HAVE_NUMBA, model_terms_kernel

        _KERNEL.append(model_terms_kernel if HAVE_NUMBA else None)
    return _KERNEL[0]


class AnalyticModel:
    """The closed-form model bound to one parameter set: what a controller gets.

    Methods mirror the module functions with the parameters fixed and the constants
    computed once (the hot path of SDRE/computed-torque controllers).
    """

    def __init__(self, params: ScaraParams):
        self.params = params
        self._k = constants(params)
        self._Ks = np.diag(self._k.K)
        self._D = np.diag(self._k.D)
        self._qref = np.array(self._k.q_ref)
        self._Kv = np.array(self._k.K)
        self._Dv = np.array(self._k.D)
        k = self._k
        self._packed = np.array([k.M11c, k.b, k.d, k.m3, k.S1, k.S2, k.gx, k.gy, k.gz, *k.K, *k.q_ref, *k.D,
                                 k.M22, k.M33])

    def with_payload(self, mass: float, inertia: float = 0.0) -> "AnalyticModel":
        return AnalyticModel(self.params.with_payload(mass, inertia))

    @property
    def payload_mass(self) -> float:
        return self.params.payload_mass

    def M(self, q) -> np.ndarray:
        return _M(self._k, float(q[1]))

    def C(self, q, qd) -> np.ndarray:
        return _C(self._k, float(q[1]), float(qd[0]), float(qd[1]))

    def G(self, q) -> np.ndarray:
        return _G(self._k, float(q[0]), float(q[1]))

    def passive(self, q, qd) -> np.ndarray:
        return -self._Kv * (np.asarray(q, float) - self._qref) - self._Dv * np.asarray(qd, float)

    def stiffness_matrix(self) -> np.ndarray:
        return self._Ks.copy()

    def damping_matrix(self) -> np.ndarray:
        return self._D.copy()

    def spring_ref(self) -> np.ndarray:
        return self._qref.copy()

    def bias(self, q, qd) -> np.ndarray:
        return self.C(q, qd) @ np.asarray(qd, float) + self.G(q)

    def terms(self, q, qd):
        """(M, C, G, passive) for one state in one compiled call (numba; the same closed
        form, fused: the hot path of controllers that need all four). Views into one
        fresh buffer, so the results stay valid after the next call."""
        kern = _terms_kernel()
        if kern is None:  # pragma: no cover - numba is a core dependency
            return self.M(q), self.C(q, qd), self.G(q), self.passive(q, qd)
        if type(q) is not np.ndarray or q.dtype != np.float64:
            q = np.asarray(q, float)
        if type(qd) is not np.ndarray or qd.dtype != np.float64:
            qd = np.asarray(qd, float)
        out = np.empty(27)
        kern(self._packed, q, qd, out)
        return out[:9].reshape(3, 3), out[9:18].reshape(3, 3), out[18:21], out[21:24]

    def mass_and_bias(self, q, qd):
        """(M, C qd + G) in one compiled call."""
        kern = _terms_kernel()
        if kern is None:  # pragma: no cover
            return self.M(q), self.bias(q, qd)
        out = np.empty(27)
        kern(self._packed, np.asarray(q, float), np.asarray(qd, float), out)
        return out[:9].reshape(3, 3), out[24:27]

    def inverse(self, q, qd, qdd) -> np.ndarray:
        return self.M(q) @ np.asarray(qdd, float) + self.bias(q, qd) - self.passive(q, qd)

    def forward(self, q, qd, tau) -> np.ndarray:
        rhs = np.asarray(tau, float) + self.passive(q, qd) - self.bias(q, qd)
        return np.linalg.solve(self.M(q), rhs)

    def energy(self, q, qd) -> tuple[float, float]:
        """(potential, kinetic), J."""
        return potential_energy(self.params, q), kinetic_energy(self.params, q, qd)
