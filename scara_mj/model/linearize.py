"""The continuous-time linearisation of the arm at an operating point, from the analytic
Jacobians of the closed form (no finite differences), and as a ``control.StateSpace``.

With x = (q, qd) and input u the joint forces (N m, N m, N),

    x' = f(x, u) = (qd, M(q)^-1 (u + tau_passive(q, qd) - C(q, qd) qd - G(q)))

so at an operating point (q, qd, u) with acceleration qdd = f's second half,

    A = [[0, I], [-M^-1 (dM/dq . qdd + d(Cqd + G - tau_p)/dq), -M^-1 d(Cqd - tau_p)/dqd]],
    B = [[0], [M^-1]]

(dM/dq . qdd: the column j is (dM/dq_j) qdd; only theta2 moves M). Gravity, payload, springs,
dampers and armature are in the model's packed constants. At rest with the force that holds
the arm (qdd = 0) this is the SDC pair the SDRE and LQR controllers use there.
"""

from __future__ import annotations

import numpy as np

from . import closed_form as cf
from .params import ScaraParams, as_params, joint_position

__all__ = ["linearize", "statespace", "holding_force", "dynamics_jacobians"]


def _vec(name: str, x) -> np.ndarray:
    v = np.asarray(x, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} = {x!r}: expected 3 finite numbers")
    return v


def holding_force(params: ScaraParams | str, q) -> np.ndarray:
    """The joint forces that hold the arm at rest at ``q`` (gravity and springs), shape (3,).

    ``params``: a :class:`ScaraParams` or a preset name; ``q`` must lie in its joint ranges."""
    params = as_params(params)
    k = cf.pack(params)
    q = joint_position(params, q)
    T = np.empty(cf.N_TERMS)
    cf.terms_into(k, q, np.zeros(3), T)
    return T[18:21] - T[21:24]


def dynamics_jacobians(params: ScaraParams | str, q, qd=(0.0, 0.0, 0.0), tau=None) -> dict:
    """The pieces of the linearisation at (q, qd, tau), from the closed form: ``M`` (3, 3),
    ``dM_dtheta2`` (3, 3), the partial derivatives of f = tau + tau_passive - C qd - G with
    respect to q and qd (``df_dq``, ``df_dqd``, each (3, 3)), and the acceleration ``qdd``
    = M^-1 f. (A discretisation other than the exact one, e.g. MuJoCo's Euler step with
    implicit damping, is built from these.)"""
    params = as_params(params)
    k = cf.pack(params)
    q, qd = joint_position(params, q), _vec("qd", qd)
    tau = holding_force(params, q) if tau is None else _vec("tau", tau)
    T = np.empty(cf.N_TERMS)
    cf.terms_into(k, q, qd, T)
    M = T[:9].reshape(3, 3).copy()
    dq, dqd, dM = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    cf.bias_jacobians_into(k, q, qd, dq, dqd)
    cf.mass_derivative_t2_into(k, q, dM)
    f = tau + T[21:24] - T[24:27]
    return {"M": M, "dM_dtheta2": dM, "df_dq": -dq, "df_dqd": -dqd, "qdd": np.linalg.solve(M, f), "f": f}


def linearize(params: ScaraParams | str, q, qd=(0.0, 0.0, 0.0), tau=None) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of x' = A dx + B du at the operating point (q, qd, tau).

    Parameters
    ----------
    params : ScaraParams or str
        The arm, or a preset name (``"paper"``).
    q : (3,)
        Joint position (rad, rad, m), inside the joint ranges of ``params``.
    qd : (3,)
        Joint velocity (rad/s, rad/s, m/s).
    tau : (3,), optional
        Joint force (N m, N m, N); default :func:`holding_force` (an equilibrium when qd = 0).

    Returns
    -------
    A : (6, 6)
    B : (6, 3)
        State x = (q, qd), input the joint forces.
    """
    J = dynamics_jacobians(params, q, qd, tau)
    Minv = np.linalg.inv(J["M"])
    df_dq = J["df_dq"].copy()
    df_dq[:, 1] -= J["dM_dtheta2"] @ J["qdd"]  # d(M^-1 f)/dq = M^-1 (df/dq - dM/dq qdd)
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = Minv @ df_dq
    A[3:, 3:] = Minv @ J["df_dqd"]
    B = np.zeros((6, 3))
    B[3:] = Minv
    return A, B


def statespace(params: ScaraParams | str, q, qd=(0.0, 0.0, 0.0), tau=None):
    """The linearisation as a ``control.StateSpace`` (python-control: ``pip install
    'scara-mj[control]'``): states theta1, theta2, d3 and their rates, inputs the joint
    forces, outputs the full state."""
    try:
        import control
    except ImportError:
        raise ImportError("statespace needs python-control: pip install 'scara-mj[control]'") from None
    A, B = linearize(params, q, qd, tau)
    names = ["theta1", "theta2", "d3", "theta1_dot", "theta2_dot", "d3_dot"]
    return control.ss(A, B, np.eye(6), np.zeros((6, 3)), states=names, outputs=names, inputs=["tau1", "tau2", "f3"])
