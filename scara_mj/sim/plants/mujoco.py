"""The arm (and any scene: boxes, pads) in MuJoCo, joint forces in."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ...model.mjcf import build_model
from ...model.params import ScaraParams
from ..instability import Watch, unstable_error
from ..rates import DEFAULT_PHYSICS_RATE
from .base import MujocoHandles, Plant


class MujocoPlant(Plant):
    """The arm in MuJoCo. ``q = qpos[:3]`` (the arm joints come first in the MJCF).

    A step stops at the first physics step in which MuJoCo reports a NaN, inf or huge value
    (its instability warnings, :mod:`scara_mj.sim.instability`): it raises
    :class:`~scara_mj.sim.errors.SimulationUnstable` instead of going on from the state
    MuJoCo reset the data to, and MuJoCo prints nothing (the error says it).

    Parameters
    ----------
    params : ScaraParams
    physics_rate : float
        Physics steps per second (timestep = 1 / physics_rate).
    integrator : str
        MuJoCo integrator ("RK4", "implicitfast", "implicit", "Euler").
    model : mujoco.MjModel, optional
        A prebuilt model (e.g. a pick-and-place scene); otherwise built from ``params``.
    """

    kind = "mujoco"

    def __init__(
        self, params: ScaraParams, physics_rate: float = DEFAULT_PHYSICS_RATE, integrator: str = "RK4", model=None
    ):
        self._mj = mujoco
        self.params = params
        self.m = model if model is not None else build_model(params, timestep=1.0 / physics_rate, integrator=integrator)
        if model is not None:
            self.m.opt.timestep = 1.0 / physics_rate
        self.d = mujoco.MjData(self.m)
        self.integrator = integrator
        self.physics_rate = physics_rate
        self.site = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self.watch = Watch(self.m, self.d)
        self.watch.arm()

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)) -> None:
        """mj_resetData, then the arm's joints at (q0, qd0) and mj_forward; the instability
        warnings armed."""
        self._mj.mj_resetData(self.m, self.d)
        self.d.qpos[:3] = q0
        self.d.qvel[:3] = qd0
        self._mj.mj_forward(self.m, self.d)
        self.watch.arm()

    def step(self, tau, dt: float) -> None:
        """The force ``tau`` into ctrl, then physics_rate x dt MuJoCo steps (one at a time:
        :class:`~scara_mj.sim.errors.SimulationUnstable` at the first that MuJoCo reports
        unstable)."""
        n = int(round(dt * self.physics_rate))
        m, d, mj_step, watch = self.m, self.d, self._mj.mj_step, self.watch
        d.ctrl[:3] = tau
        t0 = d.time
        for j in range(n):
            mj_step(m, d)
            if watch.changed():
                self.check_stable(t0, j)

    def check_stable(self, t0: float, substep: int) -> None:
        """After physics step ``substep`` of a control step that began at MuJoCo time ``t0``:
        raise :class:`~scara_mj.sim.errors.SimulationUnstable` if a watched warning fired
        (else the warnings were cleared by someone else: armed again)."""
        hit = self.watch.fired()
        if hit is None:
            self.watch.arm()
            return
        w, info = hit
        raise unstable_error(self.m, w, info, t0 + substep * float(self.m.opt.timestep), None, substep)

    @property
    def time(self) -> float:
        return float(self.d.time)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The arm's (qpos[:3], qvel[:3]), copies."""
        return self.d.qpos[:3].copy(), self.d.qvel[:3].copy()

    def state_is_finite(self) -> bool:
        """Whether the arm's joint positions are finite (no copy: checked every step)."""
        qp = self.d.qpos
        return math.isfinite(qp[0] + qp[1] + qp[2])

    def tool(self) -> np.ndarray:
        """Tool point (3,) of the current state. MuJoCo's ``site_xpos`` is what the last
        step computed *before* integrating (one physics step old); ``mj_kinematics``
        brings it to the current qpos (the next step recomputes it anyway)."""
        out = np.empty(3)
        self.tool_into(out)
        return out

    def qpos_full(self) -> np.ndarray:
        """All of qpos (boxes included), a copy."""
        return self.d.qpos.copy()

    def tool_into(self, out: np.ndarray) -> None:
        """The tool point of the current state into ``out`` (3,) (no intermediate copy)."""
        self._mj.mj_kinematics(self.m, self.d)
        out[:] = self.d.site_xpos[self.site]

    def compiled_handles(self) -> MujocoHandles:
        """The model, data, tool site and physics rate."""
        return MujocoHandles(self.m, self.d, int(self.site), float(self.physics_rate))
