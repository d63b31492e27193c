"""The step-wise simulation core: a controller at its own rate on a plant, with hooks,
torque saturation, sensor noise, control delay and a log.

:class:`Simulation` owns all of it: ``reset(seed=...)``, ``step(n)`` (n control periods),
``state`` and ``log`` (the run so far), ``run()``. :func:`simulate` is a short wrapper.

Timing: the controller runs every ``1/control_rate`` s with a zero-order hold; the MuJoCo
plant takes ``physics_rate/control_rate`` substeps of its integrator (RK4 by default) in
between; the analytic plant integrates the same interval with ``solve_ivp`` (DOP853,
rtol 1e-11, atol 1e-12). Joint limits act only in the MuJoCo plant (as constraints).

Step k (t = k dt): the hooks run (grasp / release); the state is measured (plus noise:
q first, then qd, drawn from the run's generator); the controller's force (plus any force
given to :meth:`Simulation.step`) is checked, delayed by ``delay_steps``, saturated at the
plant's input limits, logged and applied for one control period. The tool position logged
at a step is MuJoCo's tool site at that step's state.

Two engines advance it: the Python step (any controller and plant, and forces supplied
from outside) and the compiled engine of :mod:`scara_mj.sim.compiled` (the built-in laws on
the MuJoCo plant), which gives the same log several times faster. ``engine="auto"`` picks
the compiled one where it can run; the log's ``meta["engine"]`` says which ran.
"""

from __future__ import annotations

import math
import time
from typing import Callable, Sequence

import numpy as np

from .._progress import progress_bar
from ..control.controllers import Reference, make_controller
from ..control.controllers.base import controller_label
from ..control.trajectory import Hold, Trajectory
from ..model.dynamics import AnalyticModel
from ..model.params import ScaraParams
from .compiled import AVAILABLE as COMPILED_AVAILABLE
from .compiled import BAD_COMMAND, DONE, NEED_PYTHON, CompiledEngine, unavailable_reason
from .errors import ControllerError, SimulationError, SimulationInterrupted
from .log import Recorder, SimLog
from .plants import MujocoPlant, make_plant

__all__ = ["Simulation", "simulate", "ENGINES", "compiled_engine_blockers", "check_rates"]

ENGINES = ("auto", "python", "compiled")
_CHUNK = 4096      # compiled steps between returns to Python (Ctrl-C, progress bar)


def check_rates(control_rate: float, physics_rate: float, where: str = "") -> int:
    """Substeps per control step; ``ValueError`` unless ``physics_rate`` is a positive
    integer multiple of ``control_rate`` (both in Hz). The one place this is checked."""
    if not (isinstance(control_rate, (int, float)) and control_rate > 0 and math.isfinite(control_rate)):
        raise ValueError(f"{where}control_rate = {control_rate!r}: must be > 0 Hz")
    ratio = physics_rate / control_rate
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f"{where}physics_rate = {physics_rate} Hz must be an integer multiple of "
                         f"control_rate = {control_rate} Hz")
    return int(round(ratio))


def _first_step_at(tn: float, k_min: int, dt: float) -> int:
    """The first step k >= k_min with k dt >= tn - 1e-12: the test a hook makes (the Python
    step calls hooks every step; the compiled engine must stop at the same step)."""
    k = max(k_min, math.ceil((tn - 1e-12) / dt))
    while k > k_min and (k - 1) * dt >= tn - 1e-12:
        k -= 1
    while k * dt < tn - 1e-12:
        k += 1
    return k


def compiled_engine_blockers(plant, controller, hooks, observe=None) -> list[str]:
    """Why ``engine="compiled"`` cannot run this set-up (empty: it can)."""
    why = []
    if not COMPILED_AVAILABLE:
        why.append(f"the compiled loop is unavailable ({unavailable_reason()})")
    if type(plant) is not MujocoPlant:
        why.append(f"plant {type(plant).__name__}: only MujocoPlant (a motor or analytic plant runs in Python)")
    if controller is None:
        why.append("no controller (forces come from outside, one step at a time)")
    elif observe is not None:
        why.append("the controller observes extra sensors")
    if controller is not None:
        law = getattr(controller, "compiled_law", None)
        if law is None or law() is None:
            why.append(f"controller {controller_label(controller)!r} offers no compiled law "
                       "(built-ins: pd, computed_torque, lqr, sdre with the coupled structure and solver fast)")
    for h in hooks:
        if not callable(getattr(h, "next_time", None)):
            why.append(f"hook {h!r} has no next_time(t) (it would have to run every step)")
    return why


def _what(e: BaseException, plain: bool = False) -> str:
    """An exception in one line (its type named unless ``plain``)."""
    msg = " ".join(str(e).split())
    return msg if plain and msg else f"{type(e).__name__}: {msg}" if msg else type(e).__name__


def _vector3(name: str, value, *, nonneg: bool = False) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: expected 3 numbers") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} = {value!r}: expected 3 finite numbers")
    if nonneg and np.any(v < 0):
        raise ValueError(f"{name} = {value!r}: must be >= 0")
    return v


class Simulation:
    """One closed-loop run, advanced step by step.

    Parameters
    ----------
    params : ScaraParams
        The plant's parameters (and the controller's model unless ``controller_model``).
    controller : str, controller object, or None
        See :func:`scara_mj.control.make_controller`. None: every step's force comes from
        :meth:`step` (``force=``), e.g. a learning agent's.
    trajectory : object with ``sample(t) -> (q, qd, qdd)`` and ``duration``, or None
        The reference. None: hold ``q0``.
    duration : float, optional
        Length of :meth:`run`, s (default: the trajectory's end + 0.5 s). :meth:`step`
        may go on past it.
    plant : a :class:`~scara_mj.sim.plants.Plant`, optional (default: MuJoCo at ``physics_rate``)
    control_rate, physics_rate : float
        Hz. ``physics_rate`` must be an integer multiple of ``control_rate``.
    q0, qd0 : (3,)
        Initial joint state (``q0`` default: the trajectory at t = 0; required without one).
    noise_std, velocity_noise_std : (3,)
        Standard deviation of Gaussian noise on the measured q and qd.
    delay_steps : int
        The force computed at step k is applied at step k + delay_steps.
    seed : int
        Seed of the noise generator (deterministic for a given seed; both engines draw the
        same numbers in the same order). ``reset(seed=...)`` replaces it.
    hooks : callables ``hook(t, plant, controller)`` run before each control step (e.g.
        grasp / release). A hook with ``next_time(t)`` (the earliest time >= t it has
        something to do) lets the compiled engine run until then.
    engine : {"auto", "python", "compiled"}
        "compiled" refuses with the reasons when it cannot run; "auto" picks it where it can.
    """

    def __init__(self, params: ScaraParams, controller=None, trajectory=None, *, duration: float | None = None,
                 plant=None, control_rate: float = 1000.0, physics_rate: float = 2000.0,
                 integrator: str = "RK4", q0=None, qd0=(0.0, 0.0, 0.0), noise_std=(0.0, 0.0, 0.0),
                 velocity_noise_std=(0.0, 0.0, 0.0), delay_steps: int = 0, seed: int = 0,
                 controller_model: AnalyticModel | None = None, hooks: Sequence[Callable] = (),
                 keep_qpos: bool = False, meta: dict | None = None, engine: str = "auto"):
        if isinstance(controller, str):
            controller = make_controller(controller)
        if engine not in ENGINES:
            raise ValueError(f"engine = {engine!r}: choose one of {', '.join(ENGINES)}")
        check_rates(control_rate, physics_rate) if plant is None else check_rates(control_rate, control_rate)
        if isinstance(delay_steps, bool) or delay_steps < 0 or int(delay_steps) != delay_steps:
            raise ValueError(f"delay_steps = {delay_steps!r}: must be an integer >= 0")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed = {seed!r}: must be an integer >= 0")
        self.noise_std = _vector3("noise_std", noise_std, nonneg=True)
        self.velocity_noise_std = _vector3("velocity_noise_std", velocity_noise_std, nonneg=True)
        if trajectory is None:
            if q0 is None:
                raise ValueError("q0: required without a trajectory (the run holds q0)")
            trajectory = Trajectory([Hold(_vector3("q0", q0), 0.0, label="hold q0")])
        if duration is None:
            duration = float(trajectory.duration) + 0.5
        if not (isinstance(duration, (int, float)) and duration > 0 and math.isfinite(duration)):
            raise ValueError(f"duration = {duration!r}: must be > 0 s")
        self.params, self.controller, self.trajectory = params, controller, trajectory
        self.plant = plant if plant is not None else make_plant("mujoco", params, physics_rate=physics_rate,
                                                                integrator=integrator)
        self.dt = 1.0 / control_rate
        self.control_rate, self.physics_rate, self.integrator = control_rate, physics_rate, integrator
        self.duration = float(duration)
        self.n_steps = int(round(duration * control_rate))
        self.q_init = _vector3("q0", trajectory.sample(0.0)[0] if q0 is None else q0)
        self.qd0 = _vector3("qd0", qd0)
        self.delay_steps, self.seed = int(delay_steps), seed
        self.model = controller_model or AnalyticModel(params)
        self.hooks, self.keep_qpos = list(hooks), keep_qpos
        self.engine_requested, self._meta = engine, dict(meta or {})
        # The plant's input limits: joint forces for MuJoCo, voltages for a motor-driven plant.
        self.limits = np.asarray(getattr(self.plant, "input_limits", params.force_limits), float)
        self._lim = tuple(float(x) for x in self.limits)
        self._tool_into = getattr(self.plant, "tool_into", None)
        # A plant may say cheaply whether its state is finite (MuJoCo: qpos read in place).
        self._state_finite = getattr(self.plant, "state_is_finite", None) or (
            lambda: math.isfinite(float(self.plant.state()[0].sum())))
        self._ready = False

    # ---- set-up ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Start the run again from the initial state (``seed``: a new noise seed); returns
        the initial (q, qd)."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed = {seed!r}: must be an integer >= 0")
            self.seed = seed
        self.rng = np.random.default_rng(self.seed)
        self.plant.reset(self.q_init, self.qd0)
        c = self.controller
        if c is not None:
            label = controller_label(c)
            try:
                c.reset(self.model, self.dt)
                if hasattr(c, "set_goal"):
                    c.set_goal(self.trajectory.sample(float(self.trajectory.duration) + 1e9)[0])
            except Exception as e:  # noqa: BLE001 - a user's controller: one line, not a traceback
                raise ControllerError(f"controller {label!r} failed in reset: {_what(e)}") from e
        # Extra sensors (motor currents) reach controllers that ask for them.
        self._observe = getattr(c, "observe", None) if hasattr(self.plant, "sensors") else None
        engine = self.engine_requested
        if engine != "python":
            blockers = compiled_engine_blockers(self.plant, c, self.hooks, self._observe)
            if blockers and engine == "compiled":
                raise ValueError("engine = 'compiled' cannot run this simulation: " + "; ".join(blockers))
            engine = "python" if blockers else "compiled"
        self.engine = engine
        self.k = 0
        self.rec = Recorder(self.n_steps, self.dt, self.keep_qpos, len(self.plant.full_qpos()))
        self.delay_buf = np.zeros((self.delay_steps, 3))     # ring buffer of commands, oldest at head
        self.head = np.zeros(1, dtype=np.int64)
        self.events: list[dict] = []
        self.wall_time = 0.0
        self.info = self._run_info()
        self._has_diag = c is not None and hasattr(c, "diagnostics")
        self._noisy = (bool(np.any(self.noise_std)), bool(np.any(self.velocity_noise_std)))
        self._compiled = None
        if engine == "compiled":
            self._compiled = self._make_compiled_engine()
        self._ready = True
        return self.plant.state()

    def _run_info(self) -> dict:
        info = dict(self._meta)
        kind = getattr(self.plant, "kind", type(self.plant).__name__)
        info.update(controller=controller_label(self.controller) if self.controller is not None else "external",
                    plant=kind, control_rate=self.control_rate, physics_rate=self.physics_rate,
                    integrator=self.integrator if kind == "mujoco" else "DOP853",
                    delay_steps=self.delay_steps, seed=self.seed, params=self.params.name, duration=self.duration,
                    params_values=self.params.to_dict(), engine=self.engine)
        # Where the plan ends: the final error is measured against this, not against the
        # reference at the last step (which is still moving when a run stops before the end).
        end = float(self.trajectory.duration)
        info.update(plan_duration=end, q_end=np.asarray(self.trajectory.sample(end)[0], float).tolist())
        return info

    def _make_compiled_engine(self):
        ts = self.rec.t[:self.n_steps]
        tr = self.trajectory
        if hasattr(tr, "sample_many"):
            rq, rqd, rqdd = tr.sample_many(ts)
        else:
            rows = [tr.sample(float(t)) for t in ts]
            rq, rqd, rqdd = (np.array(x, float) for x in zip(*rows))
        ref = np.ascontiguousarray(np.hstack([rq, rqd, rqdd]))
        self.rec.q_ref[:], self.rec.qd_ref[:], self.rec.qdd_ref[:] = ref[:, :3], ref[:, 3:6], ref[:, 6:]
        eng = CompiledEngine(self.plant, self.dt, ref, self.limits, self.delay_buf, self.head, self.rec)
        # Compiling (or loading from numba's cache) is kept out of the wall time: the first
        # run after installing takes a few seconds for it.
        self.info["compile_time"] = eng.compile(self.controller.compiled_law())
        return eng

    # ---- what a user reads ----------------------------------------------------------------
    @property
    def time(self) -> float:
        """Time of the next control step, s."""
        return self.k * self.dt

    @property
    def done(self) -> bool:
        """True once :meth:`run`'s duration has been simulated."""
        return self.k >= self.n_steps

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The plant's true joint state (q, qd) now (no noise)."""
        return self.plant.state()

    def reference(self, t: float | None = None) -> Reference:
        """The reference at ``t`` (default: now)."""
        q, qd, qdd = self.trajectory.sample(self.time if t is None else float(t))
        return Reference(np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float))

    @property
    def log(self) -> SimLog:
        """The log of the steps taken so far (a copy)."""
        return self.rec.finish(self._final_info(), self.events)

    def _final_info(self) -> dict:
        info = dict(self.info)
        info["wall_time"] = self.wall_time
        if self.k and self.wall_time > 0:
            info["real_time_factor"] = self.k * self.dt / self.wall_time
        elif self.k:
            info["real_time_factor"] = math.inf
        return info

    # ---- advancing ------------------------------------------------------------------------
    def step(self, n: int = 1, *, force=None) -> int:
        """Advance ``n`` control periods; returns the index of the next step.

        ``force`` (3,) is added to the controller's force at each of these steps (with no
        controller it is the force): forces supplied from outside, e.g. an agent's action
        or a residual on a built-in controller. Steps with a force run in the Python step.
        Errors raise :class:`SimulationError` with ``.log`` (the run up to the failure)."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"n = {n!r}: must be an integer >= 0")
        if not self._ready:
            self.reset()
        if force is not None:
            if not (type(force) is np.ndarray and force.dtype == np.float64 and force.shape == (3,)
                    and math.isfinite(float(force.sum()))):
                force = _vector3("force", force)
        elif self.controller is None:
            raise ValueError("force: required at every step of a simulation without a controller")
        self._guarded(self._advance, self.k + int(n), force)
        return self.k

    def run(self, progress: bool = False) -> SimLog:
        """Reset, simulate ``duration`` and return the log."""
        self.reset()
        bar = None
        if progress:
            bar = progress_bar(self.n_steps, unit="step", desc=f"simulate ({self.info['controller']})")
        try:
            self._guarded(self._advance, self.n_steps, None, bar)
        finally:
            if bar is not None:
                bar.close()
        return self.log

    def _guarded(self, advance, *args) -> None:
        t0 = time.perf_counter()
        try:
            advance(*args)
        except SimulationError as e:
            self.wall_time += time.perf_counter() - t0
            info = self._final_info()
            info["failed"] = str(e)
            e.log = self.rec.finish(info, self.events)
            raise
        except KeyboardInterrupt:
            # Keep what the run has: the caller saves the partial log.
            self.wall_time += time.perf_counter() - t0
            msg = f"interrupted at t = {self.k * self.dt:.4f} s"
            info = self._final_info()
            info["failed"] = msg
            raise SimulationInterrupted(msg, self.rec.finish(info, self.events)) from None
        self.wall_time += time.perf_counter() - t0

    def _advance(self, k_target: int, force, bar=None) -> None:
        while self.k < k_target:
            use_compiled = self._compiled is not None and force is None and self.k < self.n_steps
            k0 = self.k
            if use_compiled:
                self._advance_compiled(min(k_target, self.n_steps))
            else:
                self._run_hooks(self.k * self.dt)
                self._python_step(self.k, *self._draw_noise_row(), force)
                self.k += 1
            if bar is not None:
                bar.update(self.k - k0)

    def _run_hooks(self, t: float) -> None:
        for hook in self.hooks:
            ev = hook(t, self.plant, self.controller)
            if ev:
                self.events.extend(ev if isinstance(ev, list) else [ev])

    def _draw_noise_row(self):
        nq, nqd = self._noisy
        return (self.rng.normal(0.0, self.noise_std) if nq else None,
                self.rng.normal(0.0, self.velocity_noise_std) if nqd else None)

    def _draw_noise_rows(self, m: int):
        """(m, 6) noise rows in the order the Python step draws them (q, then qd, per step)."""
        nq, nqd = self._noisy
        if not (nq or nqd):
            return None
        if nq and nqd:
            return self.rng.normal(0.0, np.concatenate([self.noise_std, self.velocity_noise_std]), size=(m, 6))
        z = np.zeros((m, 6))
        if nq:
            z[:, :3] = self.rng.normal(0.0, self.noise_std, size=(m, 3))
        else:
            z[:, 3:] = self.rng.normal(0.0, self.velocity_noise_std, size=(m, 3))
        return z

    # ---- the Python step --------------------------------------------------------------------
    def _command(self, t: float, qm, qdm, ref: Reference, force) -> np.ndarray:
        """The force asked for at this step: controller (checked) plus ``force``."""
        c = self.controller
        if c is None:
            return force.copy()
        label = self.info["controller"]
        if self._observe is not None:
            self._observe(self.plant.sensors())
        try:
            out = c(t, qm, qdm, ref)
        except (ValueError, np.linalg.LinAlgError, ArithmeticError) as e:
            raise ControllerError(f"controller {label!r} failed at t = {t:.4f} s: {_what(e, plain=True)}") from e
        except Exception as e:  # noqa: BLE001 - a user's controller: one line, the log kept
            raise ControllerError(f"controller {label!r} failed at t = {t:.4f} s: {_what(e)}") from e
        if type(out) is np.ndarray and out.dtype == np.float64:
            tau = out
        else:
            if out is None:
                raise ControllerError(f"controller {label!r} returned None at t = {t:.4f} s; expected 3 forces")
            try:
                tau = np.asarray(out, dtype=float)
            except (TypeError, ValueError):
                raise ControllerError(f"controller {label!r} returned {out!r} at t = {t:.4f} s; "
                                      "expected 3 numbers") from None
        if tau.shape != (3,):
            raise ControllerError(f"controller {label!r} returned shape {tau.shape} at t = {t:.4f} s; expected (3,)")
        if not math.isfinite(float(tau.sum())):   # NaN or +-inf anywhere
            raise ControllerError(f"controller {label!r} returned a non-finite force {tau.tolist()} at t = {t:.4f} s")
        return tau + force if force is not None else tau

    def _python_step(self, k: int, nz_q, nz_qd, force=None, ref_row=None) -> None:
        """Control step k in Python (hooks already run); noise given (or None)."""
        t = k * self.dt
        q, qd = self.plant.state()
        qm = q + nz_q if nz_q is not None else q
        qdm = qd + nz_qd if nz_qd is not None else qd
        if ref_row is None:
            rq, rqd, rqdd = self.trajectory.sample(t)
            arr = np.ndarray
            ref = Reference(rq if type(rq) is arr else np.asarray(rq, float), rqd if type(rqd) is arr else
                            np.asarray(rqd, float), rqdd if type(rqdd) is arr else np.asarray(rqdd, float))
        else:
            ref = Reference(ref_row[:3], ref_row[3:6], ref_row[6:])
        tau_cmd = self._command(t, qm, qdm, ref, force)
        self._apply(k, q, qd, ref, tau_cmd)

    def _apply(self, k: int, q, qd, ref: Reference, tau_cmd: np.ndarray) -> None:
        """Delay, saturate, log and step the plant one control period."""
        if self.delay_steps:
            h = int(self.head[0])
            applied = self.delay_buf[h].copy()
            self.delay_buf[h] = tau_cmd
            self.head[0] = (h + 1) % self.delay_steps
        else:
            applied = tau_cmd
        L0, L1, L2 = self._lim
        # Saturation on plain floats (three entries: cheaper than numpy's small-array ops).
        c0, c1, c2 = applied.tolist()
        tau = np.array([min(max(c0, -L0), L0), min(max(c1, -L1), L1), min(max(c2, -L2), L2)])
        a0, a1, a2 = tau_cmd.tolist()
        rec = self.rec
        if k >= len(rec.t):
            rec.grow(max(2 * len(rec.t), k + 1))
        rec.q[k], rec.qd[k] = q, qd
        rec.q_ref[k], rec.qd_ref[k], rec.qdd_ref[k] = ref.q, ref.qd, ref.qdd
        rec.tau_cmd[k], rec.tau[k] = tau_cmd, tau
        if self._tool_into is not None:
            self._tool_into(rec.tool[k])
        else:
            rec.tool[k] = self.plant.tool()
        rec.saturated[k] = abs(a0) > L0 or abs(a1) > L1 or abs(a2) > L2
        if rec.qpos is not None:
            rec.qpos[k] = self.plant.full_qpos()
        if self._has_diag:
            for name, v in (self.controller.diagnostics() or {}).items():
                rec.diag_column(name)[k] = float(v)
        rec.n = k + 1
        self.plant.step(tau, self.dt)
        if not self._state_finite():
            raise SimulationError(f"plant state became non-finite at t = {t_after(k, self.dt):.4f} s")

    # ---- the compiled engine ------------------------------------------------------------------
    def _advance_compiled(self, k_target: int) -> None:
        """From step k up to (at most) ``k_target``: to the next hook event or chunk end."""
        k, dt = self.k, self.dt
        t = k * dt
        self._run_hooks(t)
        label = self.info["controller"]
        law = self.controller.compiled_law()
        if law is None:
            raise SimulationError(f"controller {label!r} stopped offering a compiled law at t = {t:.4f} s")
        # Run until the first step at which a hook has something to do.
        k_end = min(k_target, k + _CHUNK)
        for h in self.hooks:
            tn = h.next_time(t)
            if math.isfinite(tn):
                k_end = min(k_end, _first_step_at(tn, k + 1, dt))
        noise = self._draw_noise_rows(k_end - k)
        ks = k
        while ks < k_end:
            stop, why, _ = self._compiled.run(ks, k_end, law, noise[ks - k:] if noise is not None else None)
            self.rec.n = stop
            self.k = stop
            if why == DONE:
                break
            if why == NEED_PYTHON:    # e.g. an SDRE solve the kernel could not certify
                nz = noise[stop - k] if noise is not None else None
                nq, nqd = self._noisy
                self._python_step(stop, nz[:3].copy() if nq else None, nz[3:].copy() if nqd else None,
                                  ref_row=self._compiled.ref[stop])
                ks = stop + 1
                self.k = ks
            elif why == BAD_COMMAND:
                raise ControllerError(f"controller {label!r} returned a non-finite force "
                                      f"{self.rec.tau_cmd[stop].tolist()} at t = {stop * dt:.4f} s")
            else:
                self.rec.n = stop + 1
                self.k = stop + 1
                raise SimulationError(f"plant state became non-finite at t = {t_after(stop, dt):.4f} s")
        self.k = k_end
        if self.k >= self.n_steps and hasattr(self.controller, "after_compiled_run"):
            self.controller.after_compiled_run()


def t_after(k: int, dt: float) -> float:
    """The time at the end of control step k."""
    return k * dt + dt


def simulate(params: ScaraParams, controller, trajectory, *, duration: float | None = None, plant=None,
             control_rate: float = 1000.0, physics_rate: float = 2000.0, integrator: str = "RK4", q0=None,
             qd0=(0.0, 0.0, 0.0), noise_std=(0.0, 0.0, 0.0), velocity_noise_std=(0.0, 0.0, 0.0),
             delay_steps: int = 0, seed: int = 0, controller_model: AnalyticModel | None = None,
             hooks: Sequence[Callable] = (), progress: bool = False, keep_qpos: bool = False,
             meta: dict | None = None, engine: str = "auto") -> SimLog:
    """Run ``controller`` on ``plant`` along ``trajectory`` and return the log: a
    :class:`Simulation` with these arguments, run once (see there for each).

    Raises
    ------
    ControllerError / SimulationError
        With ``.log`` holding the run up to the failure.
    """
    sim = Simulation(params, controller, trajectory, duration=duration, plant=plant, control_rate=control_rate,
                     physics_rate=physics_rate, integrator=integrator, q0=q0, qd0=qd0, noise_std=noise_std,
                     velocity_noise_std=velocity_noise_std, delay_steps=delay_steps, seed=seed,
                     controller_model=controller_model, hooks=hooks, keep_qpos=keep_qpos, meta=meta, engine=engine)
    return sim.run(progress=progress)
