"""Finding controllers: :func:`make_controller` takes a built-in name (``sdre``, ``lqr``,
``computed_torque``, ``pd``), an entry point of the group ``scara_mj.controllers`` from an
installed package, or a ``package.module:Class`` string."""

from __future__ import annotations

import inspect
import numbers
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

import numpy as np

from ...plugins import find_plugin, plugin_home, raised_at
from ...schema import Bounds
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
#: controller class, or read from its constructor's annotations and defaults). A number
#: kind may carry bounds after it: ``"number > 0"``, ``"numbers3 >= 0"``, ``"integer in [1, 100]"``,
#: ``"number in (0, 1]"`` (:data:`BOUNDED_KINDS`; a list's bounds hold for every entry).
SETTING_KINDS = {
    "bool": "true or false (a TOML boolean)",
    "str": "a string",
    "number": "a finite number",
    "integer": "an integer",
    "numbers": "a finite number or a non-empty list of finite numbers",
    "numbers3": "a finite number or a list of 3 finite numbers",
    "any": "anything: passed to the constructor unchecked (the constructor checks it)",
}
#: The kinds that take bounds (``"number >= 0"``).
BOUNDED_KINDS = ("number", "integer", "numbers", "numbers3")

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_BOUND = re.compile(
    rf"^\s*(?P<kind>\w+)\s*(?:(?P<op>>=|>|<=|<)\s*(?P<x>{_NUM})"
    rf"|in\s*(?P<lb>[\[(])\s*(?P<lo>{_NUM})\s*,\s*(?P<hi>{_NUM})\s*(?P<rb>[\])]))?\s*$"
)


@dataclass(frozen=True)
class _Spec:
    """A declared kind and the range of its numbers (a list's: of each entry)."""

    kind: str
    bounds: Bounds = Bounds()

    @property
    def expected(self) -> str:
        """What a value must be, with the range: "a finite number >= 0"."""
        text, b = SETTING_KINDS[self.kind], self.bounds.text
        if not b:
            return text
        return f"{text}, each {b}" if self.kind in ("numbers", "numbers3") else f"{text} {b}"


def one_line(e: BaseException) -> str:
    """An exception's message on one line (its type name when it has none)."""
    return " ".join(str(e).split()) or type(e).__name__


def setting_kind(param: inspect.Parameter, schema: dict | None = None) -> str:
    """The kind of a constructor parameter: from the class's ``settings_schema`` (its kind,
    without the bounds), else its annotation (``bool``, ``str``, ``int`` (an integer),
    ``float``, ``np.ndarray``/``list``/``tuple``), else the type of its default (a number is
    a ``number``, a default of 3 numbers makes it ``numbers3``); "any" when none says."""
    if schema and param.name in schema:
        return _schema_spec(param.name, schema).kind
    ann, default = param.annotation, param.default
    ann = getattr(ann, "__name__", ann)
    if isinstance(ann, str):
        ann = ann.split("[")[0].split(".")[-1].strip()
    if ann == "bool" or isinstance(default, bool):
        return "bool"
    if ann == "str" or isinstance(default, str):
        return "str"
    if ann == "int":
        return "integer"
    if ann == "float" or (isinstance(default, numbers.Real) and not isinstance(default, bool)):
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


def _schema_spec(name: str, schema: dict) -> _Spec:
    """The declared kind of setting ``name`` (``"numbers3 >= 0"``) read; one line naming it when
    it is not one of :data:`SETTING_KINDS` or its bounds cannot be read."""
    text = schema[name]
    m = _BOUND.match(text) if isinstance(text, str) else None
    if m is None or m["kind"] not in SETTING_KINDS:
        raise ValueError(
            f"settings_schema[{name!r}] = {text!r}: choose one of {', '.join(SETTING_KINDS)}, "
            f"a number kind optionally with bounds (e.g. 'number >= 0', 'integer in [1, 100]')"
        )
    kind = m["kind"]
    if (m["op"] or m["lb"]) and kind not in BOUNDED_KINDS:
        raise ValueError(f"settings_schema[{name!r}] = {text!r}: bounds apply to {', '.join(BOUNDED_KINDS)} only")
    if m["op"]:
        x = float(m["x"])
        if m["op"].startswith(">"):
            return _Spec(kind, Bounds(low=x, low_open=m["op"] == ">"))
        return _Spec(kind, Bounds(high=x, high_open=m["op"] == "<"))
    if m["lb"]:
        lo, hi = float(m["lo"]), float(m["hi"])
        if not lo < hi:
            raise ValueError(f"settings_schema[{name!r}] = {text!r}: the lower bound must be below the upper one")
        return _Spec(kind, Bounds(lo, hi, low_open=m["lb"] == "(", high_open=m["rb"] == ")"))
    return _Spec(kind)


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _entries(value, path: str = "") -> Iterator[tuple[str, Any]]:
    """(index text, entry) of every entry of a nested list, tuple or array: ``("[1][0]", x)``."""
    if isinstance(value, np.generic) or (isinstance(value, np.ndarray) and value.ndim == 0):
        value = value.item()  # shown as 0.5, not np.float64(0.5)
    if isinstance(value, (list, tuple, np.ndarray)):
        for i, v in enumerate(value):
            yield from _entries(v, f"{path}[{i}]")
    else:
        yield path, value


def _setting_error(spec: _Spec, name: str, value) -> str | None:
    """Why ``value`` is not a setting of ``spec`` (what follows "setting "), None if it is one."""
    kind, expect = spec.kind, spec.expected
    if isinstance(value, np.generic):
        value = value.item()
    if kind == "bool":
        return (
            None
            if isinstance(value, (bool, np.bool_))
            else f"{name} = {value!r}: expected {expect}, got {type(value).__name__}"
        )
    if kind == "str":
        return None if isinstance(value, str) else f"{name} = {value!r}: expected {expect}, got {type(value).__name__}"
    if kind == "any":
        return None
    if kind == "integer":
        if not isinstance(value, (numbers.Integral, np.integer)) or isinstance(value, (bool, np.bool_)):
            return f"{name} = {value!r}: expected {expect}, got {type(value).__name__}"
        return None if spec.bounds.contains(float(value)) else f"{name} = {value!r}: {spec.bounds.violation()}"
    if _is_number(value):
        if not np.isfinite(value):
            return f"{name} = {value!r} is not finite; expected {expect}"
        return None if spec.bounds.contains(float(value)) else f"{name} = {value!r}: {spec.bounds.violation()}"
    if kind == "number" or not isinstance(value, (list, tuple, np.ndarray)):
        return f"{name} = {value!r}: expected {expect}, got {type(value).__name__}"
    entries = list(_entries(value))
    for where, x in entries:
        if not _is_number(x):
            return f"{name}{where} = {x!r} is not a number; expected {expect}"
    if not entries:
        return f"{name} = {value!r}: expected {expect}, got an empty list"
    if kind == "numbers3" and len(entries) != 3:
        return f"{name} = {value!r}: expected {expect}, got {len(entries)} numbers"
    for where, x in entries:
        if not np.isfinite(x):
            return f"{name}{where} = {x!r} is not finite; expected {expect}"
        if not spec.bounds.contains(x):
            return f"{name}{where} = {x!r}: {spec.bounds.violation()}"
    return None


def check_settings(cls, params, settings: dict, label: str) -> None:
    """Each setting must be one the controller takes and have the kind it declares
    (:func:`setting_kind`; :data:`SETTING_KINDS`): a boolean is a TOML boolean (``"false"`` is
    refused, not read as true), a number a finite number within the declared bounds, 3
    numbers three, an integer an integer. With a ``settings_schema`` the schema is the list of
    settings, whatever the constructor's ``**kwargs`` accept. One line naming the setting (the
    entry of a list: ``kp[1]``) and what is expected."""
    schema = getattr(cls, "settings_schema", None)
    if schema is not None and not isinstance(schema, dict):
        raise ValueError(f"controller {label!r}: settings_schema must be a dict {{setting: kind}}")
    try:
        specs = {name: _schema_spec(name, schema or {}) for name in schema or {}}  # every declaration, used or not
    except ValueError as e:
        raise ValueError(f"controller {label!r}: {e}") from None
    takes_any = any(p.kind == p.VAR_KEYWORD for p in params.values())
    known = set(specs) | {n for n, p in params.items() if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)}
    unknown = sorted(set(settings) - known)
    if unknown and (schema is not None or not takes_any):
        raise ValueError(
            f"controller {label!r}: unknown setting(s) {', '.join(map(repr, unknown))}; "
            f"allowed: {', '.join(sorted(known)) or 'none'}"
        )
    for name, value in settings.items():
        if name in specs:
            spec = specs[name]
        elif name in params:
            spec = _Spec(setting_kind(params[name]))
        else:
            continue
        why = _setting_error(spec, name, value)
        if why is not None:
            raise ValueError(f"controller {label!r}: setting {why}")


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
            raise ValueError(f"controller {label!r}: {one_line(e)}{raised_at(e, [plugin_home(cls)])}") from e
        except ValueError as e:
            raise ValueError(f"controller {label!r}: {one_line(e)}{raised_at(e, [plugin_home(cls)])}") from e
        except Exception as e:  # noqa: BLE001 - a user's constructor: say what it raised, in one line
            where = raised_at(e, [plugin_home(cls)])
            raise ValueError(f"controller {label!r} failed to start: {type(e).__name__}: {one_line(e)}{where}") from e
    for attr in ("reset", "__call__"):
        if not callable(getattr(obj, attr, None)):
            raise ValueError(f"controller {spec!r}: object has no {attr}() (see scara_mj.control.controllers.base)")
    return obj
