"""Many simulations advanced together: the compiled loops of N runs in one parallel call.

:class:`SimulationBatch` takes N :class:`~scara_mj.sim.core.Simulation` objects, each with
its own parameters, MuJoCo model and data, controller, reference, noise seed and log (the
samples of a sweep, say), and runs them to their ends. Every chunk of control steps that
the compiled engine can take is taken for all simulations in one numba call, parallel over
the simulations on ``threads`` threads with the GIL released
(:func:`scara_mj.sim.compiled.run_chunks`; MuJoCo's ``mj_step`` on distinct ``mjData`` is
thread-safe). Per simulation that is the serial engine's own code, with the same chunks,
noise draws and hand-overs, so each log is bit-identical to running the simulation alone
(a test runs both and compares every array).

What needs Python is done per simulation, not by holding the others at Python speed: a
hook's event (grasp and release) between chunks, an SDRE step whose fast solve could not
be certified (that one step in Python, then compiled again), and a whole run whose
controller offers no compiled law (a user's Python controller, or a plug-in kernel: these
run alone, one after the other).

Why not :class:`mujoco.batch.Batch`: it steps many simulations of *one* model (per
simulation values through ``expand``), while each sample here is its own model (its
parameters enter the MJCF, whose compiled constants ``expand`` would have to reproduce
bit for bit) and a Batch call returns to Python every control step, where the law would run
(the bench measures both ways).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from contextlib import contextmanager

import numpy as np

from ..control.plugin_law import PluginLaw
from .errors import SimulationError
from .log import SimLog

__all__ = ["SimulationBatch", "run_batch", "thread_count"]


def thread_count(threads: int | None) -> int:
    """The threads a batch uses: ``threads``, or every core numba sees (None)."""
    import numba

    if threads is None:
        return int(numba.config.NUMBA_NUM_THREADS)
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 1024:
        raise ValueError(f"threads = {threads!r}: an integer in [1, 1024], or None for every core")
    return min(int(threads), int(numba.config.NUMBA_NUM_THREADS))


@contextmanager
def _numba_threads(n: int):
    """numba's thread count set to ``n`` for the block, the caller's setting restored."""
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        yield
    finally:
        numba.set_num_threads(before)


class SimulationBatch:
    """N simulations run together (see the module's text).

    Parameters
    ----------
    sims : sequence of Simulation
        Each with its own plant; none shared between two entries.
    threads : int or None
        Threads of the parallel call (None: every core).
    """

    def __init__(self, sims: Sequence, threads: int | None = None):
        sims = list(sims)
        if not sims:
            raise ValueError("sims: at least one Simulation")
        plants = [id(s.plant) for s in sims]
        if len(set(plants)) != len(plants):
            raise ValueError("sims: two simulations share a plant; each needs its own")
        self.sims = sims
        self.threads = thread_count(threads)
        self.parallel_wall_s = 0.0

    def run(self, progress=None) -> list:
        """Reset and run every simulation to its end; returns, per simulation, its
        :class:`~scara_mj.sim.log.SimLog`, or the :class:`~scara_mj.sim.errors.SimulationError`
        it stopped with (its ``.log`` the run up to there). ``progress``: called with the
        number of simulations done after each round, or None."""
        from .compiled import AVAILABLE

        results: list = [None] * len(self.sims)
        for s in self.sims:
            s.reset()
        batched = []
        for i, s in enumerate(self.sims):
            law = s.controller.compiled_law() if (s._compiled is not None and AVAILABLE) else None
            if law is None or isinstance(law, PluginLaw):
                results[i] = _run_alone(s)  # a Python controller or a plug-in kernel
            else:
                batched.append(i)
        self._chunks: list = [None] * len(self.sims)
        active = list(batched)
        if active:
            dt = float(self.sims[active[0]].dt)
            if any(float(self.sims[i].dt) != dt for i in active):
                raise ValueError("sims: the simulations of a batch must share the control rate")
        while active:
            active = self._round(active, results)
            if progress is not None:
                progress(sum(r is not None for r in results))
        return results

    def _round(self, active: list[int], results: list) -> list[int]:
        """One compiled stretch of every active simulation (to its chunk's end or to a step
        that needs Python), in one parallel call, then each one's hand-over; returns the
        simulations not yet done. A chunk (hooks, law, noise rows) is prepared as the
        serial engine prepares it, and kept across rounds until its end."""
        from numba.typed import List

        from .compiled import run_chunks

        go, plants, laws, inputs, logs = [], List(), List(), List(), List()
        plug = kernel = None
        for i in active:
            s = self.sims[i]
            if self._chunks[i] is None:
                try:
                    self._chunks[i] = (s.k, *s._compiled.prepare(s.k, s.n_steps))
                except SimulationError as e:
                    results[i] = _failed(s, e)
                    continue
            kc, law, k_end, noise = self._chunks[i]
            eng = s._compiled.engine
            law_a, plug, kernel, inp, log = eng.chunk_args(law, noise[s.k - kc :] if noise is not None else None)
            go.append(i)
            plants.append(eng.plant)
            laws.append(law_a)
            inputs.append(inp)
            logs.append(log)
        if not go:
            return []
        k0 = np.array([self.sims[i].k for i in go], dtype=np.int64)
        k1 = np.array([self._chunks[i][2] for i in go], dtype=np.int64)
        out = np.zeros((len(go), 3), dtype=np.int64)
        dt = float(self.sims[go[0]].dt)
        t0 = time.perf_counter()
        with _numba_threads(self.threads):
            run_chunks(k0, k1, dt, plants, laws, plug, kernel, inputs, logs, out)
        wall = time.perf_counter() - t0
        self.parallel_wall_s += wall
        still = []
        for i, (stop, why, _) in zip(go, out):
            s = self.sims[i]
            kc, law, k_end, noise = self._chunks[i]
            t1 = time.perf_counter()
            try:
                s.k = s._compiled.handle(kc, k_end, noise, int(stop), int(why))
            except SimulationError as e:
                results[i] = _failed(s, e)
                continue
            finally:
                s.wall_time += wall / len(go) + time.perf_counter() - t1  # the shared call, shared out
            if s.k >= k_end:
                self._chunks[i] = None
            if s.k >= s.n_steps:
                results[i] = s.log
            else:
                still.append(i)
        return still


def _run_alone(sim) -> SimLog | SimulationError:
    """A simulation the batch cannot take: run on its own (it was reset)."""
    try:
        sim._guarded(sim._advance, sim.n_steps, None)
    except SimulationError as e:
        return e
    return sim.log


def _failed(sim, e: SimulationError) -> SimulationError:
    """``e`` with the run's partial log attached, as :meth:`Simulation.run` raises it."""
    sim.k = max(sim.k, sim.rec.n)
    info = sim._final_info()
    info["failed"] = str(e)
    e.log = sim.rec.finish(info, sim.events)
    return e


def run_batch(sims: Sequence, threads: int | None = None) -> list:
    """Run ``sims`` (:class:`~scara_mj.sim.core.Simulation`) as one :class:`SimulationBatch`;
    returns each one's log or the error it stopped with."""
    return SimulationBatch(sims, threads).run()
