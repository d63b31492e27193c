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

import mujoco
import numpy as np

from .._blas import single_threaded_blas
from ..control.plugin_law import PluginLaw
from .errors import SimulationError
from .log import SimLog

__all__ = ["SimulationBatch", "StepBatch", "run_batch", "thread_count"]


def _max_threads() -> int:
    """The most threads numba may run (its NUMBA_NUM_THREADS: the cores, unless set)."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]  # set at numba's import


def thread_count(threads: int | None) -> int:
    """The threads a batch uses: ``threads``, or every core numba sees (None)."""
    if threads is None:
        return _max_threads()
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 1024:
        raise ValueError(f"threads = {threads!r}: an integer in [1, 1024], or None for every core")
    return min(int(threads), _max_threads())


@contextmanager
def _numba_threads(n: int):
    """numba's thread count set to ``n`` for the block, the caller's setting restored."""
    import numba

    before = numba.get_num_threads()
    if before == n:
        yield
        return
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
        if self.threads > 1:  # BLAS threads spinning after the resets would take cores away
            with single_threaded_blas():
                return self._run(progress)
        return self._run(progress)

    def _run(self, progress) -> list:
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

        from .compiled import run_chunks, run_chunks_serial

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
        if self.threads == 1:  # no thread pool at all (see run_chunks_serial)
            run_chunks_serial(k0, k1, dt, plants, laws, plug, kernel, inputs, logs, out)
        else:
            with _numba_threads(self.threads):
                run_chunks(k0, k1, dt, plants, laws, plug, kernel, inputs, logs, out)
        wall = time.perf_counter() - t0
        self.parallel_wall_s += wall
        still = []
        for i, (stop, why, status) in zip(go, out):
            s = self.sims[i]
            kc, law, k_end, noise = self._chunks[i]
            t1 = time.perf_counter()
            try:
                s.k = s._compiled.handle(kc, k_end, noise, int(stop), int(why), status=int(status))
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
    return sim.attach_partial_log(e)


def run_batch(sims: Sequence, threads: int | None = None) -> list:
    """Run ``sims`` (:class:`~scara_mj.sim.core.Simulation`) as one :class:`SimulationBatch`;
    returns each one's log or the error it stopped with."""
    return SimulationBatch(sims, threads).run()


class StepBatch:
    """N simulations advanced one control period at a time, together: the core of a vector
    environment. Slot i holds a reset :class:`~scara_mj.sim.core.Simulation` (:meth:`set`);
    :meth:`step` takes one step of every active slot with its force from outside (:attr:`force`,
    added to its controller's, or alone without one) in one parallel compiled call, and leaves
    every slot's joint state and tool point in :attr:`q`, :attr:`qd`, :attr:`tool`. Python runs
    per slot only where it must: a hook's event, an SDRE step the kernel could not certify, a
    simulation the compiled engine cannot run. Each slot's log is what ``sim.step(1,
    force=f)`` writes with the compiled engine (``Simulation(..., engine="auto")``), bit for bit.

    Two backends. When every slot runs one model (the same parameters, rates and scene, no
    hooks: the reaching task), the slots' states are rows of one array, loaded into one MjData
    per thread for their step and saved back, as ``mujoco.batch`` does (one MjData a thread
    stays in cache; measured 1.5x less per step than as many MjData of their own), with the
    laws in the same call (:func:`scara_mj.sim.compiled.run_rows`): :attr:`backend` is then
    "state rows". Otherwise each slot steps its own MjData (:func:`run_chunks`), "own MjData".
    With state rows, a slot's plant (its MjData) is brought up to date by :meth:`sync`."""

    def __init__(self, n: int, threads: int | None = None):
        from numba.typed import List

        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"n = {n!r}: the number of simulations, an integer >= 1")
        self.n, self.threads = n, thread_count(threads)
        self.sims: list = [None] * n
        self.force = np.zeros((n, 3))
        self._noise = np.zeros((n, 6))
        self._plants, self._laws, self._inputs, self._logs = List(), List(), List(), List()
        self._plug = self._kernel = None
        self._next_event = np.zeros(n, dtype=np.int64)
        self._k = np.zeros(n, dtype=np.int64)
        self._compiled = np.zeros(n, dtype=bool)
        self._live = np.zeros(n, dtype=bool)
        self._noisy = np.zeros(n, dtype=bool)
        self._python_first = np.zeros(n, dtype=bool)  # live or noisy: Python before every step
        self._n_steps = np.zeros(n, dtype=np.int64)
        self._stale = np.zeros(n, dtype=bool)
        self._out = np.zeros((n, 3), dtype=np.int64)
        self.q, self.qd, self.tool = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        self._rows: np.ndarray | None = None  # (n, nstate) states, once every slot shares one model
        # With state rows: each slot's law, inputs and log packed as addresses (PackedStep),
        # read by run_rows_packed; None: the typed lists (an array of another layout).
        self._A: np.ndarray | None = None
        self._packs: list = [None] * n
        self._args: list = [None] * n  # (PlantArgs, LawArgs, InputArgs, LogArgs) of each slot
        self._dt: float | None = None
        self._decided = False
        self.backend = "own MjData"
        self._calls: dict = {}  # DirectCall of each kernel, forgotten when a slot is rebound
        import numba

        from . import compiled

        self._numba, self._kernels = numba, compiled

    @property
    def k(self) -> np.ndarray:
        """(n,) the next step of each slot."""
        return self._k

    @property
    def n_steps(self) -> np.ndarray:
        """(n,) the steps of each slot's run."""
        return self._n_steps

    # ---- slots ------------------------------------------------------------------------------------
    def set(self, i: int, sim) -> None:
        """Slot i now runs ``sim`` (reset, not yet stepped)."""
        if not 0 <= i < self.n:
            raise ValueError(f"slot {i}: must lie in [0, {self.n})")
        self.sims[i] = sim
        for call in self._calls.values():
            call.forget()  # new arguments: the kernels dispatch again at the next step
        self._k[i] = sim.k
        self._stale[i] = False
        comp = sim._compiled
        law = sim.controller.compiled_law() if (comp is not None and sim.controller is not None) else None
        self._compiled[i] = comp is not None and not isinstance(law, PluginLaw)  # a plug-in: alone
        self._next_event[i] = sim.k  # the hooks run at the first step, as a chunk starts
        self._n_steps[i] = sim.n_steps
        if i == 0 or self._dt is None:
            self._dt = float(sim.dt)
        elif float(sim.dt) != self._dt:
            raise ValueError(f"slot {i}: control period {sim.dt} s, not the batch's {self._dt} s")
        self._noisy[i] = noisy = any(sim.inputs.noisy)
        self._live[i] = comp is not None and comp.live
        self._python_first[i] = self._noisy[i] or self._live[i]
        if self._rows is not None and not (self._compiled[i] and self._fits(sim)):
            raise ValueError(f"slot {i}: its simulation does not run the batch's one model")
        if self._compiled[i]:
            eng = comp.engine
            law_a, plug, kernel, inp, log = eng.chunk_args(
                law, self._noise[i : i + 1] if noisy else None, self.force[i : i + 1]
            )
            self._plug, self._kernel = plug, kernel
            self._args[i] = (eng.plant, law_a, inp, log)
            for lst, x in zip((self._plants, self._laws, self._inputs, self._logs), (eng.plant, law_a, inp, log)):
                while len(lst) < self.n:
                    lst.append(x)  # every slot filled (a slot not stepped is never read)
                lst[i] = x
        if self._rows is not None:
            self._from_plant(i)
            self._pack_slot(i)
        else:
            self._read_plant(i)

    # ---- stepping --------------------------------------------------------------------------------
    def step(self, active) -> list:
        """One control step of each slot where ``active`` (n,) is True, with the forces in
        :attr:`force` (n, 3); returns per slot None, or the SimulationError it stopped with
        (its ``.log`` the run so far)."""
        if not self._decided:
            self._choose_backend()
        errors: list = [None] * self.n
        active = np.asarray(active, bool)
        k0 = self._k.copy()
        # The compiled code writes the log's preallocated rows: a slot past its run's end (or
        # one the compiled engine cannot run) steps alone, as Simulation.step does (growing it).
        # (Each loop over slots below is entered only when some slot needs it: a vector step
        # with none costs a few array operations, not 64 Python iterations.)
        inside = self._compiled & (k0 < self._n_steps)
        go = active & inside
        if not inside.all():
            with single_threaded_blas():  # a Python step (a Python controller's products)
                for i in np.flatnonzero(active & ~inside):
                    self._flush(i)
                    s = self.sims[i]
                    if self._rows is not None:
                        self._to_plant(i)
                    try:
                        s.step(1, force=self.force[i].copy())
                    except SimulationError as e:
                        errors[i] = e
                    self._k[i] = s.k
                    if self._rows is not None:
                        self._from_plant(i)
                    else:
                        self._read_plant(i)
        # Python before the call only where a slot needs it: a hook's event due, a live
        # reference, sensor noise to draw.
        before = go & ((k0 >= self._next_event) | self._python_first)
        if before.any():
            with single_threaded_blas():
                for i in np.flatnonzero(before):
                    self._flush(i)
                    s = self.sims[i]
                    try:
                        self._prepare(i, s)
                    except SimulationError as e:
                        errors[i] = _failed(s, e)
                        go[i] = False
        if not go.any():
            return errors
        k1 = k0 + go  # one more step where go
        self._run_kernel(k0, k1)
        done = go & (self._out[:, 1] == self._kernels.DONE)
        np.add(self._k, done, out=self._k)
        self._stale |= done  # the simulations' own step counters follow lazily (_flush)
        finished = done & (self._k >= self._n_steps)
        if finished.any():
            for i in np.flatnonzero(finished):
                self._flush(i)
                c = self.sims[i].controller
                if c is not None:
                    c.after_compiled_run()
        back = go & ~done
        if back.any():
            with single_threaded_blas():  # a reference solve here: no BLAS threads left spinning
                for i in np.flatnonzero(back):  # a step in Python, or a failure
                    errors[i] = self._hand_over(i, int(k0[i]))
        if self._rows is None:
            self._observe(go & done)
        return errors

    def _run_kernel(self, k0, k1) -> None:
        """Steps k0[i] .. k1[i] - 1 of every slot in one parallel compiled call on the batch's
        threads (numba's thread count restored after): the state rows' packed kernel, the
        typed-list one, or each slot's own MjData."""
        dt = self._dt
        numba, threads = self._numba, self.threads
        was = numba.get_num_threads()
        if was != threads:
            numba.set_num_threads(threads)
        try:
            if self._A is not None:
                self._call(self._kernels.run_rows_packed)(
                    k0, k1, dt, self._threads, self._spec, self._rows, self._A, self._D, self._SI, self._SF,
                    self.q, self.qd, self.tool, self._out)  # fmt: skip
            elif self._rows is not None:
                self._call(self._kernels.run_rows)(
                    k0, k1, dt, self._threads, self._spec, self._rows, self._laws, self._plug,
                    self._kernel, self._inputs, self._logs, self.q, self.qd, self.tool, self._out)  # fmt: skip
            else:
                self._call(self._kernels.run_chunks)(
                    k0, k1, dt, self._plants, self._laws, self._plug, self._kernel,
                    self._inputs, self._logs, self._out)  # fmt: skip
        finally:
            if was != threads:
                numba.set_num_threads(was)

    def _call(self, kernel):
        """``kernel`` called past numba's per-call dispatch (:class:`~scara_mj.sim.compiled.DirectCall`)."""
        from .compiled import DirectCall

        call = self._calls.get(kernel)
        if call is None:
            call = self._calls[kernel] = DirectCall(kernel)
        return call

    def _flush(self, i) -> None:
        """Slot i's simulation told how far it is (its ``k`` and log length)."""
        if self._stale[i]:
            s = self.sims[i]
            s.k = s.rec.n = int(self._k[i])
            self._stale[i] = False

    def _hand_over(self, i, k: int):
        """Slot i's step that the compiled code gave back (see ``CompiledRun.handle``)."""
        self._flush(i)
        s = self.sims[i]
        stop, why, status = int(self._out[i, 0]), int(self._out[i, 1]), int(self._out[i, 2])
        noise = self._noise[i : i + 1] if self._noisy[i] else None
        if self._rows is not None:
            self._to_plant(i)  # the Python step works on the plant's own MjData
        err = None
        try:
            s.k = s._compiled.handle(k, k + 1, noise, stop, why, self.force[i].copy(), status)
        except SimulationError as e:
            err = _failed(s, e)
        if self._rows is not None:
            self._from_plant(i)
        else:
            self._read_plant(i)
        self._k[i] = s.k
        s.rec.n = max(s.rec.n, s.k)
        return err

    def _prepare(self, i, s) -> None:
        """What slot i's step needs before the compiled call: a hook's event, a live
        reference sampled, the noise drawn (as the serial engine's chunk of one step)."""
        k = s.k
        comp = s._compiled
        if k >= self._next_event[i]:
            s.before_step(k * s.dt)
            self._next_event[i] = comp.next_hook_step(k * s.dt, k + 1)
            law = s.controller.compiled_law() if s.controller is not None else None
            if law is not None:
                from ..control.laws import law_args

                self._laws[i] = law_a = law_args(law)
                plant, _, inp, log = self._args[i]
                self._args[i] = (plant, law_a, inp, log)
                self._pack_slot(i)
        if comp.live:
            comp.sample_reference(k, k + 1)
        if self._noisy[i]:
            self._noise[i] = s.inputs.noise_rows(1)[0]

    def _read_plant(self, i) -> None:
        """Slot i's joint state and tool point from its plant into q, qd, tool."""
        p = self.sims[i].plant
        self.q[i], self.qd[i] = p.state()
        self.tool[i] = p.tool()

    def _observe(self, which) -> None:
        from .compiled import observe_many

        if which.all():
            with _numba_threads(self.threads):
                observe_many(self._plants, self.q, self.qd, self.tool)
            return
        for i in np.flatnonzero(which):
            self._read_plant(i)

    # ---- one model, the states as rows -------------------------------------------------------------
    def _fits(self, sim) -> bool:
        """Whether ``sim`` can run as a row of slot 0's model: a compiled MuJoCo plant of the
        same parameters, rates, integrator and scene size, no hooks (a hook may change its own
        model: a grasp writes the weld's pose)."""
        s0 = self.sims[0]
        m, m0 = sim.plant.m, s0.plant.m
        return (
            sim._compiled is not None
            and not sim.hooks
            and sim.plant.kind == "mujoco"
            and sim.params == s0.params
            and sim.physics_rate == s0.physics_rate
            and sim.integrator == s0.integrator
            and (m.nq, m.nv, m.nbody, m.neq, m.nu) == (m0.nq, m0.nv, m0.nbody, m0.neq, m0.nu)
        )

    def _choose_backend(self) -> None:
        """State rows when every slot fits (:meth:`_fits`), else their own MjData."""
        from numba.typed import List

        from .compiled import PlantArgs
        from .instability import COUNT, warning_address

        self._decided = True
        if any(s is None for s in self.sims) or not all(self._compiled) or not all(map(self._fits, self.sims)):
            return
        m = self.sims[0].plant.m
        self._spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
        self._rows = np.zeros((self.n, mujoco.mj_stateSize(m, self._spec)))
        p0 = self._plants[0]
        self._thread_data = [mujoco.MjData(m) for _ in range(_max_threads())]
        self._threads = List()
        for d in self._thread_data:
            self._threads.append(
                PlantArgs(
                    m._address,
                    d._address,
                    d.qpos,
                    d.qvel,
                    d.ctrl,
                    d.site_xpos,
                    p0.site,
                    p0.nsub,
                    p0.lim,
                    warning_address(d),
                    COUNT,
                )  # fmt: skip
            )
        self._model = m
        for i in range(self.n):
            self._from_plant(i)
        self.backend = "state rows"
        n = self.n
        self._A, self._D = np.zeros((n, 33), dtype=np.int64), np.zeros((n, 33, 3), dtype=np.int64)
        self._SI, self._SF = np.zeros((n, 11), dtype=np.int64), np.zeros((n, 3))
        for i in range(n):
            self._pack_slot(i)

    def _pack_slot(self, i) -> None:
        """Slot i's arrays packed for run_rows_packed (state rows only); an array of another
        layout sends every slot back to the typed lists (run_rows)."""
        if self._A is None:
            return
        from .compiled import PackedStep

        plant, law_a, inp, log = self._args[i]
        try:
            pack = PackedStep(plant, law_a, self._plug, inp, log, np.zeros(9))
        except ValueError:
            self._A = None
            self._packs = [None] * self.n
            return
        self._packs[i] = pack  # (keeps the arrays it points to alive)
        self._A[i], self._D[i], self._SI[i], self._SF[i] = pack.a, pack.d, pack.si, pack.sf

    def _from_plant(self, i) -> None:
        """Slot i's row from its plant's MjData (a new episode, a step taken in Python)."""
        p = self.sims[i].plant
        assert self._rows is not None
        mujoco.mj_getState(p.m, p.d, self._rows[i], self._spec)
        self._read_plant(i)

    def _to_plant(self, i) -> None:
        """Slot i's plant MjData from its row."""
        p = self.sims[i].plant
        assert self._rows is not None
        mujoco.mj_setState(p.m, p.d, self._rows[i], self._spec)
        mujoco.mj_kinematics(p.m, p.d)

    def sync(self, i: int) -> None:
        """Bring slot i's simulation up to date (its step counter and log length, and with
        the state rows its plant's MjData) before reading, logging or rendering it."""
        self._flush(i)
        if self._rows is not None:
            self._to_plant(i)

    def sync_all(self) -> None:
        """:meth:`sync` of every slot."""
        for i in range(self.n):
            if self.sims[i] is not None:
                self.sync(i)
