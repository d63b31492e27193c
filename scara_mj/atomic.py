"""Atomic file writes: a temporary name in the same folder, then a rename, so a reader (or
an interrupted run) never sees a half-written file.

Every file the package writes goes through here, and so do the rules of what may be written
(:func:`output_target`, :func:`check_output_path`): a regular file or a new path, never a
folder, a device, a fifo or a socket; a symbolic link is written through (its target is
replaced, the link stays); and never a file the command reads (compared by device and inode,
so a symbolic or a hard link to an input is that input); nor two outputs of one command
that are the same file (:class:`OutputSet`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "temporary_name",
    "remove_temporaries_of",
    "LOCK_NAME",
    "folder_lock",
    "output_target",
    "OutputSet",
    "check_output_path",
    "check_output_folder",
    "atomic_path",
    "replace_onto",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_json",
    "to_json",
]


def temporary_name(path: str | Path, *, keep_suffix: bool = False) -> Path:
    """The name ``path`` is written under before its rename: hidden, in the same folder,
    marked with this process's id (``.NAME.PID.tmp``; with ``keep_suffix``, ``.STEM.PID.tmp.SUFFIX``,
    for writers that choose the format from the extension)."""
    path = Path(path)
    if keep_suffix:
        return path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def remove_temporaries_of(folder: str | Path, pid: int) -> list[Path]:
    """Remove the temporaries (:func:`temporary_name`) that process ``pid`` left in ``folder``
    (a run killed while writing); returns the paths removed."""
    gone = []
    for p in Path(folder).glob(f".*.{int(pid)}.tmp*"):
        if p.is_file():
            p.unlink(missing_ok=True)
            gone.append(p)
    return gone


#: The PID file :func:`folder_lock` keeps in a locked folder.
LOCK_NAME = ".scara_mj.lock"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def folder_lock(folder: str | Path) -> Iterator[Path]:
    """Hold ``folder``'s lock (the PID file :data:`LOCK_NAME` in it) for the block, so that
    two runs never write into one folder at the same time.

    Parameters
    ----------
    folder : str or Path
        An existing, writable folder (a run's output folder).

    Yields
    ------
    Path
        ``folder``, locked by this process.

    Raises
    ------
    ValueError
        A live process holds the lock, naming the folder and its pid. A lock whose process
        is gone (a run that died) is taken over, and the temporaries that process left
        (:func:`remove_temporaries_of`: a video killed half way) are removed first.

    Notes
    -----
    The lock file is made with ``O_CREAT | O_EXCL``: of two processes taking it at once, one
    wins. It is removed when the block ends, however it ends.
    """
    folder = Path(folder)
    lock = folder / LOCK_NAME
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            break
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid() and _pid_alive(pid):
                raise ValueError(
                    f"output folder {str(folder)!r} is in use by another scara-mj run (pid {pid}); "
                    "wait for it to finish or choose another --out"
                ) from None
            # stale: its run is gone; so are the files it was writing (a video killed half way)
            if pid and pid != os.getpid():
                remove_temporaries_of(folder, pid)
            lock.unlink(missing_ok=True)
    else:  # pragma: no cover - a race lost twice
        raise ValueError(f"output folder {str(folder)!r}: could not take its lock {LOCK_NAME}")
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    try:
        yield folder
    finally:
        lock.unlink(missing_ok=True)


def _kind(mode: int) -> str:
    """What a file that is not a regular one is, in words."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a fifo (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _target_or_problem(path: Path) -> tuple[Path, str | None]:
    """The file a write to ``path`` replaces, and None; or what stands in the way, in words
    that follow the path's name ("is a fifo (named pipe), not a regular file; ...")."""
    target, via = path, ""
    if path.is_symlink():
        target = Path(os.path.realpath(path))
        if target.is_symlink():  # realpath stops where a chain of links turns back on itself
            return target, "is a symbolic link that never ends (a loop)"
        via = f"is a symbolic link to {str(target)!r}, which "
    try:
        mode = os.stat(target).st_mode
    except (FileNotFoundError, NotADirectoryError):  # a new path (a blocked folder: its writer says so)
        if via and not target.parent.is_dir():
            return target, f"{via}is in a folder that does not exist"
        return target, None
    except OSError as e:
        return target, f"{via}cannot be examined: {e.strerror or e}"
    if stat.S_ISREG(mode):
        return target, None
    what = _kind(mode)
    if what == "a folder":
        return target, f"{via}is a folder; give a file name"
    return target, f"{via}is {what}, not a regular file; give a regular file or a new path"


def output_target(path: str | Path) -> Path:
    """The regular file a write to ``path`` replaces.

    ``path`` itself, or, when it is a symbolic link, the file at the end of its chain: a
    link is written through (its target is replaced, the link stays where it is), and a
    dangling link creates its target when the target's folder exists.

    Parameters
    ----------
    path : str or Path
        The path asked for.

    Returns
    -------
    Path
        The file that will be replaced or created (may not exist yet).

    Raises
    ------
    ValueError
        ``path`` (or the end of its link) is a folder, a device, a fifo or a socket, a link
        loop, or a dangling link into a folder that does not exist; the message names it.
    """
    path = Path(path)
    target, problem = _target_or_problem(path)
    if problem is not None:
        raise ValueError(f"{str(path)!r} {problem}")
    return target


def _same_input(target: Path, inputs: Iterable[str | Path | None]) -> str | Path | None:
    """The first of ``inputs`` that is the file ``target`` (same device and inode), or None."""
    for inp in inputs:
        if inp is None or str(inp) == "":
            continue
        try:
            if os.path.samefile(target, inp):
                return inp
        except OSError:  # either does not exist (yet): not the same file
            continue
    return None


def _same_file(a: Path, b: Path) -> bool:
    """Whether paths ``a`` and ``b`` name one file: the same path once every link in it is
    resolved (a file yet to be written included), or, both existing, the same device and inode
    (a hard link)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet): different paths, different files
        return False


class OutputSet:
    """The output files one command writes, so that no two of them are the same file (the
    second would silently replace the first).

    :func:`check_output_path` with ``outputs=`` claims each output here as it checks it; an
    output that is the same file as one claimed before (the same path, through a symbolic
    link to it or a linked folder, or a hard link) is refused, naming both options.
    """

    def __init__(self) -> None:
        self._claimed: list[tuple[str, Path, Path]] = []

    def claim(self, path: str | Path, option: str, target: str | Path | None = None) -> None:
        """Add output ``path`` (named by ``option``), or refuse it.

        Parameters
        ----------
        path : str or Path
            The output as the user gave it.
        option : str
            How a message names it (e.g. ``"--report"``).
        target : str or Path, optional
            The file a write to ``path`` replaces (default :func:`output_target` of ``path``).

        Raises
        ------
        ValueError
            ``path`` is the same file as an output claimed before; one line naming both.
        """
        path = Path(path)
        target = output_target(path) if target is None else Path(target)
        for other_option, other_path, other_target in self._claimed:
            if _same_file(target, other_target):
                raise ValueError(
                    f"{other_option} {str(other_path)!r} and {option} {str(path)!r} are the same file: one output "
                    "would overwrite the other; give them different paths"
                )
        self._claimed.append((option, path, target))


def check_output_path(
    path: str | Path,
    *,
    inputs: Iterable[str | Path | None] = (),
    option: str = "--out",
    outputs: OutputSet | None = None,
    label: str | None = None,
) -> Path:
    """Refuse, before any work, an output file that must not be written.

    Parameters
    ----------
    path : str or Path
        The output file as the user gave it.
    inputs : iterable of str or Path
        The files the command reads (None and paths that do not exist are skipped). The
        output may not be any of them: compared as files (device and inode), so the same
        file through a symbolic or a hard link is refused too.
    option : str
        The option that named ``path``, for the message (e.g. ``"--export"``).
    outputs : OutputSet, optional
        The command's outputs so far: ``path`` is claimed there (:meth:`OutputSet.claim`),
        refused when it is the same file as one of them.
    label : str, optional
        How the message of :meth:`OutputSet.claim` names ``path`` (default ``option``; e.g.
        ``"--write's figure"`` for a file a command writes beside the one named).

    Returns
    -------
    Path
        ``path``, as given (writers resolve a link themselves, :func:`output_target`).

    Raises
    ------
    ValueError
        One line naming ``option`` and ``path``: an empty path, a path :func:`output_target`
        refuses, a path that is one of ``inputs``, or one that is another of ``outputs``.
    """
    if str(path) == "":
        raise ValueError(f"{option}: empty path")
    path = Path(path)
    target, problem = _target_or_problem(path)
    if problem is not None:
        raise ValueError(f"{option} {str(path)!r} {problem}")
    same = _same_input(target, inputs)
    if same is not None:
        how = "" if Path(same) == path else " (the same file)"
        raise ValueError(
            f"{option} {str(path)!r} is the input {str(same)!r}{how}: writing it would destroy what the command "
            "reads; choose another path"
        )
    if outputs is not None:
        outputs.claim(path, label or option, target)
    return path


def check_output_folder(
    folder: str | Path,
    names: Iterable[str],
    *,
    inputs: Iterable[str | Path | None] = (),
    option: str = "--out",
) -> Path:
    """Refuse, before any work, an output folder whose files the command would write are
    ones it must not (:func:`check_output_path` of each, e.g. ``DIR/log.npz`` when that is
    the input).

    Parameters
    ----------
    folder : str or Path
        The output folder as the user gave it (it need not exist).
    names : iterable of str
        The names of the files the command writes in ``folder``.
    inputs : iterable of str or Path
        The files the command reads (as in :func:`check_output_path`).
    option : str
        The option that named ``folder``, for the message.

    Returns
    -------
    Path
        ``folder``, as given.

    Raises
    ------
    ValueError
        One line naming ``option``, the folder and the file: an empty path, a file there
        that is a folder, a device, a fifo or a socket, or one of ``inputs``.
    """
    if str(folder) == "":
        raise ValueError(f"{option}: empty path")
    folder = Path(folder)
    if not folder.is_dir():
        return folder
    inputs = list(inputs)
    for name in names:
        path = folder / name
        target, problem = _target_or_problem(path)
        if problem is None:
            same = _same_input(target, inputs)
            if same is not None:
                problem = f"is the input {str(same)!r}" + ("" if Path(same) == path else " (the same file)")
                problem += ": writing it would destroy what the command reads; choose another folder"
        if problem is not None:
            raise ValueError(f"{option} {str(folder)!r}: its {name} {problem}")
    return folder


@contextlib.contextmanager
def atomic_path(path: str | Path, *, keep_suffix: bool = False) -> Iterator[Path]:
    """A temporary path to write the new ``path`` to; renamed onto :func:`output_target` of
    ``path`` when the block ends, removed if it raises.

    Parameters
    ----------
    path : str or Path
        The file to write (its folder is made if missing; a symbolic link is written through).
    keep_suffix : bool
        Keep the extension on the temporary name (:func:`temporary_name`), for writers that
        choose the format from it.

    Yields
    ------
    Path
        The temporary file, in the target's folder (so the rename is atomic).

    Raises
    ------
    ValueError
        As :func:`output_target`, before the block runs and again before the rename (a fifo
        made at the path meanwhile is not replaced either).
    """
    target = output_target(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(target, keep_suffix=keep_suffix)
    try:
        yield tmp
        replace_onto(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def replace_onto(tmp: str | Path, path: str | Path) -> Path:
    """Rename the finished temporary file ``tmp`` onto :func:`output_target` of ``path``,
    with the permissions of the file it replaces.

    A temporary is created with the umask's mode (0644 for most users), so a rename alone
    would widen a 0600 file to 0644; the file replaced keeps its own mode bits (set-id and
    sticky included) instead. A new file keeps the umask's.

    Parameters
    ----------
    tmp : str or Path
        The temporary file, complete, in the target's folder.
    path : str or Path
        The output as asked for (a symbolic link is written through).

    Returns
    -------
    Path
        The file replaced or created.

    Raises
    ------
    ValueError
        As :func:`output_target` (checked again at the rename: a fifo made at the path
        meanwhile is not replaced).
    """
    target = output_target(path)
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None:
        os.chmod(tmp, stat.S_IMODE(mode))
    os.replace(tmp, target)
    return target


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename (never half written;
    :func:`atomic_path`: a link is written through, a device, fifo or socket refused)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode())


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def to_json(obj: Any) -> str:
    """JSON text of ``obj`` (numpy scalars and arrays as numbers and lists). NaN and the
    infinities become null: strict JSON has neither, and a reader expecting a number must
    not find a string (docs/metrics.md says what null means for each field)."""

    def clean(v):
        if isinstance(v, (float, np.floating)) and not math.isfinite(v):
            return None
        if isinstance(v, np.ndarray):
            return clean(v.tolist())
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    return json.dumps(clean(obj), indent=2, default=_json_default)


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """:func:`to_json` of ``obj``, written atomically."""
    return atomic_write_bytes(path, to_json(obj).encode())
