"""Finding controllers: :func:`make_controller` takes a built-in name (``sdre``, ``lqr``,
``computed_torque``, ``pd``), an entry point of the group ``scara_mj.controllers`` from an
installed package, or a ``package.module:Class`` string."""

from __future__ import annotations

import inspect
import numbers
import re
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

import numpy as np

from ...plugins import find_plugin
from .computed_torque import ComputedTorqueController
from .lqr import LQRController
from .pd import PDGravityController
from .sdre import SDREController

__all__ = [
    "BUILTIN_NAMES",
    "register",
    "make_controller",
    "available_controllers",
    "ENTRY_POINT_GROUP",
    "check_settings",
    "setting_kind",
]

#: The kinds a setting can be declared as (``settings_schema = {"name": kind}`` on a
#: controller class, or read from its constructor's annotations and defaults).
SETTING_KINDS = {
    "bool": "true or false (a TOML boolean)",
    "str": "a string",
    "number": "a number",
    "numbers": "a number or a list of numbers",
    "numbers3": "a number or a list of 3 numbers",
    "any": "anything",
}


def one_line(e: BaseException) -> str:
    """An exception's message on one line (its type name when it has none)."""
    return " ".join(str(e).split()) or type(e).__name__


def setting_kind(param: inspect.Parameter, schema: dict | None = None) -> str:
    """The kind of a constructor parameter: from the class's ``settings_schema``, else its
    annotation (``bool``, ``str``, ``int``/``float``, ``np.ndarray``/``list``/``tuple``), else
    the type of its default (a default of 3 numbers makes it ``numbers3``); "any" when none
    says."""
    if schema and param.name in schema:
        return _schema_kind(param.name, schema)
    ann, default = param.annotation, param.default
    ann = getattr(ann, "__name__", ann)
    if isinstance(ann, str):
        ann = ann.split("[")[0].split(".")[-1].strip()
    if ann == "bool" or isinstance(default, bool):
        return "bool"
    if ann == "str" or isinstance(default, str):
        return "str"
    if ann in ("int", "float") or (isinstance(default, numbers.Real) and not isinstance(default, bool)):
        return "number"
    if (
        isinstance(default, (tuple, list, np.ndarray))
        and len(default)
        and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in np.ravel(np.asarray(default, object)))
    ):
        return "numbers3" if len(default) == 3 else "numbers"
    if ann in ("ndarray", "list", "tuple", "Sequence"):
        return "numbers"
    return "any"


def _schema_kind(name: str, schema: dict) -> str:
    kind = schema[name]
    if kind not in SETTING_KINDS:
        raise ValueError(f"settings_schema[{name!r}] = {kind!r}: choose one of {', '.join(SETTING_KINDS)}")
    return kind


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _matches(kind: str, v) -> bool:
    if kind == "bool":
        return isinstance(v, (bool, np.bool_))
    if kind == "str":
        return isinstance(v, str)
    if kind == "number":
        return _is_number(v)
    if kind in ("numbers", "numbers3"):
        if _is_number(v):
            return True
        if not isinstance(v, (list, tuple, np.ndarray)):
            return False
        flat = np.ravel(np.asarray(v, object))
        return all(_is_number(x) for x in flat) and (kind == "numbers" or len(flat) == 3)
    return True


def check_settings(cls, params, settings: dict, label: str) -> None:
    """Each setting must be one the controller takes and have the kind it declares
    (:func:`setting_kind`): a boolean is a TOML boolean (``"false"`` is refused, not read as
    true), a number a number, 3 numbers three. With a ``settings_schema`` the schema is the
    list of settings, whatever the constructor's ``**kwargs`` accept. One line naming the
    setting and what is expected."""
    schema = getattr(cls, "settings_schema", None)
    if schema is not None and not isinstance(schema, dict):
        raise ValueError(f"controller {label!r}: settings_schema must be a dict {{setting: kind}}")
    takes_any = any(p.kind == p.VAR_KEYWORD for p in params.values())
    known = set(schema or {}) | {n for n, p in params.items() if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)}
    unknown = sorted(set(settings) - known)
    if unknown and (schema is not None or not takes_any):
        raise ValueError(
            f"controller {label!r}: unknown setting(s) {', '.join(map(repr, unknown))}; "
            f"allowed: {', '.join(sorted(known)) or 'none'}"
        )
    for name, value in settings.items():
        if schema and name in schema:
            kind = _schema_kind(name, schema)
        elif name in params:
            kind = setting_kind(params[name], schema)
        else:
            continue
        if not _matches(kind, value):
            got = (
                f"{len(np.ravel(np.asarray(value, object)))} numbers"
                if kind == "numbers3" and isinstance(value, (list, tuple, np.ndarray))
                else type(value).__name__
            )
            raise ValueError(
                f"controller {label!r}: setting {name} = {value!r}: expected {SETTING_KINDS[kind]}, got {got}"
            )


ENTRY_POINT_GROUP = "scara_mj.controllers"

_BUILTINS: dict[str, Callable[..., Any]] = {
    c.name: c for c in (SDREController, LQRController, ComputedTorqueController, PDGravityController)
}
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


def _resolve(spec: str, search_paths=()):
    return find_plugin(spec, _BUILTINS, ENTRY_POINT_GROUP, "controller", search_paths)


def make_controller(spec, *, search_paths=(), **settings):
    """A controller from a name, an entry point, a ``module:Class`` string (the module looked
    for on ``sys.path``, then in ``search_paths`` (a scenario's folder) and the current
    folder), a class, or an instance passed through (then ``settings`` must be empty).

    A class is instantiated with ``settings``, checked first (:func:`check_settings`). Note
    that a scenario's controller is instantiated twice: once when the scenario is loaded (to
    check its settings) and once per run; a constructor should have no side effects."""
    if not isinstance(spec, str) and not inspect.isclass(spec) and not callable(getattr(spec, "reset", None)):
        raise ValueError(f"controller = {spec!r}: expected a name, a class or a controller object")
    if not isinstance(spec, str) and not inspect.isclass(spec):
        if settings:
            raise ValueError("controller settings given with a controller instance")
        obj = spec
    else:
        cls = _resolve(spec, search_paths) if isinstance(spec, str) else spec
        label = spec if isinstance(spec, str) else getattr(cls, "__name__", repr(cls))
        if not inspect.isclass(cls) and not callable(cls):
            raise ValueError(f"controller {label!r}: {cls!r} is neither a class nor a factory")
        try:
            params = inspect.signature(cls).parameters
        except (TypeError, ValueError):  # no signature to read (a builtin or C type)
            params = {}
        check_settings(cls, params, settings, label)
        try:
            obj = cls(**settings)
        except TypeError as e:
            m = re.search(r"unexpected keyword argument '(\w+)'", str(e))
            if m:
                raise ValueError(
                    f"controller {label!r}: unknown setting {m.group(1)!r} (its constructor does not take it)"
                ) from None
            raise ValueError(f"controller {label!r}: {one_line(e)}") from None
        except ValueError as e:
            raise ValueError(f"controller {label!r}: {one_line(e)}") from None
        except Exception as e:  # noqa: BLE001 - a user's constructor: say what it raised, in one line
            raise ValueError(f"controller {label!r} failed to start: {type(e).__name__}: {one_line(e)}") from None
    for attr in ("reset", "__call__"):
        if not callable(getattr(obj, attr, None)):
            raise ValueError(f"controller {spec!r}: object has no {attr}() (see scara_mj.control.controllers.base)")
    return obj
