"""The controller plug-in API.

A controller is any object with

    reset(model, dt) -> None
        ``model``: :class:`scara_mj.dynamics.AnalyticModel` (M, C, G, passive for the
        current parameters and payload); ``dt``: the control period, s.
    __call__(t, q, qd, ref) -> tau
        ``t`` s; ``q``, ``qd`` the measured joint state, shape (3,); ``ref`` a
        :class:`Reference` (q, qd, qdd, each shape (3,)); returns joint forces, shape (3,)
        (N m, N m, N). The simulation saturates them at the actuator limits.

and optionally

    update_model(model)    the payload changed (grasp / release): new analytic model
    set_goal(q_goal)       the final point of the trajectory, before the run
    diagnostics() -> dict  scalars logged every control step (e.g. SDRE fallbacks)

The controller never sees MuJoCo. Subclassing :class:`Controller` gives the optional
methods for free. Controllers are found by :func:`make_controller` three ways: a built-in
name (``sdre``, ``lqr``, ``computed_torque``, ``pd``), an entry point of the group
``scara_mj.controllers`` from an installed package, or a ``package.module:Class`` string.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from ..dynamics import AnalyticModel

__all__ = ["Reference", "Controller", "ControllerProtocol", "register", "make_controller",
           "available_controllers", "ENTRY_POINT_GROUP", "as_vector"]

ENTRY_POINT_GROUP = "scara_mj.controllers"


@dataclass(frozen=True)
class Reference:
    """Reference at one instant: position, velocity, acceleration, each shape (3,)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@runtime_checkable
class ControllerProtocol(Protocol):
    def reset(self, model: AnalyticModel, dt: float) -> None: ...

    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Reference) -> np.ndarray: ...


class Controller:
    """Convenience base class: stores the model and dt; subclasses implement ``__call__``."""

    name = "controller"

    def reset(self, model: AnalyticModel, dt: float) -> None:
        self.model = model
        self.dt = float(dt)

    def update_model(self, model: AnalyticModel) -> None:
        self.model = model

    def set_goal(self, q_goal) -> None:
        self.q_goal = np.asarray(q_goal, float)

    def diagnostics(self) -> dict[str, float]:
        return {}

    def _law_is_unchanged(self, cls, *names: str) -> bool:
        """True when ``type(self)`` still uses ``cls``'s methods ``names`` (``__call__`` by
        default): a subclass that changes the law must not get ``cls``'s compiled law."""
        return all(getattr(type(self), n) is getattr(cls, n) for n in (names or ("__call__",)))

    def __call__(self, t, q, qd, ref):  # pragma: no cover - abstract
        raise NotImplementedError


def as_vector(name: str, value: Any, n: int, *, positive: bool = False, nonneg: bool = False) -> np.ndarray:
    """A setting as a float vector of length n (a scalar is broadcast), validated."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: expected a number or {n} numbers") from None
    if v.ndim == 0:
        v = np.full(n, float(v))
    if v.shape != (n,):
        raise ValueError(f"{name} = {value!r}: expected {n} numbers, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} = {value!r}: must be finite")
    if positive and np.any(v <= 0):
        raise ValueError(f"{name} = {value!r}: every entry must be > 0")
    if nonneg and np.any(v < 0):
        raise ValueError(f"{name} = {value!r}: every entry must be >= 0")
    return v


_BUILTINS: dict[str, Callable[..., Any]] = {}


def register(name: str):
    """Class decorator registering a built-in controller under ``name``."""

    def deco(cls):
        _BUILTINS[name] = cls
        cls.name = name
        return cls

    return deco


def available_controllers() -> dict[str, str]:
    """Name -> where it comes from ("builtin" or the entry point's value)."""
    from . import builtin  # noqa: F401  (registers the built-ins)

    out = {k: "builtin" for k in _BUILTINS}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        out.setdefault(ep.name, ep.value)
    return out


def _resolve(spec: str):
    from . import builtin  # noqa: F401

    if spec in _BUILTINS:
        return _BUILTINS[spec]
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == spec:
            return ep.load()
    if ":" in spec:
        mod, _, attr = spec.partition(":")
        try:
            obj = importlib.import_module(mod)
        except ImportError as e:
            raise ValueError(f"controller {spec!r}: cannot import module {mod!r} ({e})") from None
        for part in attr.split("."):
            if not hasattr(obj, part):
                raise ValueError(f"controller {spec!r}: module {mod!r} has no attribute {attr!r}")
            obj = getattr(obj, part)
        return obj
    raise ValueError(f"controller = {spec!r}: unknown; built-ins: {', '.join(sorted(_BUILTINS))}; "
                     f"installed ({ENTRY_POINT_GROUP}): "
                     f"{', '.join(sorted(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))) or 'none'}; "
                     f"or give 'package.module:Class'")


def make_controller(spec, **settings):
    """Instantiate a controller from a name, an entry point, a ``module:Class`` string, a
    class, or pass through an instance (then ``settings`` must be empty)."""
    if not isinstance(spec, str) and not inspect.isclass(spec) and not callable(getattr(spec, "reset", None)):
        raise ValueError(f"controller = {spec!r}: expected a name, a class or a controller object")
    if not isinstance(spec, str) and not inspect.isclass(spec):
        if settings:
            raise ValueError("controller settings given with a controller instance")
        obj = spec
    else:
        cls = _resolve(spec) if isinstance(spec, str) else spec
        label = spec if isinstance(spec, str) else getattr(cls, "__name__", repr(cls))
        try:
            sig = inspect.signature(cls)
            params = sig.parameters
            if not any(p.kind == p.VAR_KEYWORD for p in params.values()):
                unknown = sorted(set(settings) - set(params))
                if unknown:
                    raise ValueError(f"controller {label!r}: unknown setting(s) {', '.join(map(repr, unknown))}; "
                                     f"allowed: {', '.join(params) or 'none'}")
        except (TypeError, ValueError) as e:
            if isinstance(e, ValueError):
                raise
        obj = cls(**settings)
    for attr in ("reset", "__call__"):
        if not callable(getattr(obj, attr, None)):
            raise ValueError(f"controller {spec!r}: object has no {attr}() (see scara_mj.controllers.base)")
    return obj
