"""Finding plug-ins by name: one rule for controllers, worlds and trajectory types (the lowest
layer: imports nothing of the package).

A name is looked up, in this order:

1. among the built-ins (and what was registered in this process);
2. among the entry points of the group (``scara_mj.controllers``, ``scara_mj.worlds``,
   ``scara_mj.trajectory_types``) of the installed packages;
3. as ``module:attribute`` (``package.module:Class``). A module beside the scenario file that
   names it (``module.py`` or a package folder), else in the current folder, is that file: it
   is imported from there, so a plug-in written beside a scenario works without installing
   it. A module of that name this process already imported from another file (another
   scenario's module of the same name, a standard module such as ``signal``), or one that
   ``sys.path`` finds elsewhere, is refused, naming both files: Python imports a module
   name once per process. Without a file of that name beside the scenario or in the current
   folder, the module is imported from ``sys.path``.

An exception raised inside a plug-in is reported in one line; :func:`raised_at` names the
plug-in's file and line in it (the deepest frame of the traceback inside the plug-in).
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import sys
from collections.abc import Iterable, Mapping, Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

__all__ = ["find_plugin", "entry_point_names", "plugin_home", "raised_at", "CHECK_STEPS", "CHECK_TOL"]

#: Steps :func:`scara_mj.check_plugin` runs unless told otherwise. Here, not beside the check,
#: so the command line states them without importing MuJoCo to build its parser.
CHECK_STEPS = 500
#: Its tolerance: ``|python - compiled| <= tol * max(1, |python|)``, for each number compared.
CHECK_TOL = 1e-9

# Where the plug-ins loaded in this process live (a module file, or a package's folder): the
# frames of a traceback inside them are the plug-in's own (see raised_at).
_HOMES: set[Path] = set()
_PACKAGE = Path(__file__).resolve().parent  # scara_mj itself: not a plug-in


def entry_point_names(group: str) -> list[str]:
    """The names installed packages register under ``group``, sorted."""
    return sorted(ep.name for ep in entry_points(group=group))


# ---- where a plug-in's code lives ---------------------------------------------------------------
def _module_home(name: str, file: str | None) -> Path | None:
    """The file of a top-level module, or the folder of the top-level package of a
    submodule or package (``a.b.c`` in ``/x/a/b/c.py``: ``/x/a``)."""
    if not file:
        return None
    path = Path(file).resolve()
    up = name.count(".") + (path.stem == "__init__")
    if up > len(path.parents):  # a module name deeper than its path: its own file then
        up = 0
    home = path if up == 0 else path.parents[up - 1]
    return None if home == _PACKAGE or _PACKAGE in home.parents else home


def plugin_home(obj) -> Path | None:
    """Where the code of ``obj`` (a class, an instance, a function) lives: its module's file,
    or the folder of its top-level package; None for code without a file and for the
    package's own code."""
    target = obj if isinstance(obj, type) or hasattr(obj, "__code__") else type(obj)
    name = getattr(target, "__module__", None)
    mod = sys.modules.get(name) if isinstance(name, str) else None
    return _module_home(name, getattr(mod, "__file__", None)) if isinstance(name, str) and mod is not None else None


def _inside(file: str, homes: Iterable[Path]) -> bool:
    try:
        path = Path(file).resolve()
    except (OSError, ValueError):
        return False
    return any(path == h or h in path.parents for h in homes)


def raised_at(exc: BaseException, homes: Iterable[Path | None] | None = None) -> str:
    """Where ``exc`` was raised inside a plug-in, as ``" (at FILE:LINE, in FUNCTION)"``, or ``""``.

    Parameters
    ----------
    exc : BaseException
        The exception; its causes (``raise ... from``) and contexts are searched too, the
        innermost first.
    homes : iterable of Path or None, optional
        The plug-in's files or folders (see :func:`plugin_home`; None entries are skipped).
        Default: every plug-in :func:`find_plugin` loaded in this process.

    Returns
    -------
    str
        The deepest frame of the traceback in one of ``homes`` (a syntax error: its own file
        and line when that is in ``homes``); ``""`` when none is.
    """
    places = [Path(h) for h in (_HOMES if homes is None else homes) if h is not None]
    if not places:
        return ""
    chain: list[BaseException] = []
    e: BaseException | None = exc
    while e is not None and e not in chain:
        chain.append(e)
        e = e.__cause__ if e.__cause__ is not None else (None if e.__suppress_context__ else e.__context__)
    for e in reversed(chain):  # the innermost first: where it started
        if isinstance(e, SyntaxError) and e.filename and _inside(e.filename, places):
            return f" (at {e.filename}:{e.lineno})"
        found = None
        tb = e.__traceback__
        while tb is not None:
            code = tb.tb_frame.f_code
            if _inside(code.co_filename, places):
                found = f" (at {code.co_filename}:{tb.tb_lineno}, in {code.co_name})"
            tb = tb.tb_next
        if found:
            return found
    return ""


def _remember(obj, mod) -> None:
    for h in (_module_home(mod.__name__, getattr(mod, "__file__", None)), plugin_home(obj)):
        if h is not None:
            _HOMES.add(h)


# ---- importing module:attribute -------------------------------------------------------------------
def _where(mod) -> str:
    """The file a module (or a module's spec) was imported from, for a message."""
    file = getattr(mod, "__file__", None) or getattr(mod, "origin", None)
    if file and file not in ("built-in", "frozen", "namespace"):
        return str(Path(file).resolve())
    path = list(getattr(mod, "__path__", None) or getattr(mod, "submodule_search_locations", None) or [])
    return f"the folder(s) {', '.join(map(str, path))}" if path else "Python itself (a built-in module)"


def _beside(top: str, folders: Sequence[Path]) -> Path | None:
    """The file (``top.py``, ``top/__init__.py``) or namespace folder of module ``top`` in
    the first of ``folders`` that holds one."""
    for folder in folders:
        folder = Path(folder).resolve()
        for cand in (folder / f"{top}.py", folder / top / "__init__.py"):
            if cand.is_file():
                return cand
        if (folder / top).is_dir():
            return folder / top
    return None


def _is(mod_or_spec, target: Path) -> bool:
    """Whether a module (or a spec) is the file or namespace folder ``target``."""
    file = getattr(mod_or_spec, "__file__", None) or getattr(mod_or_spec, "origin", None)
    if file and file not in ("built-in", "frozen", "namespace"):
        try:
            return Path(file).resolve() == target
        except (OSError, ValueError):
            return False
    locations = getattr(mod_or_spec, "__path__", None) or getattr(mod_or_spec, "submodule_search_locations", None)
    return target.is_dir() and any(Path(p).resolve() == target for p in (locations or []))


class _Refused(ValueError):
    """A module name that resolves to another file than the one beside the scenario."""


def _check_siblings(module, folder: Path) -> None:
    """The modules a module beside a scenario imports from its own folder must be the files
    there: one of that name imported earlier from elsewhere is refused, naming both."""
    file = getattr(module, "__file__", None)
    if not file or not file.endswith(".py"):
        return
    try:
        tree = ast.parse(Path(file).read_text(encoding="utf-8"))
    except (OSError, SyntaxError, UnicodeDecodeError, ValueError):
        return
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    for name in sorted(names):
        there = _beside(name, [folder])
        other = sys.modules.get(name)
        if there is not None and other is not None and other is not module and not _is(other, there):
            raise _Refused(
                f"{file} imports {name!r}, which this process imported from {_where(other)}, not the "
                f"file beside it {there}; rename your module"
            )


def _import(module: str, search: Sequence[Path]):
    """The module ``module`` (see the module's docstring: beside the scenario, else
    ``sys.path``); ``search``: the scenario's folders, then the current folder (last)."""
    top = module.split(".")[0]
    target = _beside(top, search)
    if target is None:
        return importlib.import_module(module)
    folder = target.parent.parent if target.name == "__init__.py" else target.parent
    here = "beside the scenario" if folder in {Path(f).resolve() for f in search[:-1]} else "in the current folder"
    loaded = sys.modules.get(top)
    if loaded is None:
        try:
            spec = importlib.util.find_spec(top)
        except (ImportError, ValueError):
            spec = None
        if spec is not None and not _is(spec, target):
            raise _Refused(
                f"module {top!r} is {_where(spec)} on sys.path, not the file {here} {target}; rename your module"
            )
    elif not _is(loaded, target):
        raise _Refused(
            f"module {top!r} was imported from {_where(loaded)}, not the file {here} {target}; "
            "rename your module (a module name is imported once per process)"
        )
    # the folder on sys.path while importing: the module's imports of its neighbours work
    sys.path.insert(0, str(folder))
    try:
        obj = importlib.import_module(module)
    finally:
        sys.path.remove(str(folder))
    _check_siblings(obj, folder)
    return obj


def _import_failed_at(e: BaseException, module: str, search: Sequence[Path]) -> str:
    """Where, in the module ``module`` (the file it is imported from, or its package's
    folder), importing it raised ``e`` (see :func:`raised_at`)."""
    file = _beside(module.split(".")[0], search)
    if file is None:
        try:
            spec = importlib.util.find_spec(module.split(".")[0])
        except (ImportError, ValueError):
            spec = None
        if spec is None or spec.origin in (None, "namespace"):
            return ""
        file = Path(spec.origin).resolve()
    return raised_at(e, [file.parent if file.name == "__init__.py" else file])


def _one_line(e: BaseException) -> str:
    return f"{type(e).__name__}: {' '.join(str(e).split())}"


def find_plugin(
    spec: str, builtins: Mapping[str, Any], group: str, what: str, search: Sequence[str | Path] = ()
) -> Any:
    """The object ``spec`` names (see the module's docstring).

    Parameters
    ----------
    spec : str
        A built-in's name, an entry point's name, or ``package.module:attribute``.
    builtins : mapping of str to object
        The built-ins (and what was registered in this process).
    group : str
        The entry-point group.
    what : str
        What is looked for, for messages ("controller", "world", "trajectory type").
    search : sequence of str or Path
        Folders holding a module ``module:attribute`` may name (the scenario's folder; the
        current folder is always tried last).

    Returns
    -------
    object
        What ``spec`` names.

    Raises
    ------
    ValueError
        In one line: nothing matches (naming what there is); the module is not found, fails
        to import (naming its file and line) or lacks the attribute (naming the file it was
        imported from); a module name that resolves to another file than the one beside the
        scenario (naming both).
    """
    if spec in builtins:
        return builtins[spec]
    for ep in entry_points(group=group):
        if ep.name == spec:
            try:
                obj = ep.load()
            except Exception as e:  # noqa: BLE001 - a broken plug-in: say which, in one line
                raise ValueError(
                    f"{what} {spec!r}: the entry point {ep.value!r} of group {group} failed to load: "
                    f"{_one_line(e)}{_import_failed_at(e, ep.module, ())}"
                ) from e
            _remember(obj, sys.modules.get(ep.module) or importlib.import_module(ep.module))
            return obj
    if ":" in spec:
        mod, _, attr = spec.partition(":")
        folders = [*map(Path, search), Path.cwd()]
        try:
            obj = _import(mod, folders)
        except _Refused as e:
            raise ValueError(f"{what} {spec!r}: {e}") from None
        except ModuleNotFoundError as e:
            if e.name not in (mod.split(".")[0], mod):  # found, but it imports something missing
                where = _import_failed_at(e, mod, folders)
                raise ValueError(f"{what} {spec!r}: importing {mod!r} failed: {_one_line(e)}{where}") from e
            raise ValueError(
                f"{what} {spec!r}: no module {mod!r} on sys.path, nor in {', '.join(str(f) for f in folders)}"
            ) from None
        except Exception as e:  # noqa: BLE001 - the module raised while importing
            where = _import_failed_at(e, mod, folders)
            raise ValueError(f"{what} {spec!r}: importing {mod!r} failed: {_one_line(e)}{where}") from e
        module = obj
        for part in attr.split("."):
            if not hasattr(obj, part):
                raise ValueError(
                    f"{what} {spec!r}: module {mod!r} (imported from {_where(module)}) has no attribute {attr!r}"
                )
            obj = getattr(obj, part)
        _remember(obj, module)
        return obj
    installed = entry_point_names(group)
    raise ValueError(
        f"{what} = {spec!r}: unknown; built-ins: {', '.join(sorted(builtins))}; installed ({group}): "
        f"{', '.join(installed) or 'none'}; or give 'package.module:Name'"
    )
