"""``scara-mj bench``: every hot path measured side by side, in one run, on this machine.

Figures are ratios against a baseline measured in the same run (machines are shared and
noisy), with medians over repeats. Nothing here is asserted in tests.

A package of parts, one module per part or per close group of them, each part's function
beside the helpers only it uses: :mod:`.gain` (``sdre_gain``), :mod:`.model_eval`,
:mod:`.loop` (``closed_loop``, ``mujoco_timers``, ``plugin_law``; the plug-in it times is
:mod:`.plugin_fixture`), :mod:`.render`, :mod:`.env` (``env``, ``vector_env``),
:mod:`.planning`, :mod:`.identification`, :mod:`.sweep`, :mod:`.memory`, :mod:`.cold_start`;
:mod:`.common` the timing helpers they share. This module holds the order they run in
(:data:`BENCH_PARTS`) and :func:`run_bench`, which runs them and writes the JSON.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import mujoco

from ..._blas import single_threaded_blas
from ..._progress import progress_bar
from ...atomic import atomic_write_bytes
from .cold_start import bench_cold_start
from .common import per_call_us, summary
from .env import bench_env, bench_vector_env
from .gain import bench_gain
from .identification import bench_identification
from .loop import bench_loop, bench_mujoco_timers, bench_plugin_law
from .memory import bench_memory
from .model_eval import bench_model
from .planning import bench_planning
from .render import bench_render
from .sweep import bench_sweep

__all__ = [
    "BENCH_PARTS",
    "run_bench",
    "bench_gain",
    "bench_model",
    "bench_loop",
    "bench_mujoco_timers",
    "bench_render",
    "bench_env",
    "bench_planning",
    "bench_identification",
    "bench_sweep",
    "bench_vector_env",
    "bench_memory",
    "bench_plugin_law",
    "bench_cold_start",
]

# the names the shared timing helpers had before the bench was a package
_timeit, _stats = per_call_us, summary


def _versions() -> dict:
    import numpy
    import scipy

    v = {
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "mujoco": mujoco.__version__,
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
    }
    try:
        import numba

        v["numba"] = numba.__version__
    except ImportError:
        v["numba"] = "not installed"
    return v


def _blas1(f, *args):
    """``f(*args)`` with BLAS on one thread (:func:`scara_mj._blas.single_threaded_blas`)."""
    with single_threaded_blas():
        return f(*args)


def _parts(quick: bool) -> list[tuple[str, Callable[[], dict]]]:
    """The bench's parts in the order they run: (name, the call), ``quick`` or not."""
    return [
        ("sdre_gain", lambda: bench_gain(400 if quick else 1500)),
        ("model_eval", lambda: bench_model(1000 if quick else 3000)),
        ("closed_loop", lambda: bench_loop(1 if quick else 3)),
        ("mujoco_timers", lambda: bench_mujoco_timers(2 if quick else 5)),
        ("plugin_law", lambda: bench_plugin_law(1 if quick else 5)),
        ("render", lambda: bench_render(120 if quick else None)),
        # (the parts that step many arms on numba's threads, and the one before them, run with
        # BLAS on one thread: OpenBLAS workers left spinning by scipy's CARE, which an SDRE
        # solves at every reset, would take the cores those threads are timed on)
        ("env", lambda: _blas1(bench_env, 1000 if quick else 3000)),
        ("planning", lambda: bench_planning(1 if quick else 3)),
        ("identification", lambda: bench_identification(1 if quick else 3)),
        ("sweep", lambda: _blas1(bench_sweep, 12 if quick else 48)),
        ("vector_env", lambda: _blas1(bench_vector_env, 64, 100 if quick else 400)),
        ("memory", bench_memory),
        ("cold_start", lambda: bench_cold_start(quick)),
    ]


#: The names of the bench's parts, in the order they run (``scara-mj bench --parts``).
BENCH_PARTS = tuple(name for name, _ in _parts(False))


def run_bench(
    out: str | Path = "renders/bench.json",
    quick: bool = False,
    progress: bool = False,
    parts: Sequence[str] | None = None,
) -> dict:
    """Run the bench's parts in one process and write the JSON ``out``.

    ``out`` is written (atomically) after every part, so a bench that is interrupted, or
    whose part raises, keeps what it measured: a part that raises is recorded with its error
    (``failed_parts``) and named on stderr, and the other parts still run.

    Parameters
    ----------
    out : str or Path
        The JSON file to write.
    quick : bool
        Fewer samples and repeats.
    progress : bool
        A progress bar on stderr (else one line a part).
    parts : sequence of str, optional
        The parts to run (default: all of :data:`BENCH_PARTS`); they run in the bench's order.

    Returns
    -------
    dict
        ``versions``; ``quick``; ``parts`` (the parts asked for); each part that ran, by name;
        ``failed_parts`` (part name -> ``"ExceptionType: message"`` of each part that raised);
        ``bench_wall_s`` (s).

    Raises
    ------
    ValueError
        A name of ``parts`` that is not a part of the bench (before anything runs).
    """
    if parts is not None:
        parts = [parts] if isinstance(parts, str) else list(parts)
        twice = sorted({p for p in parts if parts.count(p) > 1})
        if twice:
            raise ValueError(f"parts: {', '.join(map(repr, twice))} named twice; name each part once")
        unknown = [p for p in parts if p not in BENCH_PARTS]
        if unknown or not parts:
            what = f"{', '.join(map(repr, unknown))}: not a part of the bench" if unknown else "none named"
            raise ValueError(f"parts: {what}; its parts: {', '.join(BENCH_PARTS)}")
    steps = [(name, f) for name, f in _parts(quick) if parts is None or name in parts]
    t0 = time.perf_counter()
    failed: dict[str, str] = {}
    res: dict[str, Any] = {
        "versions": _versions(),
        "quick": quick,
        "parts": [name for name, _ in steps],
        "failed_parts": failed,
    }

    def write():
        res["bench_wall_s"] = time.perf_counter() - t0
        atomic_write_bytes(out, (json.dumps(res, indent=2) + "\n").encode())

    bar = None
    if progress:
        bar = progress_bar(len(steps), unit="part", desc="bench", leave=True)
    try:
        for name, f in steps:
            if bar is not None:
                bar.set_postfix_str(name)
            else:
                print(f"bench: {name} ...", file=sys.stderr, flush=True)
            try:
                res[name] = f()
            except Exception as e:  # noqa: BLE001 - a part that fails must not lose the others
                failed[name] = f"{type(e).__name__}: {' '.join(str(e).split())}"
                msg = f"bench: part {name} failed: {failed[name]}"
                if bar is not None:
                    bar.write(msg, file=sys.stderr)
                else:
                    print(msg, file=sys.stderr, flush=True)
            write()
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return res
