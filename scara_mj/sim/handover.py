"""Choosing the engine, and the hand-overs between the compiled engine and Python.

The compiled engine (:mod:`scara_mj.sim.compiled`) runs the closed loop without Python until
something only Python can do: a hook's event (grasp, release), an SDRE step the kernel could
not certify, a non-finite force or state, a step MuJoCo reported unstable.
:class:`CompiledRun` advances it chunk by chunk and does those steps in Python, so that both
engines give the same log.
"""

from __future__ import annotations

import contextlib
import math
import sys

import numpy as np

from ..control.controllers.base import Controller, controller_label
from ..control.plugin_law import PluginLaw, check_diagnostic_names
from ..plugins import plugin_home, raised_at
from .compiled import AVAILABLE as COMPILED_AVAILABLE
from .compiled import (
    BAD_COMMAND,
    DONE,
    KERNEL_RAISED,
    NEED_PYTHON,
    UNSTABLE,
    CompiledEngine,
    unavailable_reason,
    unstable_status,
)
from .errors import ControllerError, SimulationError
from .inputs import InputPipeline
from .instability import FIRST, unstable_error
from .stepping import describe_exception, t_after

__all__ = ["compiled_engine_blockers", "CompiledRun", "first_step_at", "CHUNK", "check_law_diagnostics"]

CHUNK = 4096  # compiled steps between returns to Python (Ctrl-C, progress bar)
NO_EVENT = 2**62  # the step of "no hook event ahead"


def first_step_at(tn: float, k_min: int, dt: float) -> int:
    """The first step k >= k_min with k dt >= tn - 1e-12: the test a hook makes (the Python
    step calls hooks every step; the compiled engine must stop at the same step)."""
    k = max(k_min, math.ceil((tn - 1e-12) / dt))
    while k > k_min and (k - 1) * dt >= tn - 1e-12:
        k -= 1
    while k * dt < tn - 1e-12:
        k += 1
    return k


def compiled_engine_blockers(plant, controller: Controller | None, hooks) -> list[str]:
    """Why ``engine="compiled"`` cannot run this set-up (empty: it can). It asks each part:
    the plant for its MuJoCo handles, the controller for its law, each hook when it acts."""
    why = []
    if not COMPILED_AVAILABLE:
        why.append(f"the compiled loop is unavailable ({unavailable_reason()})")
    if plant.compiled_handles() is None:
        why.append(
            f"plant {plant.kind} ({type(plant).__name__}) offers the compiled engine no MuJoCo arm "
            "(compiled_handles() is None: only MujocoPlant has one; a motor or analytic plant runs in Python)"
        )
    if controller is not None:
        if plant.sensors() is not None:
            why.append("the controller observes extra sensors")
        law = controller.compiled_law()
        if law is None:
            why.append(
                f"controller {controller_label(controller)!r} offers no compiled law "
                "(built-ins: pd, computed_torque, lqr, sdre with the coupled structure and solver fast; "
                "a plug-in: compiled_law() returning a PluginLaw)"
            )
        elif not _diagnostics_compiled(controller, law):
            why.append(
                f"controller {controller_label(controller)!r} has its own diagnostics() (Python: logged by "
                "the Python step; a PluginLaw logs its state through diag_names)"
            )
    for h in hooks:
        if h.runs_every_step:
            why.append(f"hook {h!r} has no next_time(t) (it would have to run every step)")
    return why


def check_law_diagnostics(controller: Controller, law, label: str) -> None:
    """Refuse a plug-in law whose ``diag_names`` are not the names of the controller's own
    ``diagnostics()`` (see :func:`scara_mj.control.plugin_law.check_diagnostic_names`); a
    ``diagnostics()`` that raises before the first step is left to the Python step, which
    reports it at that step."""
    if not isinstance(law, PluginLaw):
        return
    try:
        names = list(controller.diagnostics() or {})
    except Exception:  # noqa: BLE001 - reported by the Python step (with the time), not here
        return
    check_diagnostic_names(law, names, label)


@contextlib.contextmanager
def _kernel_errors(law, flag):
    """The exceptions a plug-in's kernel raised during the block (numba's C wrapper of the
    kernel cannot pass them on: it hands them to ``sys.unraisablehook`` and returns 0).
    ``flag`` (1,): set to 1 at the raise, which the compiled loop reads after each call of
    the kernel to stop at that step (:data:`~scara_mj.sim.compiled.KERNEL_RAISED`)."""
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


def _diagnostics_compiled(controller, law) -> bool:
    """Whether the compiled law logs everything ``diagnostics()`` gives: the built-in laws
    log their counters, so a subclass overriding ``diagnostics`` needs Python."""
    if isinstance(law, PluginLaw):
        return True
    base = next((cls for cls in type(controller).__mro__ if "compiled_law" in vars(cls)), Controller)
    return controller._diagnostics_are(base)


class CompiledRun:
    """The compiled engine of one run and its hand-overs: :meth:`advance` runs from step k to
    the next hook event (or a chunk's end), doing in Python what the compiled code cannot."""

    def __init__(self, sim):
        self.sim = sim
        tr, ts = sim.trajectory, sim.rec.t[: sim.n_steps]
        rq, rqd, rqdd = tr.sample_many(ts)
        ref = np.ascontiguousarray(np.hstack([rq, rqd, rqdd]))
        rec = sim.rec
        rec.q_ref[:], rec.qd_ref[:], rec.qdd_ref[:] = ref[:, :3], ref[:, 3:6], ref[:, 6:]
        inp = sim.inputs
        self.engine = CompiledEngine(
            sim.plant.compiled_handles(), sim.dt, ref, inp.limits, inp.delay_buf, inp.head, rec
        )
        # Compiling (or loading from numba's cache) is kept out of the wall time: the first
        # run after installing takes a few seconds for it.
        self.live = bool(tr.live)
        law = sim.controller.compiled_law() if sim.controller is not None else None
        self.compile_time = self.engine.compile(law, sim.info["controller"])
        check_law_diagnostics(sim.controller, law, sim.info["controller"])
        # Single steps with a force from outside (an environment's step) go through one
        # packed compiled call when Python has nothing to do before them: no hooks, no live
        # reference, no sensor noise to draw. The pack holds the law as the controller gave
        # it; the law is read again (and packed anew) when the controller's class or
        # attributes changed (Controller.law_generation) and at each chunk boundary.
        self._pack = None
        self._pack_end = 0
        self._pack_law_key: tuple = ()
        # the arm's q, qd and tool point after the last packed step, and the step it is for
        # (what Simulation.step(observe=...) reads instead of asking the plant)
        self.after = np.zeros(9)
        self.after_step = -1

    def _law_key(self) -> tuple:
        c = self.sim.controller
        return (type(c), getattr(c, "law_generation", None)) if c is not None else ()

    def advance(self, k: int, k_target: int, force=None) -> int:
        """From step k up to (at most) ``k_target`` (``force`` (3,): added at every step, as
        ``Simulation.step(force=...)`` asks); returns the next step."""
        sim = self.sim
        if force is not None and k_target == k + 1 and not sim.hooks and not self.live and not sim.inputs.any_noise:
            return self._advance_one(k, force)
        self._pack = None
        return self._advance(k, k_target, force)

    def _advance_one(self, k: int, force) -> int:
        """Step k with ``force`` through the packed call (made at the stretch's first step,
        after that step ran as a chunk of one)."""
        pack = self._pack
        if pack is None or k >= self._pack_end or self._law_key() != self._pack_law_key:
            k_next = self._advance(k, k + 1, force)
            self._make_pack(k_next)
            return k_next
        pack.force[0] = force
        stop, why, status = pack(k, self.sim.dt)
        if why != DONE:
            self._pack = None
        else:
            self.after_step = k + 1
        return self.handle(k, k + 1, None, stop, why, force, status)

    def _make_pack(self, k: int) -> None:
        """The packed step for steps k .. the next chunk boundary (or none: a plug-in law)."""
        sim = self.sim
        self._pack = None
        if k >= sim.n_steps:
            return
        law = sim.controller.compiled_law() if sim.controller is not None else None
        if isinstance(law, PluginLaw) or (sim.controller is not None and law is None):
            return
        key = self._law_key()
        if key and key[1] is None:  # a controller without the count: each step reads its law
            return
        force = np.zeros((1, 3))
        try:
            self._pack = self.engine.packed(law, force, self.after)
        except ValueError:  # an array of another layout: chunks of one, as before
            return
        self._pack_end = min(sim.n_steps, (k // CHUNK + 1) * CHUNK)
        self._pack_law_key = key

    def _advance(self, k: int, k_target: int, force=None) -> int:
        law, k_end, noise = self.prepare(k, k_target)
        rows = None if force is None else np.ascontiguousarray(np.broadcast_to(force, (k_end - k, 3)))
        ks = k
        while ks < k_end:
            with _kernel_errors(law, self.engine.kernel_raised) as raised:
                stop, why, status = self.engine.run(
                    ks,
                    k_end,
                    law,
                    noise[ks - k :] if noise is not None else None,
                    rows[ks - k :] if rows is not None else None,
                )
            if raised:
                self._kernel_raised(law, raised[0], ks, stop, why == KERNEL_RAISED)
            ks = self.handle(k, k_end, noise, stop, why, force, status)
        return k_end

    def _kernel_raised(self, law: PluginLaw, e: BaseException, k0: int, k1: int, at_step: bool) -> None:
        """A plug-in's kernel raised: at step k1 (``at_step``: the loop stopped there, the log
        kept up to it, as the Python step keeps it when ``__call__`` raises), or somewhere in
        steps k0 .. k1-1 (the log kept up to k0: the steps after the exception ran on whatever
        the kernel had written into u)."""
        sim = self.sim
        sim.rec.n = k1 if at_step else k0
        sim.k = sim.rec.n
        homes = [plugin_home(getattr(sim.controller, "wrapped", sim.controller)), plugin_home(law.kernel.py_func)]
        dt = sim.dt
        when = f"at t = {k1 * dt:.4f} s" if at_step else f"in the steps from t = {k0 * dt:.4f} to {k1 * dt:.4f} s"
        raise ControllerError(
            f"controller {sim.info['controller']!r}: its compiled kernel raised {describe_exception(e)}"
            f"{raised_at(e, homes)} {when} (a kernel cannot raise through the compiled engine: return a "
            "non-zero status to hand a step to __call__)"
        ) from e

    def prepare(self, k: int, k_target: int):
        """The hooks at step k, then (the law, the chunk's end, its noise rows or None): the
        chunk runs to the first step at which a hook has something to do."""
        sim = self.sim
        dt, label = sim.dt, sim.info["controller"]
        t = k * dt
        sim.before_step(t)
        if sim.controller is None:  # forces from outside only
            law = None
        elif (law := sim.controller.compiled_law()) is None:
            raise SimulationError(f"controller {label!r} stopped offering a compiled law at t = {t:.4f} s")
        k_end = min(k_target, k + CHUNK, self.next_hook_step(t, k + 1))
        if self.live:  # a reference that changes during the run: sampled now, for this chunk
            self.sample_reference(k, k_end)
        return law, k_end, sim.inputs.noise_rows(k_end - k)

    def next_hook_step(self, t: float, k_min: int) -> int:
        """The first step from ``k_min`` at which one of the hooks has something to do after
        time ``t`` (a large number when none has)."""
        sim = self.sim
        k = NO_EVENT
        for h in sim.hooks:
            tn = h.next_time(t)
            if math.isfinite(tn):
                k = min(k, first_step_at(tn, k_min, sim.dt))
        return k

    def sample_reference(self, k: int, k_end: int) -> None:
        """Steps k .. k_end-1 of a live reference sampled now into the engine's rows and the log."""
        sim = self.sim
        rq, rqd, rqdd = sim.trajectory.sample_many(sim.rec.t[k:k_end])
        ref = self.engine.ref
        ref[k:k_end, :3], ref[k:k_end, 3:6], ref[k:k_end, 6:] = rq, rqd, rqdd
        rec = sim.rec
        rec.q_ref[k:k_end], rec.qd_ref[k:k_end], rec.qdd_ref[k:k_end] = rq, rqd, rqdd

    def handle(self, k: int, k_end: int, noise, stop: int, why: int, force=None, status: int = 0) -> int:
        """What the compiled code of the chunk [k, k_end) (its ``noise`` rows, or None) said
        when it stopped at ``stop`` for ``why`` (and ``status``): DONE; NEED_PYTHON, that step
        in Python; a non-finite force or state, or a step MuJoCo reported unstable, raised as
        the run must. Returns the next step (the chunk goes on, compiled, from there while it
        is below ``k_end``). ``force``: the force from outside of these steps, or None."""
        sim = self.sim
        sim.rec.n = stop
        if why == DONE:
            if k_end >= sim.n_steps and sim.controller is not None:
                sim.controller.after_compiled_run()
            return k_end
        dt, label = sim.dt, sim.info["controller"]
        if why == NEED_PYTHON:  # e.g. an SDRE solve the kernel could not certify
            row = noise[stop - k] if noise is not None else None
            sim.python_step(
                stop, force, noise=InputPipeline.split_row(row, sim.inputs.noisy), ref_row=self.engine.ref[stop]
            )
            if stop + 1 >= sim.n_steps and sim.controller is not None:
                sim.controller.after_compiled_run()
            return stop + 1
        if why == BAD_COMMAND:
            raise ControllerError(
                f"controller {label!r} returned a non-finite force "
                f"{sim.rec.tau_cmd[stop].tolist()} at t = {stop * dt:.4f} s"
            )
        if why == UNSTABLE:  # step `stop` did not complete: the log keeps the steps before it
            sim.k = stop
            substep, w, info = unstable_status(status)
            m = self.engine.model
            raise unstable_error(m, FIRST + w, info, stop * dt + substep * float(m.opt.timestep), stop, substep)
        sim.rec.n = stop + 1
        sim.k = stop + 1
        raise SimulationError(f"plant state became non-finite at t = {t_after(stop, dt):.4f} s")
