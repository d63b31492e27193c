"""Finding plug-ins by name: one rule for controllers, worlds and trajectory types (the lowest
layer: imports nothing of the package).

A name is looked up, in this order:

1. among the built-ins (and what was registered in this process);
2. among the entry points of the group (``scara_mj.controllers``, ``scara_mj.worlds``,
   ``scara_mj.trajectory_types``) of the installed packages;
3. as ``module:attribute`` (``package.module:Class``): the module is imported from
   ``sys.path``, then, if not found there, from the folder of the scenario file that names
   it and from the current folder (in that order), so a plug-in written beside a scenario
   works without installing it.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Mapping, Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

__all__ = ["find_plugin", "entry_point_names"]


def entry_point_names(group: str) -> list[str]:
    """The names installed packages register under ``group``, sorted."""
    return sorted(ep.name for ep in entry_points(group=group))


def _import(module: str, search: Sequence[Path]):
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name != module.split(".")[0] and e.name != module:
            raise  # the module was found but imports something missing
    for folder in search:
        folder = Path(folder).resolve()
        if not (folder / f"{module.split('.')[0]}.py").exists() and not (folder / module.split(".")[0]).is_dir():
            continue
        sys.path.insert(0, str(folder))
        try:
            return importlib.import_module(module)
        finally:
            sys.path.remove(str(folder))
    raise ModuleNotFoundError(module)


def find_plugin(
    spec: str, builtins: Mapping[str, Any], group: str, what: str, search: Sequence[str | Path] = ()
) -> Any:
    """The object ``spec`` names (see the module's docstring); ValueError naming what there
    is when nothing matches. ``search``: folders tried for ``module:attribute`` after
    ``sys.path`` (the scenario's folder; the current folder is always tried last)."""
    if spec in builtins:
        return builtins[spec]
    for ep in entry_points(group=group):
        if ep.name == spec:
            try:
                return ep.load()
            except Exception as e:  # noqa: BLE001 - a broken plug-in: say which, in one line
                raise ValueError(
                    f"{what} {spec!r}: the entry point {ep.value!r} of group {group} failed to load: "
                    f"{type(e).__name__}: {' '.join(str(e).split())}"
                ) from None
    if ":" in spec:
        mod, _, attr = spec.partition(":")
        folders = [*map(Path, search), Path.cwd()]
        try:
            obj = _import(mod, folders)
        except ModuleNotFoundError:
            raise ValueError(
                f"{what} {spec!r}: no module {mod!r} on sys.path, nor in {', '.join(str(f) for f in folders)}"
            ) from None
        except Exception as e:  # noqa: BLE001 - the module raised while importing
            raise ValueError(
                f"{what} {spec!r}: importing {mod!r} failed: {type(e).__name__}: {' '.join(str(e).split())}"
            ) from None
        for part in attr.split("."):
            if not hasattr(obj, part):
                raise ValueError(f"{what} {spec!r}: module {mod!r} has no attribute {attr!r}")
            obj = getattr(obj, part)
        return obj
    installed = entry_point_names(group)
    raise ValueError(
        f"{what} = {spec!r}: unknown; built-ins: {', '.join(sorted(builtins))}; installed ({group}): "
        f"{', '.join(installed) or 'none'}; or give 'package.module:Name'"
    )
