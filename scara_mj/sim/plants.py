"""Plants: what the simulation core drives, behind one protocol (:class:`Plant`).

- :class:`MujocoPlant`: the arm (and any scene: boxes, pads) in MuJoCo, joint forces in.
- :class:`AnalyticPlant`: the closed-form model integrated by ``solve_ivp`` (DOP853).
- :class:`MotorPlant`: the MuJoCo arm driven by three DC motors, voltages in.

:func:`make_plant` is the one place that turns a plant name into a plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from .._deprecation import renamed
from ..model.drives import Drives
from ..model.dynamics import forward_dynamics
from ..model.kinematics import tool_position
from ..model.mjcf import build_model
from ..model.params import ScaraParams
from .choices import PLANTS
from .errors import SimulationError
from .instability import Watch, unstable_error
from .rates import DEFAULT_PHYSICS_RATE

__all__ = [
    "Plant",
    "MujocoHandles",
    "as_plant",
    "PLANT_REQUIRED",
    "MujocoPlant",
    "AnalyticPlant",
    "MotorPlant",
    "PLANTS",
    "make_plant",
]


@dataclass(frozen=True)
class MujocoHandles:
    """What the compiled engine needs of a plant: MuJoCo's model and data (it reads qpos and
    qvel, writes ctrl and calls ``mj_step`` on them), the tool site's id and the physics rate
    (substeps per control step = physics_rate x dt)."""

    model: object
    data: object
    tool_site: int
    physics_rate: float


class Plant:
    """Base class of plants: what the simulation core drives.

    Required (a subclass implements them): ``reset(q0, qd0)``, ``step(u, dt)`` (hold the
    input ``u`` (3,) for ``dt`` s; it may raise a
    :class:`~scara_mj.sim.errors.SimulationError`, e.g. the MuJoCo plants'
    :class:`~scara_mj.sim.errors.SimulationUnstable` when the physics blows up),
    ``state() -> (q, qd)`` (each (3,), the true joint state), ``tool() -> (3,)`` (the tool
    point of the current state, m), ``time`` (s).

    Optional, with these defaults:

    - ``kind`` (how logs name the plant): the class name;
    - ``input_limits`` (3,): the limits the core saturates the input at: the parameters'
      force limits (a motor plant: its voltages);
    - ``qpos_full()``: the joint positions (a scene with free bodies: all of ``qpos``, which
      videos replay; ``full_qpos()``, its spelling of earlier versions, is still called,
      with a deprecation warning, until the next release);
    - ``tool_into(out)``: :meth:`tool` written into ``out`` (3,) (a plant may avoid the copy);
    - ``state_is_finite()``: whether ``state()`` is finite (checked after every step);
    - ``sensors()``: extra measurements for the controller's ``observe`` (None: none);
    - ``compiled_handles()``: :class:`MujocoHandles` when the compiled engine can step this
      plant (None: the run takes the Python step).
    """

    params: ScaraParams

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        old = cls.__dict__.get("full_qpos")
        if old is not None and "qpos_full" not in cls.__dict__:  # a plant written for an earlier version
            renamed(f"{cls.__name__}.full_qpos()", f"{cls.__name__}.qpos_full()", "the same method")
            cls.qpos_full = old

    @property
    def kind(self) -> str:
        return type(self).__name__

    @property
    def input_limits(self) -> np.ndarray:
        return np.asarray(self.params.force_limits, float)

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)) -> None:
        """Start from joint position ``q0`` and velocity ``qd0`` (3,) each."""
        raise NotImplementedError

    def step(self, u, dt: float) -> None:
        """Hold the input ``u`` (3,) for ``dt`` s."""
        raise NotImplementedError

    @property
    def time(self) -> float:
        raise NotImplementedError

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd), the true joint state, (3,) each (copies)."""
        raise NotImplementedError

    def tool(self) -> np.ndarray:
        """The tool point (3,) of the current state, m."""
        raise NotImplementedError

    def qpos_full(self) -> np.ndarray:
        """Every position of the scene (default: the joints'), what a video replays."""
        return self.state()[0]

    def full_qpos(self) -> np.ndarray:
        """Deprecated spelling of :meth:`qpos_full` (until the next release)."""
        renamed("Plant.full_qpos()", "Plant.qpos_full()")
        return self.qpos_full()

    def tool_into(self, out: np.ndarray) -> None:
        """The tool point written into ``out`` (3,)."""
        out[:] = self.tool()

    def state_is_finite(self) -> bool:
        """Whether the state is finite (checked after every step)."""
        q, qd = self.state()
        return math.isfinite(float(q.sum() + qd.sum()))

    def sensors(self) -> dict | None:
        """Extra measurements for a controller's ``observe``, or None (default: none)."""
        return None

    def compiled_handles(self) -> MujocoHandles | None:
        """MuJoCo's model and data for the compiled engine, or None (default): the Python step."""
        return None


#: The methods a plant must have (the others have defaults on :class:`Plant`).
PLANT_REQUIRED = ("reset", "step", "state", "tool")


class _AdaptedPlant(Plant):
    """A plain object with the required plant methods as a :class:`Plant` (its own optional
    members where it has them)."""

    _OPTIONAL = ("kind", "input_limits", "qpos_full", "tool_into", "state_is_finite", "sensors", "compiled_handles")

    def __init__(self, obj):
        self.wrapped = obj
        self.params = obj.params
        for name in self._OPTIONAL:
            if self._has(obj, name):
                object.__setattr__(self, f"_own_{name}", True)
        self._qpos_full_name = "qpos_full"
        if not self._own("qpos_full") and self._has(obj, "full_qpos"):  # written for an earlier version
            renamed(f"{type(obj).__name__}.full_qpos()", f"{type(obj).__name__}.qpos_full()", "the same method")
            self._qpos_full_name, self._own_qpos_full = "full_qpos", True

    @staticmethod
    def _has(obj, name: str) -> bool:
        return hasattr(type(obj), name) or name in getattr(obj, "__dict__", {})

    def _own(self, name):
        return getattr(self, f"_own_{name}", False)

    kind = property(lambda self: self.wrapped.kind if self._own("kind") else type(self.wrapped).__name__)
    input_limits = property(
        lambda self: (
            np.asarray(self.wrapped.input_limits, float)
            if self._own("input_limits")
            else np.asarray(self.params.force_limits, float)
        )
    )
    time = property(lambda self: self.wrapped.time)

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)):
        self.wrapped.reset(q0, qd0)

    def step(self, u, dt):
        self.wrapped.step(u, dt)

    def state(self):
        return self.wrapped.state()

    def tool(self):
        return self.wrapped.tool()

    def qpos_full(self):
        return getattr(self.wrapped, self._qpos_full_name)() if self._own("qpos_full") else super().qpos_full()

    def tool_into(self, out):
        self.wrapped.tool_into(out) if self._own("tool_into") else super().tool_into(out)

    def state_is_finite(self):
        return self.wrapped.state_is_finite() if self._own("state_is_finite") else super().state_is_finite()

    def sensors(self):
        return self.wrapped.sensors() if self._own("sensors") else None

    def compiled_handles(self):
        return self.wrapped.compiled_handles() if self._own("compiled_handles") else None

    def __getattr__(self, attr):
        if attr == "wrapped" or attr.startswith("_own_"):
            raise AttributeError(attr)
        return getattr(self.wrapped, attr)


def as_plant(obj) -> Plant:
    """``obj`` as a :class:`Plant`: itself if it is one, else adapted (it must have ``params``
    and the methods of :data:`PLANT_REQUIRED`)."""
    if isinstance(obj, Plant):
        return obj
    missing = [m for m in PLANT_REQUIRED if not callable(getattr(obj, m, None))]
    if missing or not hasattr(obj, "params"):
        raise ValueError(
            f"plant {type(obj).__name__}: needs params and {', '.join(PLANT_REQUIRED)}() "
            f"(missing: {', '.join(missing + ([] if hasattr(obj, 'params') else ['params']))}); "
            "subclass scara_mj.sim.plants.Plant"
        )
    return _AdaptedPlant(obj)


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


def make_plant(
    kind: str,
    params: ScaraParams,
    *,
    physics_rate: float = DEFAULT_PHYSICS_RATE,
    integrator: str = "RK4",
    model=None,
    drives: Drives | None = None,
):
    """The plant ``kind`` ("mujoco" or "analytic": a scenario's ``[sim] physics``) for
    ``params``; with ``drives``, the MuJoCo arm driven by those DC motors (``params`` should
    then carry them: :func:`scara_mj.model.drives.with_drives`). ``model``: a prebuilt MuJoCo
    scene."""
    if kind not in PLANTS:
        raise ValueError(f"physics = {kind!r}: choose one of {', '.join(PLANTS)}")
    if kind == "analytic":
        if drives is not None or model is not None:
            raise ValueError("physics = 'analytic': no DC motors and no MuJoCo scene (use physics = 'mujoco')")
        return AnalyticPlant(params)
    if drives is not None:
        return MotorPlant(params, drives, physics_rate=physics_rate, integrator=integrator, model=model)
    return MujocoPlant(params, physics_rate=physics_rate, integrator=integrator, model=model)
