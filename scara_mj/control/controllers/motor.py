"""Controllers for the arm driven by DC motors (:mod:`scara_mj.model.drives`): their output
is the motor voltage (3,), and they read the measured armature currents through
``observe(sensors)``."""

from __future__ import annotations

import numpy as np

from ...model.drives import Drives
from ..riccati import CareStats, solve_care
from .base import Controller, as_controller, controller_label
from .registry import make_controller
from .sdre import feedforward_torque

__all__ = ["CascadeController", "VoltageSDREController"]


class CascadeController(Controller):
    """Torque controller (any registered one, e.g. SDRE) -> current reference -> current loop
    -> voltage: V = R i_ref + Ke N qd + k_i (i_ref - i) + L di_ref/dt (the motor model inverted,
    plus proportional current feedback). Needs the plant's current (``observe``)."""

    name = "cascade"

    def __init__(self, drives: Drives, torque_controller="sdre", current_gain: float = 0.5, **settings):
        self.drives = drives
        self.inner = as_controller(make_controller(torque_controller, **settings))
        self.name = f"cascade({controller_label(self.inner)})"
        self.kc = float(current_gain)
        self.R, self.Lh = drives.vec("R"), drives.vec("L")
        self.k_tau, self.k_emf, self.I_max = drives.vec("k_tau"), drives.vec("k_emf"), drives.vec("I_max")

    def reset(self, model, dt):
        """Reset the torque controller and the current loop."""
        super().reset(model, dt)
        self.inner.reset(model, dt)
        self.i_meas = np.zeros(3)
        self.i_ref_prev = None

    def _model_changed(self, model, change):
        self.inner.take_model(model, change)

    def set_goal(self, q):
        """Passed on to the torque controller."""
        super().set_goal(q)
        self.inner.set_goal(q)

    def observe(self, sensors):
        """The measured armature currents (A), used by the current loop."""
        self.i_meas = np.asarray(sensors["current"], float)

    def diagnostics(self):
        """The torque controller's diagnostics."""
        return self.inner.diagnostics()

    def __call__(self, t, q, qd, ref):
        tau = np.asarray(self.inner(t, q, qd, ref), float)
        i_ref = np.clip(tau / self.k_tau, -self.I_max, self.I_max)
        di = np.zeros(3) if self.i_ref_prev is None else (i_ref - self.i_ref_prev) / self.dt
        self.i_ref_prev = i_ref
        return self.R * i_ref + self.k_emf * np.asarray(qd, float) + self.kc * (i_ref - self.i_meas) + self.Lh * di


class VoltageSDREController(Controller):
    """SDRE on the augmented state (e, e', i - i_ff) with the voltage as the input.

        M e'' = k_tau (i - i_ff) - (C + D) e' - K_s e,     L i' = V - R i - k_emf qd

    so x' = A(x) x + B v with A = [[0, I, 0], [-M^-1 K_s, -M^-1 (C + D), M^-1 k_tau],
    [0, -L^-1 k_emf, -L^-1 R]], B = [0; 0; L^-1], v = V - V_ff, V_ff = R i_ff + k_emf qd,
    i_ff = u_ff / k_tau (the torque feedforward of docs/design.md, SDRE). CARE by warm-started
    Newton-Kleinman (9 states), checked, scipy fallback."""

    name = "sdre_voltage"

    def __init__(
        self,
        drives: Drives,
        q_weights=(9.0, 9.0, 1.0e4),
        v_weights=(0.01, 0.01, 1.0),
        i_weights=(0.01, 0.01, 0.01),
        r_weights=(0.01, 0.01, 0.01),
    ):
        self.drives = drives
        self.Q = np.diag(np.concatenate([q_weights, v_weights, i_weights]).astype(float))
        self.Rw = np.diag(np.asarray(r_weights, float))
        self.R, self.Lh = drives.vec("R"), drives.vec("L")
        self.k_tau, self.k_emf, self.I_max = drives.vec("k_tau"), drives.vec("k_emf"), drives.vec("I_max")

    def reset(self, model, dt):
        """Store the model and dt; no warm start yet."""
        super().reset(model, dt)
        self.P = None
        self.stats = CareStats()
        self.i_meas = np.zeros(3)

    def observe(self, sensors):
        """The measured armature currents (A), part of the state."""
        self.i_meas = np.asarray(sensors["current"], float)

    def diagnostics(self):
        """``care_fallbacks``: CARE solves that fell back to scipy."""
        return {"care_fallbacks": float(self.stats.fallbacks)}

    def __call__(self, t, q, qd, ref):
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        m = self.model
        Minv = np.linalg.inv(m.M(q))
        A = np.zeros((9, 9))
        A[:3, 3:6] = np.eye(3)
        A[3:6, :3] = -Minv @ m.stiffness_matrix()
        A[3:6, 3:6] = -Minv @ (m.C(q, qd) + m.damping_matrix())
        A[3:6, 6:] = Minv * self.k_tau
        A[6:, 3:6] = -np.diag(self.k_emf / self.Lh)
        A[6:, 6:] = -np.diag(self.R / self.Lh)
        B = np.zeros((9, 3))
        B[6:, :] = np.diag(1.0 / self.Lh)
        self.P = solve_care(A, B, self.Q, self.Rw, method="newton", P0=self.P, stats=self.stats)
        K = np.linalg.solve(self.Rw, B.T @ self.P)
        i_ff = np.clip(feedforward_torque(m, q, qd, ref) / self.k_tau, -self.I_max, self.I_max)
        x = np.concatenate([q - ref.q, qd - ref.qd, self.i_meas - i_ff])
        return self.R * i_ff + self.k_emf * qd - K @ x
