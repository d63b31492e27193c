"""Many simulations run to their ends together: the compiled loops of N runs in one parallel
call per stretch (:class:`scara_mj.sim.engine.Stepper` with N slots).

Each simulation keeps its own parameters, MuJoCo model and data, controller, reference,
noise seed and log (the samples of a sweep, say). Every stretch the compiled engine can take
is taken for all of them in one numba call, parallel over the simulations on ``threads``
threads with the GIL released (MuJoCo's ``mj_step`` on distinct ``mjData`` is thread-safe).
Per simulation that is the single run's own code, with the same stretches, noise draws and
hand-overs, so each log is bit-identical to running the simulation alone (a test runs both
and compares every array).

What needs Python is done per simulation, not by holding the others at Python speed: a
hook's event (grasp and release) between stretches, an SDRE step whose fast solve could not
be certified (that one step in Python, then compiled again). A plug-in's kernel runs one
simulation a call, on the calling thread (an exception it raises is caught there), and a
simulation the compiled engine cannot run (a user's Python controller) runs alone.

Why not :class:`mujoco.batch.Batch`: it steps many simulations of *one* model (per
simulation values through ``expand``), while each sample here is its own model (its
parameters enter the MJCF, whose compiled constants ``expand`` would have to reproduce bit
for bit) and a Batch call returns to Python every control step, where the law would run (the
bench measures both ways).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np

from .._blas import single_threaded_blas
from .core import Simulation
from .engine import Stepper, thread_count
from .errors import SimulationError

__all__ = ["run_batch", "thread_count"]


def run_batch(sims: Sequence, threads: int | None = None, progress: Callable[[int], None] | None = None) -> list:
    """Reset and run every simulation to its end, together.

    Parameters
    ----------
    sims : sequence of Simulation
        Each with its own plant (none shared between two entries) and one control rate.
    threads : int or None
        Threads of the parallel call (None: every core numba sees).
    progress : callable or None
        Called with the number of simulations done after each stretch.

    Returns
    -------
    list
        Per simulation, its :class:`~scara_mj.sim.log.SimLog`, or the
        :class:`~scara_mj.sim.errors.SimulationError` it stopped with (its ``.log`` the run
        up to there).

    Raises
    ------
    TypeError
        ``sims`` is not a sequence, or an entry is not a Simulation (naming its index).
    ValueError
        No simulation, two sharing a plant, different control rates, a bad ``threads``.
    """
    if sims is None or isinstance(sims, (str, bytes)) or not isinstance(sims, Iterable):
        raise TypeError(f"sims: a sequence of Simulation, got {type(sims).__name__}")
    sims = list(sims)
    if not sims:
        raise ValueError("sims: at least one Simulation")
    for i, s in enumerate(sims):
        if not isinstance(s, Simulation):
            raise TypeError(f"sims[{i}]: a Simulation, got {type(s).__name__}")
    plants = [id(s.plant) for s in sims]
    if len(set(plants)) != len(plants):
        raise ValueError("sims: two simulations share a plant; each needs its own")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress: a callable (the number of simulations done) or None, got {type(progress).__name__}")
    n_threads = thread_count(threads)
    if n_threads > 1:  # BLAS threads spinning after the resets would take cores away
        with single_threaded_blas():
            return _run(sims, n_threads, progress)
    return _run(sims, n_threads, progress)


def _run(sims: list, threads: int, progress) -> list:
    results: list = [None] * len(sims)
    for s in sims:
        s.reset()
    compiled = [i for i, s in enumerate(sims) if s.engine == "compiled"]
    for i, s in enumerate(sims):
        if s.engine != "compiled":  # a Python controller: alone
            results[i] = _run_alone(s)
    if compiled:
        dt = float(sims[compiled[0]].dt)
        if any(float(sims[i].dt) != dt for i in compiled):
            raise ValueError("sims: the simulations of a batch must share the control rate")
        stepper = Stepper(len(compiled), threads, shared_model=False, wall_time=True)
        for j, i in enumerate(compiled):
            stepper.set(j, sims[i])
        targets = stepper.n_steps.copy()
        active = np.ones(len(compiled), bool)
        while active.any():
            errors = stepper.advance(targets, active, rounds=1)  # one stretch of every active one
            for j in np.flatnonzero(active).tolist():
                if errors[j] is not None:
                    results[compiled[j]] = errors[j]
                    active[j] = False
                elif stepper.k[j] >= targets[j]:
                    stepper.sync(j)
                    results[compiled[j]] = sims[compiled[j]].log
                    active[j] = False
            if progress is not None:
                progress(sum(r is not None for r in results))
    return results


def _run_alone(sim):
    """A simulation the compiled engine cannot run: on its own (it was reset)."""
    try:
        sim.step(sim.n_steps - sim.k)
    except SimulationError as e:
        return e
    return sim.log
