"""The controller plug-in API: :class:`Controller`, every hook declared here with its default.

A controller computes joint forces from the measured state and the reference; it never sees
MuJoCo, the plant or the loop. The simulation core calls, in this order::

    reset(model, dt)               once, before the first step
    set_goal(q_goal)               once, after reset: the trajectory's final point
    -- each control step --
    observe(sensors)               only when the plant has extra sensors (motor currents)
    __call__(t, q, qd, ref)        -> tau, shape (3,)
    diagnostics()                  -> {name: float}, logged with the step
    -- when a world changes the model (a box grasped or released) --
    update_model(model, change)    the new model is already in ``self.model``
    -- the compiled engine --
    compiled_law()                 -> the law as data, or None: the Python step runs
    after_compiled_run()           once, after the compiled engine finished the run

Only ``__call__`` is required; every other hook has a no-op default on :class:`Controller`,
and the core calls them without asking whether they exist. An object that is not a
:class:`Controller` but has ``reset`` and ``__call__`` is adapted by :func:`as_controller`
(its own optional methods are used where it has them). Controllers are found by name in
:mod:`.registry`.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ...model.dynamics import AnalyticModel

__all__ = [
    "Reference",
    "Controller",
    "ControllerProtocol",
    "LawParameter",
    "ModelChange",
    "as_controller",
    "as_vector",
    "controller_label",
    "HOOKS",
]

#: The optional hooks of :class:`Controller` (each with a documented no-op default).
HOOKS = ("set_goal", "observe", "diagnostics", "update_model", "compiled_law", "after_compiled_run")


def controller_label(c) -> str:
    """How a controller is named to the user: the ``name`` its own class (or the object)
    sets (a built-in's registered name), else its class name: a subclass of a built-in that
    sets none is shown by its own class name, not the built-in's."""
    name = vars(c).get("name") if hasattr(c, "__dict__") else None
    name = name or vars(type(c)).get("name")
    return name if isinstance(name, str) and name else type(c).__name__


@dataclass(frozen=True)
class Reference:
    """Reference at one instant: position, velocity, acceleration, each shape (3,)
    (rad, rad, m; per second; per second squared)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass(frozen=True)
class ModelChange:
    """What changed the controller's model (the argument of :meth:`Controller.update_model`).

    kind : ``"grasp"`` or ``"release"`` (a world may define others)
    object : the name of the object grasped or released
    payload_mass : kg, the mass the model now carries at the tool (0 after a release)
    t : s, when it happened
    """

    kind: str
    object: str
    payload_mass: float
    t: float


class LawParameter:
    """A controller attribute that its compiled law reads: assigning it calls the
    controller's :meth:`Controller.law_changed`, so the compiled engine reads the law again
    before the next step (an assignment is never silently ignored). ``array=True``: the value
    is stored as a C-contiguous float64 array, the memory the law shares, so that an edit in
    place (``ctrl.kp[0] = 5``) reaches the law too."""

    def __init__(self, array: bool = False):
        self.array = array
        self.name = ""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        try:
            return obj.__dict__[self.name]
        except KeyError:
            raise AttributeError(f"{type(obj).__name__!r} object has no attribute {self.name!r}") from None

    def __set__(self, obj, value) -> None:
        if self.array and value is not None:
            value = np.ascontiguousarray(value, dtype=np.float64)
        if obj.__dict__.get(self.name) is value:  # (x += y: the same array, edited in place)
            return
        obj.__dict__[self.name] = value
        obj.law_changed()


@runtime_checkable
class ControllerProtocol(Protocol):
    """The least an object must have to be used as a controller (see :func:`as_controller`)."""

    def reset(self, model: AnalyticModel, dt: float) -> None:
        """Before the first step: the analytic model and the control period ``dt`` (s)."""

    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Reference) -> np.ndarray:
        """The joint forces (3,) (N m, N m, N) at time ``t`` for measured ``q``, ``qd`` (3,)."""


class Controller:
    """Base class of controllers: every optional hook with a no-op default.

    Subclasses implement :meth:`__call__`, and may override any hook. A subclass may set
    ``name`` (shown in progress bars, logs, tables and errors; default: the class name) and
    ``settings_schema`` (``{"setting": kind}``, a kind of
    :data:`~scara_mj.control.controllers.registry.SETTING_KINDS`: ``"bool"``, ``"str"``,
    ``"number"``, ``"integer"``, ``"numbers"``, ``"numbers3"``, ``"any"``, a number kind
    optionally with its range, ``"numbers3 >= 0"``, ``"integer in [1, 100]"``: how scenario
    files' ``[controller.settings]`` are checked; default: read from the constructor's
    annotations and defaults).

    Attributes set by the core: ``model`` (the :class:`~scara_mj.model.dynamics.AnalyticModel`
    in use: replaced at every model change, whatever ``update_model`` does), ``dt`` (s),
    ``q_goal`` (3,), ``payload_mass`` (kg, at the tool; 0 without a payload).
    """

    model = LawParameter()  # a new model: new constants for the compiled law
    dt: float

    def law_changed(self) -> None:
        """Tell the compiled engine that this controller's law changed in a way it cannot see
        (new arrays, a new model): it reads :meth:`compiled_law` again before the next step.
        Assigning a :class:`LawParameter` (the built-ins' gains) calls it; an edit in place of
        an array the law shares (``ctrl.kp[0] = 5``) needs no call, the law reads the same
        memory."""
        self._law_version = self.law_version + 1

    @property
    def law_version(self) -> int:
        """How many times :meth:`law_changed` was called (the engine compares it)."""
        return self.__dict__.get("_law_version", 0)

    def reset(self, model: AnalyticModel, dt: float) -> None:
        """Before the first step: the model and the control period (s). Subclasses that
        override it call ``super().reset(model, dt)``."""
        self.model = model
        self.dt = float(dt)
        self.payload_mass = float(model.params.payload_mass)

    def set_goal(self, q_goal) -> None:
        """After :meth:`reset`: the trajectory's final point (3,). Default: kept as ``q_goal``."""
        self.q_goal = np.asarray(q_goal, float)

    def observe(self, sensors: Mapping[str, np.ndarray]) -> None:
        """Before each step, on a plant with extra sensors (``{"current": (3,) A}`` on the
        motor plant). Default: nothing."""

    def diagnostics(self) -> dict[str, float]:
        """Scalars logged every step (``diag_NAME`` in log.npz, column ``NAME`` in log.csv,
        ``diag_NAME_final`` in metrics.json). Default: none."""
        return {}

    def update_model(self, model: AnalyticModel, change: ModelChange | None = None) -> None:
        """The model changed (a box grasped or released, ``change`` says which and what it
        weighs); ``self.model`` and ``self.payload_mass`` are already the new ones.
        Default: nothing. Override it to recompute what depends on the model (a gain)."""

    def compiled_law(self):
        """The law for the compiled engine: a :class:`scara_mj.control.laws.CompiledLaw` (the
        built-ins) or a :class:`scara_mj.control.plugin_law.PluginLaw` (a plug-in's numba
        kernel); None (default): the run takes the Python step."""
        return None

    def after_compiled_run(self) -> None:
        """Once, when the compiled engine has run to the end (bring Python-side state, such
        as a last gain, up to date). Default: nothing."""

    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray, ref: Reference) -> np.ndarray:
        """The joint forces (3,) (N m, N m, N) at time ``t`` (s) for the measured ``q``, ``qd``
        (3,) and the reference ``ref``. The core saturates them at the actuator limits."""
        raise NotImplementedError(f"{type(self).__name__}.__call__: a controller computes the force")

    # ---- for the core --------------------------------------------------------------------
    def take_model(self, model: AnalyticModel, change: ModelChange | None = None) -> None:
        """What the core calls at a model change: stores the model, then calls the hook
        :meth:`update_model` (so an override that forgets ``super()`` cannot keep the old
        model)."""
        self.model = model
        self.payload_mass = float(model.params.payload_mass)
        self._model_changed(model, change)
        self.update_model(model, change)

    def _model_changed(self, model: AnalyticModel, change: ModelChange | None) -> None:
        """A built-in's own response to a new model (a gain, a kernel's constants), before the
        user's hook: kept apart so that overriding :meth:`update_model` cannot skip it."""

    def _law_is_unchanged(self, cls, *names: str) -> bool:
        """True when ``type(self)`` still uses ``cls``'s methods ``names`` (``__call__`` by
        default): a subclass that changes the law must not get ``cls``'s compiled law."""
        return all(getattr(type(self), n) is getattr(cls, n) for n in (names or ("__call__",)))

    def _diagnostics_are(self, cls) -> bool:
        """True when ``diagnostics`` is ``cls``'s own (a compiled law logs those itself; an
        override is Python and needs the Python step)."""
        return type(self).diagnostics is cls.diagnostics


class _Adapted(Controller):
    """A plain object with ``reset`` and ``__call__`` as a :class:`Controller`: its own
    optional methods where it has them (looked up once, here), the defaults elsewhere."""

    def __init__(self, obj):
        self.wrapped = obj
        self.name = controller_label(obj)
        self._call = obj.__call__
        for hook in HOOKS:
            own = getattr(obj, hook, None)
            if callable(own):
                setattr(self, f"_own_{hook}", own)

    def reset(self, model, dt):
        super().reset(model, dt)
        self.wrapped.reset(model, dt)

    def __call__(self, t, q, qd, ref):
        return self._call(t, q, qd, ref)

    def set_goal(self, q_goal):
        super().set_goal(q_goal)
        own = getattr(self, "_own_set_goal", None)
        if own is not None:
            own(q_goal)

    def observe(self, sensors):
        own = getattr(self, "_own_observe", None)
        if own is not None:
            own(sensors)

    def diagnostics(self):
        own = getattr(self, "_own_diagnostics", None)
        return own() if own is not None else {}

    def update_model(self, model, change=None):
        own = getattr(self, "_own_update_model", None)
        if own is not None:
            n = _positional_arity(own)
            own(model, change) if n >= 2 else own(model)

    def compiled_law(self):
        own = getattr(self, "_own_compiled_law", None)
        return own() if own is not None else None

    def after_compiled_run(self):
        own = getattr(self, "_own_after_compiled_run", None)
        if own is not None:
            own()

    def __getattr__(self, attr):
        # Attributes of the user's object (gains, counters) stay readable through the adapter.
        if attr == "wrapped":
            raise AttributeError(attr)
        return getattr(self.wrapped, attr)


def _positional_arity(f) -> int:
    try:
        ps = inspect.signature(f).parameters.values()
    except (TypeError, ValueError):
        return 1
    if any(p.kind == p.VAR_POSITIONAL for p in ps):
        return 2
    return sum(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) for p in ps)


def as_controller(obj) -> Controller:
    """``obj`` as a :class:`Controller`: itself if it is one, else adapted (it must have
    ``reset`` and ``__call__``). A class instead of an instance is refused by name."""
    if isinstance(obj, Controller):
        return obj
    if inspect.isclass(obj):
        raise ValueError(
            f"controller = {obj.__name__} is a class: pass an instance ({obj.__name__}()) or its "
            f"name, or make_controller({obj.__name__}, **settings)"
        )
    for attr in ("reset", "__call__"):
        if not callable(getattr(obj, attr, None)):
            raise ValueError(
                f"controller {obj!r}: object has no {attr}() (subclass "
                "scara_mj.control.Controller: it declares every hook)"
            )
    return _Adapted(obj)


def as_vector(name: str, value: Any, n: int, *, positive: bool = False, nonneg: bool = False) -> np.ndarray:
    """A setting as a float vector of length n (a scalar is broadcast), validated."""
    if isinstance(value, (str, bytes, bool, np.bool_)) or (
        isinstance(value, (list, tuple)) and any(isinstance(v, (str, bytes, bool, np.bool_)) for v in value)
    ):
        raise ValueError(f"{name} = {value!r}: expected a number or {n} numbers")
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: expected a number or {n} numbers") from None
    if v.ndim == 0:
        v = np.full(n, float(v))
    if v.shape != (n,):
        raise ValueError(f"{name} = {value!r}: expected {n} numbers, got shape {v.shape}")
    bound = "> 0" if positive else ">= 0" if nonneg else ""
    if not np.all(np.isfinite(v)):
        i = int(np.argmax(~np.isfinite(v)))
        raise ValueError(
            f"{name} = {value!r}: {name}[{i}] = {float(v[i])!r} is not finite; every entry must be finite"
            + (f" and {bound}" if bound else "")
        )
    if (positive and np.any(v <= 0)) or (nonneg and np.any(v < 0)):
        i = int(np.argmax(v <= 0 if positive else v < 0))
        raise ValueError(f"{name} = {value!r}: every entry must be {bound} ({name}[{i}] = {float(v[i])!r})")
    return v
