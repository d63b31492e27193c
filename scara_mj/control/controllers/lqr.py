"""LQR: one fixed gain from the linearisation at the goal (the SDC pair at x_goal with zero
velocity, which is the Jacobian linearisation of the error dynamics there), with the same
feedforward as SDRE and optional integral action. The gain is recomputed when the payload
(the model) changes."""

from __future__ import annotations

import numpy as np

from ..laws import LAW_LQR, CompiledLaw, integrate_clamped
from ..riccati import lqr_gain
from .base import Controller, LawParameter, as_vector
from .sdc import sdc_coupled, with_integral
from .sdre import feedforward_torque

__all__ = ["LQRController"]


class LQRController(Controller):
    """Parameters as :class:`~scara_mj.control.controllers.sdre.SDREController` (weights, feedforward,
    integral); ``goal``: linearisation point q (default: the trajectory's final point via
    ``set_goal``, else the first reference)."""

    # what the compiled law reads: an assignment tells the engine (Controller.law_changed)
    K = LawParameter(array=True)
    ilim = LawParameter(array=True)
    z = LawParameter(array=True)

    name = "lqr"

    def __init__(
        self,
        q_weights=(9.0, 9.0, 1.0e4),
        v_weights=(0.01, 0.01, 1.0),
        r_weights=(1.0, 1.0, 1.0),
        i_weights=(2000.0, 2000.0, 2.0e5),
        feedforward: bool = True,
        integral: bool = False,
        integral_limit=(0.5, 0.5, 0.05),
        goal=None,
    ):
        qw = as_vector("q_weights", q_weights, 3, nonneg=True)
        vw = as_vector("v_weights", v_weights, 3, nonneg=True)
        iw = as_vector("i_weights", i_weights, 3, nonneg=True)
        self.integral = bool(integral)
        self.Q = np.diag(np.concatenate([iw, qw, vw]) if self.integral else np.concatenate([qw, vw]))
        self.R = np.diag(as_vector("r_weights", r_weights, 3, positive=True))
        self.ilim = as_vector("integral_limit", integral_limit, 3, positive=True)
        self.feedforward = bool(feedforward)
        self.goal = None if goal is None else as_vector("goal", goal, 3)

    def reset(self, model, dt):
        """Store the model and dt; the gain is computed now if ``goal`` was given, else at ``set_goal``."""
        super().reset(model, dt)
        self.K = None
        self.z = np.zeros(3)
        if self.goal is not None:
            self._compute(self.goal)

    def set_goal(self, q_goal):
        """The trajectory's end: the linearisation point of the gain (unless ``goal`` was given)."""
        super().set_goal(q_goal)
        if self.goal is None:
            self._compute(np.asarray(q_goal, float))

    def _compute(self, q_goal):
        self.q_lin = np.asarray(q_goal, float)
        A, B = sdc_coupled(self.model, self.q_lin, np.zeros(3))
        if self.integral:
            A, B = with_integral(A, B)
        self.K, _ = lqr_gain(A, B, self.Q, self.R)

    def _model_changed(self, model, change):
        if self.K is not None:
            self._compute(self.q_lin)

    def __call__(self, t, q, qd, ref):
        if self.K is None:
            self._compute(ref.q)
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        e = q - ref.q
        if self.integral:
            x = np.concatenate([self.z, e, qd - ref.qd])
            integrate_clamped(self.z, e, self.dt, self.ilim)  # in place: shared with compiled_law
        else:
            x = np.concatenate([e, qd - ref.qd])
        u = -self.K @ x
        if self.feedforward:
            u = u + feedforward_torque(self.model, q, qd, ref)
        return u

    def compiled_law(self):
        """The same law as data for the compiled engine (:mod:`scara_mj.control.laws`); None
        until the gain exists (it is computed at ``set_goal`` or at the first step)."""
        if self.K is None or not self._law_is_unchanged(LQRController, "__call__", "_compute"):
            return None
        return CompiledLaw(
            LAW_LQR,
            self.model.constants,
            self.z,
            integral_limit=self.ilim,
            integral=self.integral,
            feedforward=self.feedforward,
            # self.K itself, shared (law_args copies only an array of another layout): a
            # change made in place reaches the compiled loop at the next step
            K=self.K,
        )
