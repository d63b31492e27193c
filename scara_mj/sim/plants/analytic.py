"""The closed-form model integrated by ``solve_ivp`` (DOP853)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ...model.dynamics import forward_dynamics
from ...model.kinematics import tool_position
from ...model.params import ScaraParams
from ..errors import SimulationError
from .base import Plant


class AnalyticPlant(Plant):
    """The closed-form model as the plant, integrated with ``scipy.integrate.solve_ivp``."""

    kind = "analytic"

    def __init__(self, params: ScaraParams, rtol: float = 1e-11, atol: float = 1e-12):
        self.params = params
        self.rtol, self.atol = rtol, atol
        self.t = 0.0

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)) -> None:
        """Start at (q0, qd0), time 0."""
        self.y = np.concatenate([np.asarray(q0, float), np.asarray(qd0, float)])
        self.t = 0.0

    def step(self, tau, dt: float) -> None:
        """Integrate the closed form for ``dt`` s under ``tau`` (DOP853)."""
        tau = np.asarray(tau, float)
        p = self.params
        f = lambda _t, y: np.concatenate([y[3:], forward_dynamics(p, y[:3], y[3:], tau)])
        sol = solve_ivp(f, (0.0, dt), self.y, method="DOP853", rtol=self.rtol, atol=self.atol)
        if not sol.success:
            raise SimulationError(f"analytic plant: integration failed at t = {self.t:.4f} s: {sol.message}")
        self.y = sol.y[:, -1]
        self.t += dt

    @property
    def time(self) -> float:
        return self.t

    def state(self):
        """(q, qd), copies."""
        return self.y[:3].copy(), self.y[3:].copy()

    def tool(self):
        """The tool point by forward kinematics."""
        return tool_position(self.params, self.y[:3])

    def qpos_full(self):
        """The joints' positions."""
        return self.y[:3].copy()
