"""A run's files: its output folder (checked writable, locked against a second run, an
earlier run's files removed) and what a run writes there, a failed run's partial log too.
The lock itself is :func:`scara_mj.atomic.folder_lock`, beside the atomic writes."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

from ...atomic import atomic_write_json, folder_lock, output_target
from ..errors import SimulationError
from ..log import SimLog, compute_metrics
from .data import Scenario

__all__ = ["RUN_FILES", "output_folder", "check_out_dir", "remove_previous_run", "write_run", "save_partial"]

#: The files :func:`~scara_mj.sim.scenario.running.run_scenario` writes into its folder (:func:`write_run`).
RUN_FILES = ("log.npz", "log.csv", "metrics.json")


@contextmanager
def output_folder(out: str | Path):
    """``out`` created if needed, checked writable and locked for this run
    (:func:`~scara_mj.atomic.folder_lock`): a second run writing to the same folder at the
    same time is refused (a lock left by a run that died is taken over). On leaving, the
    lock is released, and a folder this run created and left empty (it failed before
    writing anything) is removed."""
    out = Path(out)
    created = not out.exists()
    check_out_dir(out)
    try:
        with folder_lock(out):
            yield out
    finally:
        if created and out.exists() and not any(out.iterdir()):
            out.rmdir()


def check_out_dir(out: str | Path) -> Path:
    """Create ``out`` if needed and check it is writable, before any simulation runs."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(
            f"output folder {str(out)!r} is not writable: it is a file, not a folder (give a folder; "
            f"it is made if missing)"
        )
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"output folder {str(out)!r} is not writable: {str(parent)!r} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        # a new file of its own (O_EXCL): a link left at a fixed name would be written through
        fd, probe = tempfile.mkstemp(prefix=".scara_mj_write_test.", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise ValueError(f"output folder {str(out)!r} is not writable: {e.strerror or e}") from None
    return out


def remove_previous_run(out: Path, names: Sequence[str]) -> None:
    """Remove the files ``names`` an earlier run left in ``out`` (through a symbolic link:
    its target, the file a write replaces), so that the folder never shows another run's
    outputs beside this one's, even when this run stops before it writes any.

    Parameters
    ----------
    out : Path
        The run's output folder (locked by :func:`output_folder`).
    names : sequence of str
        File names in ``out``.

    Raises
    ------
    ValueError
        A name is a folder, a fifo, a device or a socket (:func:`~scara_mj.atomic.output_target`).
    """
    for name in names:
        target = output_target(out / name)
        if target.is_file():
            target.unlink()


def write_run(log: SimLog, metrics: dict, out: Path, stem: str = "log") -> dict[str, Path]:
    """Write ``<stem>.npz``, ``<stem>.csv`` and ``metrics.json`` atomically."""
    paths = {"npz": log.save_npz(out / f"{stem}.npz"), "csv": log.save_csv(out / f"{stem}.csv")}
    paths["metrics"] = atomic_write_json(out / "metrics.json", metrics)
    return paths


def save_partial(e: SimulationError, sc: Scenario, out: Path, stem: str = "log") -> Path | None:
    """Write what a failed run had (``<stem>.npz``, ``.csv``, ``metrics.json`` with
    ``failed``) and record where on the error (``e.saved_to``); None if it had no step."""
    e.saved_to = None
    if e.log is None or not len(e.log):
        return None
    m = compute_metrics(e.log, sc.params)
    m["failed"] = str(e)
    write_run(e.log, m, out, stem=stem)
    e.saved_to = out / f"{stem}.npz"
    return e.saved_to
