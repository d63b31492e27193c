"""Finding controllers: :func:`make_controller` takes a built-in name (``sdre``, ``lqr``,
``computed_torque``, ``pd``), an entry point of the group ``scara_mj.controllers`` from an
installed package, or a ``package.module:Class`` string."""

from __future__ import annotations

import importlib
import inspect
import numbers
from importlib.metadata import entry_points
from typing import Any, Callable

import numpy as np

from .computed_torque import ComputedTorqueController
from .lqr import LQRController
from .pd import PDGravityController
from .sdre import SDREController

__all__ = ["BUILTIN_NAMES", "register", "make_controller", "available_controllers", "ENTRY_POINT_GROUP", "check_settings",
           "setting_kind"]

#: The kinds a setting can be declared as (``settings_schema = {"name": kind}`` on a
#: controller class, or read from its constructor's annotations and defaults).
SETTING_KINDS = {"bool": "true or false (a TOML boolean)", "str": "a string", "number": "a number",
                 "numbers": "a number or a list of numbers", "any": "anything"}


def one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def setting_kind(param: inspect.Parameter, schema: dict | None = None) -> str:
    """The kind of a constructor parameter: from the class's ``settings_schema``, else its
    annotation, else the type of its default; "any" when none says."""
    if schema and param.name in schema:
        kind = schema[param.name]
        if kind not in SETTING_KINDS:
            raise ValueError(f"settings_schema[{param.name!r}] = {kind!r}: choose one of {', '.join(SETTING_KINDS)}")
        return kind
    ann, default = param.annotation, param.default
    ann = getattr(ann, "__name__", ann)
    if ann == "bool" or isinstance(default, bool):
        return "bool"
    if ann == "str" or isinstance(default, str):
        return "str"
    if ann in ("int", "float") or (isinstance(default, numbers.Real) and not isinstance(default, bool)):
        return "number"
    if isinstance(default, (tuple, list)) and default and all(
            isinstance(v, numbers.Real) and not isinstance(v, bool) for v in default):
        return "numbers"
    return "any"


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _matches(kind: str, v) -> bool:
    if kind == "bool":
        return isinstance(v, (bool, np.bool_))
    if kind == "str":
        return isinstance(v, str)
    if kind == "number":
        return _is_number(v)
    if kind == "numbers":
        if _is_number(v):
            return True
        return isinstance(v, (list, tuple, np.ndarray)) and all(_is_number(x) for x in np.ravel(np.asarray(v, object)))
    return True


def check_settings(cls, params, settings: dict, label: str) -> None:
    """Each setting must have the kind its parameter declares (:func:`setting_kind`): a
    boolean is a TOML boolean (``"false"`` is refused, not read as true), a number a number.
    One line naming the setting and the kind expected."""
    schema = getattr(cls, "settings_schema", None)
    for name, value in settings.items():
        if name not in params:
            continue
        kind = setting_kind(params[name], schema)
        if not _matches(kind, value):
            raise ValueError(f"controller {label!r}: setting {name} = {value!r}: expected {SETTING_KINDS[kind]}, "
                             f"got {type(value).__name__}")

ENTRY_POINT_GROUP = "scara_mj.controllers"

_BUILTINS: dict[str, Callable[..., Any]] = {c.name: c for c in (SDREController, LQRController,
                                                                  ComputedTorqueController, PDGravityController)}
#: The built-in controllers' names, in the order tables list them.
BUILTIN_NAMES = tuple(_BUILTINS)


def register(name: str):
    """Class decorator registering a controller under ``name`` (for this process; an entry
    point registers it for every user of an installed package)."""

    def deco(cls):
        _BUILTINS[name] = cls
        cls.name = name
        return cls

    return deco


def available_controllers() -> dict[str, str]:
    """Name -> where it comes from ("builtin" or the entry point's value)."""
    out = {k: "builtin" for k in _BUILTINS}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        out.setdefault(ep.name, ep.value)
    return out


def _resolve(spec: str):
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
            params = inspect.signature(cls).parameters
        except (TypeError, ValueError):     # no signature to read (a builtin or C type)
            params = {}
        if params and not any(p.kind == p.VAR_KEYWORD for p in params.values()):
            unknown = sorted(set(settings) - set(params))
            if unknown:
                raise ValueError(f"controller {label!r}: unknown setting(s) {', '.join(map(repr, unknown))}; "
                                 f"allowed: {', '.join(params) or 'none'}")
        check_settings(cls, params, settings, label)
        try:
            obj = cls(**settings)
        except (ValueError, TypeError) as e:
            raise ValueError(f"controller {label!r}: {one_line(e)}") from None
        except Exception as e:  # noqa: BLE001 - a user's constructor: say what it raised, in one line
            raise ValueError(f"controller {label!r} failed to start: {type(e).__name__}: {one_line(e)}") from None
    for attr in ("reset", "__call__"):
        if not callable(getattr(obj, attr, None)):
            raise ValueError(f"controller {spec!r}: object has no {attr}() (see scara_mj.control.controllers.base)")
    return obj
