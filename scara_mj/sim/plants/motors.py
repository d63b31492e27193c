"""The MuJoCo arm driven by three DC motors, voltages in."""

from __future__ import annotations

import mujoco
import numpy as np

from ...model.drives import Drives
from ...model.params import ScaraParams
from ..rates import DEFAULT_PHYSICS_RATE
from .base import Plant
from .mujoco import MujocoPlant


class MotorPlant(Plant):
    """The MuJoCo arm driven by three DC motors: the input is the voltage (3,).

    Each physics substep h integrates the armature current exactly for the voltage and the
    joint velocity held over h (i -> i_ss + (i - i_ss) exp(-h R / L)), and applies the
    mean motor force over h through the actuators. The driver saturates ``|V|`` at V_max and
    limits the voltage so that the steady current stays within I_max.
    """

    kind = "mujoco+motors"

    def __init__(
        self,
        params: ScaraParams,
        drives: Drives,
        physics_rate: float = DEFAULT_PHYSICS_RATE,
        integrator: str = "RK4",
        model=None,
    ):
        self.drives = drives
        self.params = params
        self.inner = MujocoPlant(params, physics_rate=physics_rate, integrator=integrator, model=model)
        self.m, self.d, self.site = self.inner.m, self.inner.d, self.inner.site
        self.physics_rate = physics_rate
        self.R, self.Lh = drives.vec("R"), drives.vec("L")
        self.k_tau, self.k_emf = drives.vec("k_tau"), drives.vec("k_emf")
        self.V_max, self.I_max = drives.vec("V_max"), drives.vec("I_max")
        self.i = np.zeros(3)
        self.history: dict[str, list] = {"current": [], "voltage": [], "torque": [], "power": []}

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)):
        """Reset the arm and the motors' currents and history."""
        self.inner.reset(q0, qd0)
        self.i = np.zeros(3)
        for v in self.history.values():
            v.clear()

    @property
    def input_limits(self) -> np.ndarray:
        """The drivers' voltage limits, V: a motor plant's input is the voltage."""
        return self.V_max

    def sensors(self) -> dict:
        """``{"current": (3,) A}``, the armature currents."""
        return {"current": self.i.copy()}

    def state_is_finite(self) -> bool:
        """The arm's state is finite."""
        return self.inner.state_is_finite()

    def tool_into(self, out: np.ndarray) -> None:
        """The arm's tool point into ``out``."""
        self.inner.tool_into(out)

    def step(self, V, dt):
        """Hold the voltages ``V`` (3,) for ``dt`` s: the current integrated exactly per substep, the mean
        motor force applied."""
        n = int(round(dt * self.physics_rate))
        h = 1.0 / self.physics_rate
        V = np.clip(np.asarray(V, float), -self.V_max, self.V_max)
        a = np.exp(-h * self.R / self.Lh)
        avg = (1.0 - a) / (h * self.R / self.Lh)
        i_sum = np.zeros(3)
        V_used = np.zeros(3)
        t0, watch = self.d.time, self.inner.watch
        for j in range(n):
            emf = self.k_emf * self.d.qvel[:3]
            # driver current limit: keep the steady current within +-I_max
            Vk = np.clip(V, emf - self.R * self.I_max, emf + self.R * self.I_max)
            i_ss = (Vk - emf) / self.R
            i_mean = i_ss + (self.i - i_ss) * avg
            self.i = i_ss + (self.i - i_ss) * a
            self.d.ctrl[:3] = self.k_tau * i_mean
            mujoco.mj_step(self.m, self.d)
            if watch.changed():
                self.inner.check_stable(t0, j)
            i_sum += i_mean
            V_used += Vk
        i_mean = i_sum / n
        self.history["current"].append(self.i.copy())
        self.history["voltage"].append(V_used / n)
        self.history["torque"].append(self.k_tau * i_mean)
        self.history["power"].append(V_used / n * i_mean)

    @property
    def time(self):
        return self.inner.time

    def state(self):
        """The arm's (q, qd)."""
        return self.inner.state()

    def tool(self):
        """The arm's tool point."""
        return self.inner.tool()

    def qpos_full(self):
        """The arm's qpos."""
        return self.inner.qpos_full()
