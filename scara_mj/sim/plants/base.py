"""The plant protocol: the :class:`Plant` base class (what the simulation core drives), the
MuJoCo handles a plant may offer the compiled engine, and :func:`as_plant` for an object of
one's own."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..._deprecation import renamed
from ...model.params import ScaraParams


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
