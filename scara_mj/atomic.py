"""Atomic file writes: a temporary name in the same folder, then a rename, so a reader (or
an interrupted run) never sees a half-written file."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "temporary_name",
    "remove_temporaries_of",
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


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename (never half written)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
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
