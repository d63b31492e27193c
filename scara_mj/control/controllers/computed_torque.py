"""Computed torque (inverse dynamics) control:

    tau = M(q) (qdd_ref + Kd (qd_ref - qd) + Kp (q_ref - q) + Ki z) + C(q, qd) qd + G(q) - passive(q, qd)

with Kp = wn^2, Kd = 2 zeta wn per joint (the error obeys e'' + Kd e' + Kp e = 0 on an
exact model)."""

from __future__ import annotations

import numpy as np

from ..laws import LAW_COMPUTED_TORQUE, CompiledLaw
from .base import Controller, LawParameter, as_vector

__all__ = ["ComputedTorqueController"]


class ComputedTorqueController(Controller):
    """Computed torque (inverse dynamics): tau = M(q) (qdd_r + Kd e' + Kp e + Ki z) + C(q, qd) qd + G(q) -
    passive, with Kp = wn^2, Kd = 2 zeta wn per joint."""

    # what the compiled law reads: an assignment tells the engine (Controller.law_changed)
    Kp = LawParameter(array=True)
    Kd = LawParameter(array=True)
    Ki = LawParameter(array=True)
    z = LawParameter(array=True)

    name = "computed_torque"

    def __init__(
        self,
        natural_frequency=(10.0, 10.0, 20.0),
        damping_ratio=(1.0, 1.0, 1.0),
        integral_gain=(0.0, 0.0, 0.0),
        integral: bool = False,
    ):
        wn = as_vector("natural_frequency", natural_frequency, 3, positive=True)
        zeta = as_vector("damping_ratio", damping_ratio, 3, positive=True)
        self.Kp, self.Kd = wn**2, 2 * zeta * wn
        self.Ki = as_vector("integral_gain", integral_gain, 3, nonneg=True)
        if integral and not np.any(self.Ki > 0):
            # With the integral, e3 + Kd e2 + Kp e1 + Ki e = 0 (e_k: k-th derivative) is
            # stable for Ki < Kd Kp (Routh); take a fifth of that bound.
            self.Ki = 0.2 * self.Kd * self.Kp

    def reset(self, model, dt):
        """Store the model and dt; the integral state starts at zero."""
        super().reset(model, dt)
        self.z = np.zeros(3)

    def __call__(self, t, q, qd, ref):
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        e, ed = ref.q - q, ref.qd - qd
        self.z += e * self.dt
        v = ref.qdd + self.Kd * ed + self.Kp * e + self.Ki * self.z
        m = self.model
        return m.M(q) @ v + m.C(q, qd) @ qd + m.G(q) - m.passive(q, qd)

    def compiled_law(self):
        """The same law as data for the compiled engine (:mod:`scara_mj.control.laws`); None
        for a subclass that changes ``__call__``."""
        if not self._law_is_unchanged(ComputedTorqueController):
            return None
        return CompiledLaw(LAW_COMPUTED_TORQUE, self.model.constants, self.z, kp=self.Kp, kd=self.Kd, ki=self.Ki)
