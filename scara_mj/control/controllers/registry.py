"""Finding controllers: :func:`make_controller` takes a built-in name (``sdre``, ``lqr``,
``computed_torque``, ``pd``), an entry point of the group ``scara_mj.controllers`` from an
installed package, or a ``package.module:Class`` string."""

from __future__ import annotations

import importlib
import inspect
from importlib.metadata import entry_points
from typing import Any, Callable

from .computed_torque import ComputedTorqueController
from .lqr import LQRController
from .pd import PDGravityController
from .sdre import SDREController

__all__ = ["register", "make_controller", "available_controllers", "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "scara_mj.controllers"

_BUILTINS: dict[str, Callable[..., Any]] = {c.name: c for c in (SDREController, LQRController,
                                                                  ComputedTorqueController, PDGravityController)}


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
            raise ValueError(f"controller {spec!r}: object has no {attr}() (see scara_mj.control.controllers.base)")
    return obj
