"""The one driver of the compiled engine: :class:`Stepper`, N slots advanced together.

A slot holds one reset :class:`~scara_mj.sim.core.Simulation` whose engine is the compiled
one. :meth:`Stepper.advance` takes every slot to its own target step; a single run is a
stepper of one slot (``Simulation`` makes one at each reset), a batch of runs a stepper of N
run to their ends (:func:`scara_mj.sim.batch.run_batch`), a vector environment a stepper of
N advanced one control step at a time (:meth:`Stepper.step`).

The stepper owns the scheduling. Per slot it prepares a stretch in Python (the hooks at
their events, the law read from the controller, the noise rows of the stretch drawn, a live
reference sampled), runs the stretches of all slots in one kernel call
(:mod:`scara_mj.sim.engine.kernel`), and does in Python what the kernel handed back: an
SDRE step it could not certify (that step in Python, then compiled again), a non-finite
force or state, a step MuJoCo reported unstable, a plug-in kernel that raised. A stretch ends
at the next hook event, after :data:`CHUNK` steps (a return to Python for Ctrl-C and the
progress bar), or at the target.

When every slot runs one model (the same parameters, rates and scene, no hooks: the
reaching task) the slots' states can be rows of one array stepped through one MjData per
thread (``shared_model``); the slot's own MjData is brought up to date by :meth:`sync`.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from contextlib import contextmanager

import mujoco
import numpy as np

from ..._blas import single_threaded_blas
from ..._deprecation import renamed
from ..._numba import install_requested, warn_compiling
from ...control.laws import LAW_PD, CompiledLaw, law_args
from ...control.plugin_law import PluginLaw, check_plugin_law
from ...model.closed_form import N_CONSTANTS
from ...plugins import plugin_home, raised_at
from ..errors import ControllerError, SimulationError
from ..inputs import InputPipeline
from ..instability import COUNT as N_WARNINGS
from ..instability import FIRST, unstable_error, warning_address
from ..stepping import describe_exception, t_after
from .kernel import (
    BAD_COMMAND,
    DONE,
    K0,
    K1,
    KERNEL_RAISED,
    NEED_PYTHON,
    STATUS,
    STOP,
    UNSTABLE,
    WHY,
    advance,
    advance_serial,
    plugin_cfunc,
    unstable_status,
)
from .layout import InputArgs, LogArgs, PlantArgs, PluginArgs, SlotArgs, SlotTable

__all__ = ["Stepper", "CHUNK", "NO_EVENT", "first_step_at", "thread_count", "max_threads"]

CHUNK = 4096  # compiled steps between returns to Python (Ctrl-C, progress bar)
NO_EVENT = 2**62  # the step of "no hook event ahead"

_NONE_I = np.zeros(0, dtype=np.int64)
_EMPTY_NOISE = np.zeros((0, 6))
_EMPTY_FORCE = np.zeros((0, 3))
_EMPTY_QPOS = np.zeros((0, 0))
_NO_PLUGIN = PluginArgs(False, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
_DUMMY_LAW = None


def _dummy_law():
    """A law's fields for a slot whose law is not run (a plug-in, or no controller)."""
    global _DUMMY_LAW
    if _DUMMY_LAW is None:
        _DUMMY_LAW = law_args(CompiledLaw(LAW_PD, np.zeros(N_CONSTANTS), np.zeros(3)))
    return _DUMMY_LAW


def max_threads() -> int:
    """The most threads numba may run (its NUMBA_NUM_THREADS: the cores, unless set)."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]  # set at numba's import


def thread_count(threads: int | None) -> int:
    """The threads a stepper uses: ``threads``, or every core numba sees (None).

    Raises
    ------
    ValueError
        ``threads`` is not an integer in [1, 1024] or None.
    """
    if threads is None:
        return max_threads()
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 1024:
        raise ValueError(f"threads = {threads!r}: an integer in [1, 1024], or None for every core")
    return min(int(threads), max_threads())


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


def first_step_at(tn: float, k_min: int, dt: float) -> int:
    """The first step k >= k_min with k dt >= tn - 1e-12: the test a hook makes (the Python
    step calls hooks every step; the compiled engine must stop at the same step)."""
    k = max(k_min, math.ceil((tn - 1e-12) / dt))
    while k > k_min and (k - 1) * dt >= tn - 1e-12:
        k -= 1
    while k * dt < tn - 1e-12:
        k += 1
    return k


@contextlib.contextmanager
def _kernel_errors(law, flag):
    """The exceptions a plug-in's kernel raised during the block (numba's C wrapper of the
    kernel cannot pass them on: it hands them to ``sys.unraisablehook`` and returns 0).
    ``flag`` (1,): set to 1 at the raise, which the kernel reads after each call of the
    plug-in to stop at that step (:data:`~scara_mj.sim.engine.kernel.KERNEL_RAISED`)."""
    raised: list[BaseException] = []
    if not isinstance(law, PluginLaw):
        yield raised
        return
    saved = sys.unraisablehook
    flag[0] = 0.0

    def hook(u):
        # numba's wrapper reports the kernel's exception "in" its CPU context (a string)
        if u.exc_value is not None and isinstance(u.object, str) and "numba" in u.object:
            raised.append(u.exc_value)
            flag[0] = 1.0
        else:
            saved(u)

    sys.unraisablehook = hook
    try:
        yield raised
    finally:
        sys.unraisablehook = saved


def _first_call(label: str, kernel, *args) -> int:
    """``kernel(*args)`` from Python (a plug-in's kernel at the first reference); an exception
    it raises is one line naming the plug-in's file and line."""
    try:
        return kernel(*args)
    except Exception as e:  # noqa: BLE001 - the plug-in's kernel: one line, with its file and line
        raise ValueError(
            f"controller {label!r}: its PluginLaw kernel raised at the first reference: "
            f"{type(e).__name__}: {' '.join(str(e).split())}{raised_at(e, [plugin_home(kernel.py_func)])}"
        ) from e


def _check_law(law, label: str, ref0: np.ndarray, dt: float) -> None:
    """Refuse a law the kernel cannot run: another type than CompiledLaw / PluginLaw; a
    plug-in whose arrays or kernel are wrong, or whose kernel raises or leaves a non-finite
    force at the first reference (run on a copy of its state)."""
    if isinstance(law, PluginLaw):
        check_plugin_law(law, label, N_CONSTANTS)
        plugin_cfunc(law.kernel, label)
        u = np.full(3, np.nan)
        r = ref0
        st = _first_call(
            label, law.kernel, 0.0, dt, r[:3].copy(), r[3:6].copy(), r[:3].copy(), r[3:6].copy(), r[6:].copy(),
            law.constants, law.params, law.state.copy(), u,
        )  # fmt: skip
        if st == 0 and not np.all(np.isfinite(u)):
            raise ValueError(
                f"controller {label!r}: its PluginLaw kernel left u = {u.tolist()} at the first "
                "reference: it must write 3 finite forces into u (or return a non-zero status)"
            )
    elif law is not None and not isinstance(law, CompiledLaw):
        raise ValueError(
            f"controller {label!r}: compiled_law() returned {type(law).__name__}; expected a "
            "PluginLaw (a plug-in) or a CompiledLaw (the built-ins) or None"
        )


class _Slot:
    """What the stepper keeps of one slot between calls (Python side)."""

    __slots__ = (
        "sim", "ref", "model", "law", "kernel", "raised", "chunk_start", "noise",
        "law_version", "law_class", "force_on",
    )  # fmt: skip

    def __init__(self, sim, ref, model):
        self.sim, self.ref, self.model = sim, ref, model
        self.law = None
        self.kernel = None  # the plug-in's C function, or None
        self.raised = np.zeros(1)
        self.chunk_start = 0
        self.noise = None  # this stretch's noise rows, or None
        self.law_version = -1
        self.law_class: type | None = None
        self.force_on = False


class Stepper:
    """N slots of the compiled engine, advanced together (see the module's text).

    Parameters
    ----------
    n : int
        Slots (>= 1).
    threads : int or None
        Threads of the kernel call (None: every core numba sees; 1: the calling thread).
    shared_model : bool or None
        Whether the slots' states are rows of one array stepped through one MjData per
        thread: True requires every slot to run one model (:meth:`fits`), False never,
        None (default) decides at the first step (True when every slot fits).
    wall_time : bool
        Add each kernel call's wall time, shared out, to the slots' simulations (a batch;
        a single run measures its own).

    Attributes
    ----------
    force : (n, 3) float64
        The force from outside of each slot in :meth:`step` (N m, N m, N).
    obs : (n, 9) float64
        After a step: each slot's q, qd (3 each) and tool point (3, m); :attr:`q`,
        :attr:`qd`, :attr:`tool` are views of it.
    k, n_steps : (n,) int64
        The next step of each slot and the steps of its run.
    state_storage : str
        Where the slots' MuJoCo states are kept while the kernel steps them: ``"state rows"``
        (rows of one array, loaded into one MjData per thread) or ``"own MjData"`` (each
        slot's plant's), decided at the first step. (``backend``: its deprecated spelling.)
    """

    def __init__(self, n: int, threads: int | None = 1, shared_model: bool | None = None, wall_time: bool = False):
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"n = {n!r}: the number of slots, an integer >= 1")
        if shared_model not in (None, True, False):
            raise ValueError(f"shared_model = {shared_model!r}: True, False or None (decide at the first step)")
        self.n, self.threads = n, thread_count(threads)
        self.sims: list = [None] * n
        self._slots: list = [None] * n
        self.force = np.zeros((n, 3))
        self.obs = np.zeros((n, 9))
        self.q, self.qd, self.tool = self.obs[:, 0:3], self.obs[:, 3:6], self.obs[:, 6:9]
        self.k = np.zeros(n, dtype=np.int64)
        self.n_steps = np.zeros(n, dtype=np.int64)
        self._compiled = np.zeros(n, dtype=bool)
        self._plugin = np.zeros(n, dtype=bool)
        self._account_wall = bool(wall_time)
        self._python_first = np.zeros(n, dtype=bool)  # noisy or live: a stretch per call
        self._next_event = np.zeros(n, dtype=np.int64)
        self._chunk_end = np.zeros(n, dtype=np.int64)
        self._stale = np.zeros(n, dtype=bool)
        self._ctl = np.zeros((n, 5), dtype=np.int64)
        self._shared_wanted = shared_model
        self._decided = False
        self._states = np.zeros((n, 0))
        self._spec = 0
        self._thread_data: list = []
        self.table = SlotTable(n)
        self.state_storage = "own MjData"
        self._dt: float | None = None
        self.parallel_wall_s = 0.0
        self._calls: dict = {}

    # ---- slots ------------------------------------------------------------------------------------
    def set(self, i: int, sim) -> float:
        """Slot i now runs ``sim`` (reset, not yet stepped); returns the seconds spent
        compiling the kernel (or loading it from numba's cache).

        Raises
        ------
        ValueError
            ``i`` out of range; a control period other than the other slots'; with state rows,
            a simulation of another model; a law the kernel cannot run.
        """
        if not 0 <= i < self.n:
            raise ValueError(f"slot {i}: must lie in [0, {self.n})")
        if self._dt is not None and any(s is not None for j, s in enumerate(self.sims) if j != i):
            if float(sim.dt) != self._dt:
                raise ValueError(f"slot {i}: control period {sim.dt} s, not the other slots' {self._dt} s")
        self._dt = float(sim.dt)
        if self._decided and self.state_storage == "state rows" and not self.fits(sim):
            raise ValueError(f"slot {i}: its simulation does not run the stepper's one model")
        for call in self._calls.values():
            call.forget()
        self.sims[i] = sim
        self.k[i] = sim.k
        self.n_steps[i] = sim.n_steps
        self._stale[i] = False
        self._next_event[i] = sim.k  # the hooks run at the first step, as a stretch starts
        self._chunk_end[i] = sim.k
        self._compiled[i] = sim.engine == "compiled"
        if not self._compiled[i]:
            self._slots[i] = None
            self._read_plant(i)
            return 0.0
        handles = sim.plant.compiled_handles()
        slot = _Slot(sim, sim.reference_rows(), handles.model)
        self._slots[i] = slot
        self._python_first[i] = sim.inputs.any_noise or bool(sim.trajectory.live)
        self._bind(i, slot, handles)
        t0 = time.perf_counter()
        label = sim.info["controller"]
        law = sim.controller.compiled_law() if sim.controller is not None else None
        _check_law(law, label, slot.ref[0], sim.dt)
        self._bind_law(i, law)
        with warn_compiling():  # (the variant this stepper calls: serial or on threads, plug-in or not)
            if self._slots[i].kernel is not None:
                self._call_plugin(i, dry=True)
            else:
                self._call_kernel(np.array([i]), dry=True)
            # the C functions its law calls by address (compiled meanwhile in a child, maybe):
            # waited for here, with the compile, not in the run's timed steps
            install_requested()
        if self._decided and self.state_storage == "state rows":
            self._from_plant(i)
        else:
            self._read_plant(i)
        return time.perf_counter() - t0

    def _bind(self, i: int, slot: _Slot, handles) -> None:
        """Slot i's arrays (plant, inputs, log) into its row of the table."""
        sim, d = slot.sim, handles.data
        plant = PlantArgs(
            handles.model._address, d._address, d.qpos, d.qvel, d.ctrl, d.site_xpos, int(handles.tool_site),
            int(round(sim.dt * handles.physics_rate)), np.ascontiguousarray(sim.inputs.limits, dtype=np.float64),
            warning_address(d), N_WARNINGS,
        )  # fmt: skip
        inp = sim.inputs
        self.table.put(i, "plant", plant)
        self.table.put(
            i,
            "inputs",
            InputArgs(slot.ref, _EMPTY_NOISE, inp.delay_buf, inp.head, _EMPTY_FORCE, sim.controller is not None),
        )
        self.table.put(i, "slot", SlotArgs(float(sim.dt), self._spec))
        slot.force_on = False

    def _bind_law(self, i: int, law) -> None:
        """Slot i's law (built-in, plug-in, or None: no controller) and its log columns."""
        slot = self._slots[i]
        rec = slot.sim.rec
        slot.law = law
        plugin = isinstance(law, PluginLaw)
        if law is None:
            names, law_index, state_index = (), _NONE_I, _NONE_I
        else:
            names, index = law.diag_names, np.ascontiguousarray(law.diag_index, dtype=np.int64)
            # the diagnostics' slots: in the built-in law's counters, or in the plug-in's state
            law_index, state_index = (_NONE_I, index) if plugin else (index, _NONE_I)
        log = LogArgs(
            rec.q, rec.qd, rec.tau_cmd, rec.tau, rec.tool, rec.saturated,
            _EMPTY_QPOS if rec.qpos_full is None else rec.qpos_full, rec.use_diag_block(names), law_index, state_index,
        )  # fmt: skip
        self.table.put(i, "log", log)
        if plugin:
            self.table.put(i, "law", _dummy_law())
            self.table.put(i, "plug", PluginArgs(True, law.constants, law.params, law.state, slot.raised))
            slot.kernel = plugin_cfunc(law.kernel)
            self._plugin[i] = True
        else:
            self._plugin[i] = False
            self.table.put(i, "law", law_args(law) if law is not None else _dummy_law())
            self.table.put(i, "plug", _NO_PLUGIN)
            slot.kernel = None
        c = slot.sim.controller
        slot.law_version = c.law_version if c is not None else 0
        slot.law_class = type(c)

    # ---- advancing -------------------------------------------------------------------------------
    def step(self, active) -> list:
        """One control step of each slot where ``active`` (n,) is True, with its force from
        outside in :attr:`force` (added to its controller's, or alone without one); returns
        per slot None, or the :class:`~scara_mj.sim.errors.SimulationError` it stopped with
        (its ``.log`` the run so far). :attr:`obs` holds each stepped slot's state after."""
        active = np.asarray(active, bool)
        return self.advance(self.k + active, active, force=True)

    def advance(self, targets, active=None, force: bool = False, rounds: int | None = None) -> list:
        """Advance every slot where ``active`` (default: every slot set) from its step to
        ``targets`` (n,) (a slot past its run's end steps in Python, as ``Simulation.step``
        does). ``force``: add :attr:`force` at every step. ``rounds``: at most that many kernel
        calls (each slot one stretch a call; None: until the targets). Returns per slot None or
        the error it stopped with (its ``.log`` the run so far)."""
        if not self._decided:
            self._choose_state_storage()
        errors: list = [None] * self.n
        targets = np.asarray(targets, dtype=np.int64)
        go = np.array([s is not None for s in self.sims]) if active is None else np.asarray(active, bool).copy()
        go &= targets > self.k
        outside = go & ~(self._compiled & (self.k < self.n_steps))
        if outside.any():
            self._python_slots(np.flatnonzero(outside), targets, force, errors)
            go &= ~outside
        self._check_laws(go)
        want = go.copy()
        done_rounds = 0
        while go.any() and (rounds is None or done_rounds < rounds):
            go = self._round(go, targets, force, errors)
            done_rounds += 1
        short = want & (self.k < targets) & np.array([e is None for e in errors])
        if rounds is None and short.any():  # past the run's end: Python steps, as Simulation.step takes them
            self._python_slots(np.flatnonzero(short), targets, force, errors)
        return errors

    def advance_one(self, i: int, target: int, force: bool = False) -> None:
        """One stretch of slot i alone (a single run's own stepper), towards ``target`` (its
        run's end at most): to the next hook event, :data:`CHUNK` steps or the target, with
        the hand-overs on the way. ``force``: add ``force[i]`` at every step.

        Raises
        ------
        SimulationError
            The run stopped (without its partial log: the caller attaches it).
        """
        sim, slot = self.sims[i], self._slots[i]
        k = sim.k
        if k != self.k[i]:  # the run was stepped by another driver: a stretch from here
            self.k[i] = self._chunk_end[i] = self._next_event[i] = k
        c = sim.controller
        if c is not None and (c.law_version != slot.law_version or type(c) is not slot.law_class):
            self._next_event[i] = self._chunk_end[i] = k
        if k >= self._chunk_end[i]:
            self._prepare(i, target)
        if force != slot.force_on:
            if force:
                self.table.put_field(i, "inputs", "force", self.force[i : i + 1])
                slot.force_on = True
            else:
                self._forces_off(i)
        ctl = self._ctl
        end = min(target, int(self._chunk_end[i]))
        while k < end:
            ctl[i, K0] = k
            ctl[i, K1] = end
            if slot.kernel is not None:
                self._call_plugin(i)
            else:
                t = self.table
                self._direct(advance_serial)(None, ctl, t.A, t.D, t.SI, t.SF, self.obs, self._states)
            if ctl[i, WHY] == DONE:
                k = end
                self.k[i] = k
                sim.record_progress(k)
                if k >= sim.n_steps and c is not None:
                    c.after_compiled_run()
            else:
                err = self._hand_over(i, force)
                if err is not None:
                    raise err
                k = int(self.k[i])

    def _round(self, go, targets, force: bool, errors: list):
        """One kernel call for the slots ``go`` (each to the end of its stretch or its target),
        the hand-overs after it; returns the slots still short of their targets."""
        k0 = self.k
        prep = go & (k0 >= self._chunk_end)
        if prep.any():
            with single_threaded_blas():  # a hook's model change solves small CAREs
                for i in np.flatnonzero(prep).tolist():
                    try:
                        self._prepare(i, int(targets[i]))
                    except SimulationError as e:
                        errors[i] = self._failed(i, e)
                        go[i] = False
        if force:
            self._forces_on(go)
        else:
            for i in np.flatnonzero(go & self._force_any()).tolist():
                self._forces_off(i)
        ctl = self._ctl
        ctl[:, K0] = k0
        ctl[:, K1] = np.where(go, np.minimum(targets, np.minimum(self._chunk_end, self.n_steps)), k0)
        t0 = time.perf_counter()
        plugins = go & self._plugin
        if plugins.any():  # one plug-in slot a call, on this thread (its kernel's errors are caught here)
            for i in np.flatnonzero(plugins).tolist():
                try:
                    self._call_plugin(i)
                except SimulationError as e:
                    errors[i] = self._failed(i, e)
                    go[i] = False
            builtin = go & ~self._plugin
            if builtin.any():
                self._call_kernel(np.flatnonzero(builtin))
        else:
            self._call_kernel(np.flatnonzero(go))
        wall = time.perf_counter() - t0
        self.parallel_wall_s += wall
        done = go & (ctl[:, WHY] == DONE)
        np.copyto(self.k, ctl[:, K1], where=done)
        self._stale |= done
        if self._account_wall:  # the shared call, shared out
            share = wall / max(1, int(go.sum()))
            for i in np.flatnonzero(go).tolist():
                self.sims[i].add_wall_time(share)
        finished = done & (self.k >= self.n_steps)
        if finished.any():
            for i in np.flatnonzero(finished).tolist():
                self._flush(i)
                c = self.sims[i].controller
                if c is not None:
                    c.after_compiled_run()
        back = go & ~done
        if back.any():
            with single_threaded_blas():  # a reference solve here: no BLAS threads left spinning
                for i in np.flatnonzero(back).tolist():
                    err = self._hand_over(i, force)
                    if err is not None:
                        errors[i] = self._failed(i, err)
                        go[i] = False
        return go & (self.k < targets) & (self.k < self.n_steps)

    def _call_kernel(self, which, dry: bool = False) -> None:
        """The built-in kernel call for the slots ``which`` (the others' stretches empty):
        on numba's threads when the stepper has several slots and threads, else on this
        thread (so a run compiles one of the two). ``dry``: no step (compiles or loads it)."""
        ctl = self._ctl
        if dry or len(which) < self.n:
            call = ctl.copy()
            mask = np.ones(self.n, bool)
            if not dry:
                mask[which] = False
            call[mask, K1] = call[mask, K0] = self.k[mask]
        else:
            call = ctl
        t = self.table
        if not dry:  # the C functions a law calls by address (compiled meanwhile, maybe elsewhere)
            install_requested()
        args = (None, call, t.A, t.D, t.SI, t.SF, self.obs, self._states)
        if self.threads == 1 or self.n == 1:
            self._direct(advance_serial)(*args)
        else:
            with _numba_threads(self.threads):
                self._direct(advance)(*args)
        if call is not ctl and not dry:
            ctl[which] = call[which]

    def _call_plugin(self, i: int, dry: bool = False) -> None:
        """Slot i's stretch with its plug-in kernel, alone, on this thread (``dry``: no step)."""
        slot = self._slots[i]
        ctl = np.zeros((self.n, 5), dtype=np.int64)
        ctl[:, K0] = ctl[:, K1] = self.k
        if not dry:
            ctl[i] = self._ctl[i]
        t = self.table
        if not dry:
            install_requested()
        with _kernel_errors(slot.law, slot.raised) as raised:
            advance_serial(slot.kernel, ctl, t.A, t.D, t.SI, t.SF, self.obs, self._states)
        if dry:
            return
        self._ctl[i] = ctl[i]
        if raised:
            self._kernel_raised(i, raised[0], int(ctl[i, K0]), int(ctl[i, STOP]), int(ctl[i, WHY]))

    def _direct(self, dispatcher):
        call = self._calls.get(dispatcher)
        if call is None:
            call = self._calls[dispatcher] = _DirectCall(dispatcher)
        return call

    def _forces_on(self, go) -> None:
        """The force rows of the slots ``go`` point at :attr:`force` (once per slot)."""
        for i in np.flatnonzero(go).tolist():
            slot = self._slots[i]
            if not slot.force_on:
                self.table.put_field(i, "inputs", "force", self.force[i : i + 1])
                slot.force_on = True

    def _force_any(self) -> np.ndarray:
        """(n,) whether each slot's force rows are on."""
        return np.array([s is not None and s.force_on for s in self._slots])

    def _forces_off(self, i: int) -> None:
        slot = self._slots[i]
        if slot.force_on:
            self.table.put_field(i, "inputs", "force", _EMPTY_FORCE)
            slot.force_on = False

    def _check_laws(self, go) -> None:
        """A controller whose law changed (``Controller.law_changed``), or whose class did, since
        it was bound: its law is read again before the next step."""
        for i in np.flatnonzero(go).tolist():
            slot = self._slots[i]
            c = slot.sim.controller
            if c is not None and (c.law_version != slot.law_version or type(c) is not slot.law_class):
                self._next_event[i] = min(self._next_event[i], self.k[i])
                self._chunk_end[i] = self.k[i]

    def _prepare(self, i: int, target: int) -> None:
        """Slot i's next stretch: the hooks if an event is due (then the law read again), the
        stretch's end, its noise rows and live reference."""
        slot, sim = self._slots[i], self.sims[i]
        k = int(self.k[i])
        self._flush(i)
        if k < self._chunk_end[i] and not self._python_first[i]:
            return  # (a stretch resumed after a hand-over)
        dt = sim.dt
        if k >= self._next_event[i]:
            if self.state_storage == "state rows":
                self._to_plant(i)
            sim.before_step(k * dt)
            self._next_event[i] = self._next_hook_step(sim, k * dt, k + 1)
            if sim.controller is not None:
                law = sim.controller.compiled_law()
                if law is None:
                    raise SimulationError(
                        f"controller {sim.info['controller']!r} stopped offering a compiled law at t = {k * dt:.4f} s"
                    )
                self._bind_law(i, law)
        end = min(int(self._next_event[i]), k + CHUNK, int(self.n_steps[i]))
        if self._python_first[i]:
            end = min(end, target)
        self._chunk_end[i] = end
        slot.chunk_start = k
        if sim.trajectory.live:  # a reference that changes during the run: sampled now, for this stretch
            sim.sample_reference_rows(k, end, slot.ref)
        noise = sim.inputs.noise_rows(end - k)
        slot.noise = noise
        self.table.put_field(i, "inputs", "noise", noise if noise is not None else _EMPTY_NOISE)

    @staticmethod
    def _next_hook_step(sim, t: float, k_min: int) -> int:
        """The first step from ``k_min`` at which one of the hooks has something to do after
        time ``t`` (:data:`NO_EVENT` when none has)."""
        k = NO_EVENT
        for h in sim.hooks:
            tn = h.next_time(t)
            if math.isfinite(tn):
                k = min(k, first_step_at(tn, k_min, sim.dt))
        return k

    def _hand_over(self, i: int, force: bool):
        """What the kernel said when slot i stopped short of its stretch's end: a step in
        Python (then the stretch goes on, compiled), or the error the run stops with."""
        self._flush(i)
        slot, sim = self._slots[i], self.sims[i]
        stop, why, status = int(self._ctl[i, STOP]), int(self._ctl[i, WHY]), int(self._ctl[i, STATUS])
        dt, label = sim.dt, sim.info["controller"]
        sim.record_progress(stop)
        self.k[i] = stop
        err = None
        try:
            if why == NEED_PYTHON:  # e.g. an SDRE solve the kernel could not certify
                if self.state_storage == "state rows":
                    self._to_plant(i)
                row = slot.noise[stop - slot.chunk_start] if slot.noise is not None else None
                f = self.force[i].copy() if force else None
                sim.python_step(stop, f, noise=InputPipeline.split_row(row, sim.inputs.noisy), ref_row=slot.ref[stop])
                sim.record_progress(stop + 1)
                self.k[i] = stop + 1
                if slot.noise is not None:  # the stretch goes on with its remaining rows
                    self.table.put_field(i, "inputs", "noise", slot.noise[stop + 1 - slot.chunk_start :])
                if stop + 1 >= sim.n_steps and sim.controller is not None:
                    sim.controller.after_compiled_run()
                if self.state_storage == "state rows":
                    self._from_plant(i)
                else:
                    self._read_plant(i)
                return None
            if why == BAD_COMMAND:
                raise ControllerError(
                    f"controller {label!r} returned a non-finite force "
                    f"{sim.rec.tau_cmd[stop].tolist()} at t = {stop * dt:.4f} s"
                )
            if why == UNSTABLE:  # step `stop` did not complete: the log keeps the steps before it
                substep, w, info = unstable_status(status)
                m = slot.model
                raise unstable_error(m, FIRST + w, info, stop * dt + substep * float(m.opt.timestep), stop, substep)
            sim.record_progress(stop + 1)
            self.k[i] = stop + 1
            raise SimulationError(f"plant state became non-finite at t = {t_after(stop, dt):.4f} s")
        except SimulationError as e:
            err = e
        if self.state_storage == "state rows":
            self._from_plant(i)
        return err

    def _kernel_raised(self, i: int, e: BaseException, k0: int, k1: int, why: int) -> None:
        """Slot i's plug-in kernel raised: at step k1 (the kernel stopped there, the log kept up
        to it, as the Python step keeps it when ``__call__`` raises), or somewhere in steps
        k0 .. k1-1 (the log kept up to k0)."""
        slot, sim = self._slots[i], self.sims[i]
        at_step = why == KERNEL_RAISED
        sim.record_progress(k1 if at_step else k0)
        self.k[i] = k1 if at_step else k0
        self._ctl[i, WHY] = KERNEL_RAISED
        homes = [plugin_home(getattr(sim.controller, "wrapped", sim.controller)), plugin_home(slot.law.kernel.py_func)]
        dt = sim.dt
        when = f"at t = {k1 * dt:.4f} s" if at_step else f"in the steps from t = {k0 * dt:.4f} to {k1 * dt:.4f} s"
        self._pending_error = ControllerError(
            f"controller {sim.info['controller']!r}: its compiled kernel raised {describe_exception(e)}"
            f"{raised_at(e, homes)} {when} (a kernel cannot raise through the compiled engine: return a "
            "non-zero status to hand a step to __call__)"
        )
        self._pending_error.__cause__ = e
        raise self._pending_error

    def _failed(self, i: int, e: SimulationError) -> SimulationError:
        """``e`` with slot i's partial log attached, as ``Simulation.run`` raises it."""
        self._flush(i)
        return self.sims[i].attach_partial_log(e)

    def _python_slots(self, which, targets, force: bool, errors: list) -> None:
        """Slots the kernel does not step (an engine other than the compiled, or past the run's
        end): ``Simulation.step`` on each."""
        with single_threaded_blas():  # a Python step (a Python controller's products)
            for i in which:
                self._flush(i)
                s = self.sims[i]
                if self.state_storage == "state rows":
                    self._to_plant(i)
                try:
                    s.step(int(targets[i] - s.k), force=self.force[i].copy() if force else None)
                except SimulationError as e:
                    errors[i] = e
                self.k[i] = s.k
                if self.state_storage == "state rows":
                    self._from_plant(i)
                else:
                    self._read_plant(i)

    # ---- the slots' own view ----------------------------------------------------------------------
    def _flush(self, i) -> None:
        """Slot i's simulation told how far it is (its step and log length)."""
        if self._stale[i]:
            self.sims[i].record_progress(int(self.k[i]))
            self._stale[i] = False

    def _read_plant(self, i) -> None:
        """Slot i's joint state and tool point from its plant into :attr:`obs`."""
        self.sims[i].observe_into(self.obs[i])

    def sync(self, i: int) -> None:
        """Bring slot i's simulation up to date (its step and log length, and with state rows
        its plant's MjData) before reading, logging or rendering it."""
        self._flush(i)
        if self.state_storage == "state rows":
            self._to_plant(i)

    def sync_all(self) -> None:
        """:meth:`sync` of every slot set."""
        for i in range(self.n):
            if self.sims[i] is not None:
                self.sync(i)

    # ---- one model, the states as rows -------------------------------------------------------------
    def fits(self, sim) -> bool:
        """Whether ``sim`` can run as a state row of slot 0's model: a compiled MuJoCo plant of
        the same parameters, rates, integrator and scene size, no hooks (a hook may change its
        own model: a grasp writes the weld's pose)."""
        s0 = self.sims[0]
        if s0 is None or sim.engine != "compiled" or sim.hooks or sim.plant.kind != "mujoco":
            return False
        m, m0 = sim.plant.m, s0.plant.m
        return (
            sim.params == s0.params
            and sim.physics_rate == s0.physics_rate
            and sim.integrator == s0.integrator
            and (m.nq, m.nv, m.nbody, m.neq, m.nu) == (m0.nq, m0.nv, m0.nbody, m0.neq, m0.nu)
        )

    def _choose_state_storage(self) -> None:
        """State rows when wanted and every slot fits (:meth:`fits`), else their own MjData."""
        self._decided = True
        if self._shared_wanted is False or any(s is None for s in self.sims):
            return
        if not all(self.fits(s) for s in self.sims):
            if self._shared_wanted:
                raise ValueError("shared_model = True: the slots do not all run one model (see Stepper.fits)")
            return
        m = self.sims[0].plant.m
        self._spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
        self._states = np.zeros((self.n, mujoco.mj_stateSize(m, self._spec)))
        threads = max_threads()
        table = self.table = self.table.grown(self.n + threads)
        p0 = self.sims[0]
        lim = np.ascontiguousarray(p0.inputs.limits, dtype=np.float64)
        site = int(p0.plant.compiled_handles().tool_site)
        nsub = int(round(p0.dt * p0.plant.compiled_handles().physics_rate))
        self._thread_data = [mujoco.MjData(m) for _ in range(threads)]
        for t, d in enumerate(self._thread_data):
            plant = PlantArgs(
                m._address, d._address, d.qpos, d.qvel, d.ctrl, d.site_xpos, site, nsub, lim,
                warning_address(d), N_WARNINGS,
            )  # fmt: skip
            table.put(self.n + t, "plant", plant)
        for i in range(self.n):
            table.put_field(i, "slot", "spec", self._spec)
            self._from_plant(i)
        self.state_storage = "state rows"

    def _from_plant(self, i) -> None:
        """Slot i's row from its plant's MjData (a new episode, a step taken in Python)."""
        p = self.sims[i].plant
        mujoco.mj_getState(p.m, p.d, self._states[i], self._spec)
        self._read_plant(i)

    def _to_plant(self, i) -> None:
        """Slot i's plant MjData from its row."""
        p = self.sims[i].plant
        mujoco.mj_setState(p.m, p.d, self._states[i], self._spec)
        mujoco.mj_kinematics(p.m, p.d)

    @property
    def backend(self) -> str:
        """Deprecated spelling of :attr:`state_storage` (until the next release)."""
        renamed("Stepper.backend", "Stepper.state_storage", "the loop engine is Simulation.engine")
        return self.state_storage


class _DirectCall:
    """A numba function called many times with arguments of unchanging types (the per-step
    call of a vector environment): the first call goes through numba's dispatcher, which
    finds (or compiles) the overload; later calls go straight to that overload's entry point,
    skipping the type dispatch. The caller promises the types stay those of the first call
    until it calls :meth:`forget` (which it does whenever it rebinds a slot)."""

    def __init__(self, dispatcher):
        self.dispatcher = dispatcher
        self._entry = None

    def forget(self) -> None:
        """The argument types may change: the next call dispatches again."""
        self._entry = None

    def __call__(self, *args):
        if self._entry is not None:
            return self._entry(*args)
        import numba

        with warn_compiling():
            out = self.dispatcher(*args)
        cres = self.dispatcher.overloads.get(tuple(numba.typeof(a) for a in args))
        self._entry = cres.entry_point if cres is not None else None
        return out
