"""The controller plug-in API.

A controller is any object with

    reset(model, dt) -> None
        ``model``: :class:`scara_mj.model.dynamics.AnalyticModel` (M, C, G, passive for the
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
methods for free. Controllers are found by name in :mod:`.registry`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ...model.dynamics import AnalyticModel

__all__ = ["Reference", "Controller", "ControllerProtocol", "as_vector", "controller_label"]


def controller_label(c) -> str:
    """How a controller is named to the user: its ``name`` (a built-in's registered name,
    or one the class sets), else its class name."""
    name = getattr(c, "name", None)
    return name if isinstance(name, str) and name else type(c).__name__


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
    """Convenience base class: stores the model and dt; subclasses implement ``__call__``.

    A subclass may set ``name`` (shown in progress bars, logs, tables and errors); without
    one it is shown by its class name."""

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
    if isinstance(value, (str, bytes, bool, np.bool_)) or (
            isinstance(value, (list, tuple)) and any(isinstance(v, (str, bytes, bool, np.bool_)) for v in value)):
        raise ValueError(f"{name} = {value!r}: expected a number or {n} numbers")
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
