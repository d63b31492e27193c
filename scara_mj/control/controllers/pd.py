"""PD plus gravity (and spring) compensation, optional integral action:

    tau = Kp (q_ref - q) + Kd (qd_ref - qd) + Ki z + G(q) + K_s (q - q_spring_ref)

The spring term is the static part of the passive forces, compensated like gravity."""

from __future__ import annotations

import numpy as np

from ..laws import LAW_PD, CompiledLaw, integrate_clamped
from .base import Controller, LawParameter, as_vector

__all__ = ["PDGravityController"]


class PDGravityController(Controller):
    """PD plus gravity and spring compensation, optional integral action (gains ``kp``, ``kd``, ``ki`` per
    joint, N m/rad and N/m and their rates)."""

    # what the compiled law reads: an assignment tells the engine (Controller.law_changed)
    kp = LawParameter(array=True)
    kd = LawParameter(array=True)
    ki = LawParameter(array=True)
    ilim = LawParameter(array=True)
    z = LawParameter(array=True)

    name = "pd"

    def __init__(
        self,
        kp=(4.0, 4.0, 150.0),
        kd=(0.55, 0.26, 7.6),
        ki=(0.0, 0.0, 0.0),
        integral: bool = False,
        integral_limit=(0.5, 0.5, 0.05),
    ):
        self.kp = as_vector("kp", kp, 3, nonneg=True)
        self.kd = as_vector("kd", kd, 3, nonneg=True)
        self.ki = as_vector("ki", ki, 3, nonneg=True)
        if integral and not np.any(self.ki > 0):
            self.ki = np.array([8.0, 8.0, 300.0])
        self.ilim = as_vector("integral_limit", integral_limit, 3, positive=True)

    def reset(self, model, dt):
        """Store the model and dt; the integral state starts at zero."""
        super().reset(model, dt)
        self.z = np.zeros(3)

    def __call__(self, t, q, qd, ref):
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        e, ed = ref.q - q, ref.qd - qd
        integrate_clamped(self.z, e, self.dt, self.ilim)  # in place: shared with compiled_law
        m = self.model
        return self.kp * e + self.kd * ed + self.ki * self.z + m.G(q) + m.stiffness_matrix() @ (q - m.spring_ref())

    def compiled_law(self):
        """The same law as data for the compiled engine (:mod:`scara_mj.control.laws`); None
        for a subclass that changes ``__call__``."""
        if not self._law_is_unchanged(PDGravityController):
            return None
        return CompiledLaw(
            LAW_PD, self.model.constants, self.z, kp=self.kp, kd=self.kd, ki=self.ki, integral_limit=self.ilim
        )
