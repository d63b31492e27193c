"""The closed-form dynamics of the RRP SCARA as numpy functions (no MuJoCo inside).

    tau = M(q) qdd + C(q, qd) qd + G(q) - tau_passive(q, qd)

The formulas live in :mod:`scara_mj.model.closed_form` (one source, shared with the SDRE
kernel and the compiled loop); this module wraps them for arrays of shape (3,) and binds
them to a parameter set in :class:`AnalyticModel`, what a controller gets.
"""

from __future__ import annotations

import numpy as np

from . import closed_form as cf
from .kinematics import com_positions
from .params import ScaraParams

__all__ = [
    "constants",
    "mass_matrix",
    "coriolis_matrix",
    "gravity_vector",
    "passive_force",
    "bias_force",
    "inverse_dynamics",
    "forward_dynamics",
    "kinetic_energy",
    "potential_energy",
    "mass_matrix_dot",
    "AnalyticModel",
]


def constants(p: ScaraParams) -> np.ndarray:
    """The packed model constants of ``p`` (:func:`scara_mj.model.closed_form.pack`)."""
    return cf.pack(p)


def _vec(x) -> np.ndarray:
    return x if type(x) is np.ndarray and x.dtype == np.float64 else np.asarray(x, dtype=np.float64)


def _M(k, q) -> np.ndarray:
    out = np.empty((3, 3))
    cf.mass_matrix_into(k, _vec(q), out)
    return out


def _C(k, q, qd) -> np.ndarray:
    out = np.empty((3, 3))
    cf.coriolis_matrix_into(k, _vec(q), _vec(qd), out)
    return out


def _G(k, q) -> np.ndarray:
    out = np.empty(3)
    cf.gravity_into(k, _vec(q), out)
    return out


def _passive(k, q, qd) -> np.ndarray:
    out = np.empty(3)
    cf.passive_into(k, _vec(q), _vec(qd), out)
    return out


def _terms(k, q, qd) -> np.ndarray:
    out = np.empty(cf.N_TERMS)
    cf.terms_into(k, _vec(q), _vec(qd), out)
    return out


def mass_matrix(p: ScaraParams, q) -> np.ndarray:
    """Joint-space inertia M(q), shape (3, 3), SI units (kg m^2, kg m, kg)."""
    return _M(cf.pack(p), q)


def mass_matrix_dot(p: ScaraParams, q, qd) -> np.ndarray:
    """Time derivative dM/dt = (dM/dt2) qd2, shape (3, 3)."""
    out = np.empty((3, 3))
    cf.mass_matrix_dot_into(cf.pack(p), _vec(q), _vec(qd), out)
    return out


def coriolis_matrix(p: ScaraParams, q, qd) -> np.ndarray:
    """Coriolis/centrifugal matrix C(q, qd), shape (3, 3), from Christoffel symbols."""
    return _C(cf.pack(p), q, qd)


def gravity_vector(p: ScaraParams, q) -> np.ndarray:
    """Generalised gravity G(q) = -sum_k m_k J_ck^T g, shape (3,) (N m, N m, N)."""
    return _G(cf.pack(p), q)


def passive_force(p: ScaraParams, q, qd) -> np.ndarray:
    """Spring and damper forces -K (q - q_ref) - D qd, shape (3,) (MuJoCo's qfrc_passive)."""
    return _passive(cf.pack(p), q, qd)


def bias_force(p: ScaraParams, q, qd) -> np.ndarray:
    """C(q, qd) qd + G(q), shape (3,) (MuJoCo's qfrc_bias)."""
    return _terms(cf.pack(p), q, qd)[24:27].copy()


def inverse_dynamics(p: ScaraParams, q, qd, qdd) -> np.ndarray:
    """Joint forces tau = M qdd + C qd + G - tau_passive, shape (3,) (MuJoCo's qfrc_inverse)."""
    T = _terms(cf.pack(p), q, qd)
    return T[:9].reshape(3, 3) @ _vec(qdd) + T[24:27] - T[21:24]


def forward_dynamics(p: ScaraParams, q, qd, tau) -> np.ndarray:
    """Joint accelerations qdd = M^-1 (tau + tau_passive - C qd - G), shape (3,)."""
    T = _terms(cf.pack(p), q, qd)
    return np.linalg.solve(T[:9].reshape(3, 3), _vec(tau) + T[21:24] - T[24:27])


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


class AnalyticModel:
    """The closed-form model bound to one parameter set: what a controller gets.

    Methods mirror the module functions with the parameters fixed; ``constants`` is the
    packed layout of :mod:`scara_mj.model.closed_form` (what compiled kernels take).
    """

    def __init__(self, params: ScaraParams):
        self.params = params
        self.constants = cf.pack(params)
        k = self.constants
        self._Kv = np.array(k[cf.K : cf.K + 3])
        self._Dv = np.array(k[cf.DAMP : cf.DAMP + 3])
        self._qref = np.array(k[cf.QREF : cf.QREF + 3])

    def with_payload(self, mass: float, inertia: float = 0.0) -> AnalyticModel:
        """The model with a payload of ``mass`` kg (and inertia kg m^2) at the tool."""
        return AnalyticModel(self.params.with_payload(mass, inertia))

    @property
    def payload_mass(self) -> float:
        return self.params.payload_mass

    def M(self, q) -> np.ndarray:
        """Mass matrix M(q), (3, 3)."""
        return _M(self.constants, q)

    def C(self, q, qd) -> np.ndarray:
        """Coriolis matrix C(q, qd), (3, 3), with Mdot - 2C skew."""
        return _C(self.constants, q, qd)

    def G(self, q) -> np.ndarray:
        """Gravity force G(q), (3,)."""
        return _G(self.constants, q)

    def passive(self, q, qd) -> np.ndarray:
        """Passive forces (springs and dampers) at (q, qd), (3,), as MuJoCo's ``qfrc_passive``."""
        return _passive(self.constants, q, qd)

    def stiffness_matrix(self) -> np.ndarray:
        """The joint springs, diagonal (3, 3)."""
        return np.diag(self._Kv)

    def damping_matrix(self) -> np.ndarray:
        """The joint dampers, diagonal (3, 3)."""
        return np.diag(self._Dv)

    def spring_ref(self) -> np.ndarray:
        """The springs' rest positions, (3,)."""
        return self._qref.copy()

    def bias(self, q, qd) -> np.ndarray:
        """C(q, qd) qd + G(q), (3,), as MuJoCo's ``qfrc_bias``."""
        return _terms(self.constants, q, qd)[24:27].copy()

    def terms(self, q, qd):
        """(M, C, G, passive) for one state in one compiled call (the hot path of
        controllers that need all four). Views into one fresh buffer, so the results stay
        valid after the next call."""
        out = np.empty(cf.N_TERMS)  # inlined _terms: this is the controllers' hot path
        cf.terms_into(self.constants, _vec(q), _vec(qd), out)
        return out[:9].reshape(3, 3), out[9:18].reshape(3, 3), out[18:21], out[21:24]

    def mass_and_bias(self, q, qd):
        """(M, C qd + G) in one compiled call."""
        out = np.empty(cf.N_TERMS)
        cf.terms_into(self.constants, _vec(q), _vec(qd), out)
        return out[:9].reshape(3, 3), out[24:27]

    def inverse(self, q, qd, qdd) -> np.ndarray:
        """Inverse dynamics: the joint forces (3,) for (q, qd, qdd)."""
        out = _terms(self.constants, q, qd)
        return out[:9].reshape(3, 3) @ _vec(qdd) + out[24:27] - out[21:24]

    def forward(self, q, qd, tau) -> np.ndarray:
        """Forward dynamics: the acceleration qdd (3,) under forces ``tau``."""
        out = _terms(self.constants, q, qd)
        return np.linalg.solve(out[:9].reshape(3, 3), _vec(tau) + out[21:24] - out[24:27])

    def energy(self, q, qd) -> tuple[float, float]:
        """(potential, kinetic), J."""
        return potential_energy(self.params, q), kinetic_energy(self.params, q, qd)
