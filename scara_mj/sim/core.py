"""The step-wise simulation core: a controller at its own rate on a plant, with hooks,
torque saturation, sensor noise, control delay and a log.

:class:`Simulation` puts the pieces together; each piece lives in its own module and can be
read (and replaced) alone:

- :mod:`.inputs` (:class:`~scara_mj.sim.inputs.InputPipeline`): noise, delay, saturation;
- :mod:`.stepping` (:class:`~scara_mj.sim.stepping.PythonStep`): one control step in Python;
- :mod:`.engine` (:class:`~scara_mj.sim.engine.Stepper`): the compiled engine and its
  hand-overs to Python; :func:`~scara_mj.sim.engine.compiled_engine_blockers` says why it
  cannot run;
- :mod:`.hooks` (:class:`~scara_mj.sim.hooks.Hook`), :mod:`.plants`
  (:class:`~scara_mj.sim.plants.Plant`), :class:`~scara_mj.control.controllers.base.Controller`:
  the extension points, each with its defaults declared.

One step, as dm_control's ``before_step / physics.step / after_step``: :meth:`Simulation.before_step`
(the hooks: grasp, release), then :meth:`Simulation.python_step` (measure, the controller, the
input pipeline, the plant integrates one control period, the log).

Timing: the controller runs every ``1/control_rate`` s with a zero-order hold; the MuJoCo
plant takes ``physics_rate/control_rate`` substeps of its integrator (RK4 by default) in
between; the analytic plant integrates the same interval with ``solve_ivp`` (DOP853,
rtol 1e-11, atol 1e-12). Joint limits act only in the MuJoCo plant (as constraints).

Two engines advance it: the Python step (any controller and plant, and forces supplied
from outside) and the compiled engine of :mod:`scara_mj.sim.engine` (the built-in laws and
plug-in kernels on a plant with MuJoCo handles), which gives the same log several times
faster. ``engine="auto"`` picks the compiled one where it can run; the log's
``meta["engine"]`` says which ran.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .._deprecation import renamed
from .._progress import progress_bar
from ..control.controllers import Reference, make_controller
from ..control.controllers.base import as_controller, controller_label
from ..control.trajectory import Hold, Trajectory, as_trajectory
from ..model.dynamics import AnalyticModel
from ..model.params import ScaraParams
from .choices import ENGINES, check_seed
from .engine import Stepper, check_law_diagnostics, compiled_engine_blockers
from .errors import ControllerError, SimulationError, SimulationInterrupted, SimulationUnstable
from .hooks import as_hook
from .inputs import InputPipeline, vector3
from .log import Recorder, SimLog
from .plants import as_plant, make_plant
from .rates import DEFAULT_CONTROL_RATE, DEFAULT_PHYSICS_RATE, check_rates
from .stepping import PythonStep, describe_exception

__all__ = [
    "Simulation",
    "simulate",
    "ENGINES",
    "compiled_engine_blockers",
    "check_rates",
    "DEFAULT_CONTROL_RATE",
    "DEFAULT_PHYSICS_RATE",
]


class Simulation:
    """One closed-loop run, advanced step by step.

    Parameters
    ----------
    params : ScaraParams
        The plant's parameters (and the controller's model unless ``controller_model``).
    controller : str, Controller, controller object, or None
        A name or a controller (see :func:`scara_mj.control.make_controller`; an object that
        is not a :class:`~scara_mj.control.controllers.base.Controller` is adapted). None:
        every step's force comes from :meth:`step` (``force=``), e.g. a learning agent's.
    trajectory : Trajectory, Segment, or an object with ``sample(t) -> (q, qd, qdd)`` and ``duration``
        The reference. None: hold ``q0``.
    duration : float, optional
        Length of :meth:`run`, s (default: the trajectory's end + 0.5 s). :meth:`step`
        may go on past it.
    plant : :class:`~scara_mj.sim.plants.Plant`, optional
        Default: MuJoCo at ``physics_rate``. An object with the plant methods is adapted.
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
    hooks : :class:`~scara_mj.sim.hooks.Hook` or callables ``hook(t, plant, controller)``
        Run before each control step (e.g. grasp / release). A hook that says when it acts
        (``next_time(t)``) lets the compiled engine run until then.
    keep_qpos_full : bool
        Log every position of the scene each step (``log.qpos_full``, what a video of free
        bodies replays). ``keep_qpos``: its deprecated spelling (until the next release).
    engine : {"auto", "python", "compiled"}
        "compiled" refuses with the reasons when it cannot run; "auto" picks it where it can.
    """

    def __init__(
        self,
        params: ScaraParams,
        controller=None,
        trajectory=None,
        *,
        duration: float | None = None,
        plant=None,
        control_rate: float = DEFAULT_CONTROL_RATE,
        physics_rate: float = DEFAULT_PHYSICS_RATE,
        integrator: str = "RK4",
        q0=None,
        qd0=(0.0, 0.0, 0.0),
        noise_std=(0.0, 0.0, 0.0),
        velocity_noise_std=(0.0, 0.0, 0.0),
        delay_steps: int = 0,
        seed: int = 0,
        controller_model: AnalyticModel | None = None,
        hooks: Sequence[Callable] = (),
        keep_qpos_full: bool = False,
        meta: dict | None = None,
        engine: str = "auto",
        keep_qpos: bool | None = None,
    ):
        if isinstance(controller, str) or inspect.isclass(controller):
            controller = make_controller(controller)  # a name or a class: default settings
        if engine not in ENGINES:
            raise ValueError(f"engine = {engine!r}: choose one of {', '.join(ENGINES)}")
        check_rates(control_rate, physics_rate) if plant is None else check_rates(control_rate, control_rate)
        self.seed = check_seed(seed)
        if trajectory is None:
            if q0 is None:
                raise ValueError("q0: required without a trajectory (the run holds q0)")
            trajectory = Trajectory([Hold(vector3("q0", q0), 0.0, label="hold q0")])
        trajectory = as_trajectory(trajectory)
        if duration is None:
            duration = float(trajectory.duration) + 0.5
        if not (isinstance(duration, (int, float)) and duration > 0 and math.isfinite(duration)):
            raise ValueError(f"duration = {duration!r}: must be > 0 s")
        self.params, self.trajectory = params, trajectory
        self.controller = as_controller(controller) if controller is not None else None
        self.plant = (
            as_plant(plant)
            if plant is not None
            else make_plant("mujoco", params, physics_rate=physics_rate, integrator=integrator)
        )
        self.dt = 1.0 / control_rate
        self.control_rate, self.physics_rate, self.integrator = control_rate, physics_rate, integrator
        self.duration = float(duration)
        self.n_steps = int(round(duration * control_rate))
        self.q_init = vector3("q0", trajectory.sample(0.0)[0] if q0 is None else q0)
        self.qd0 = vector3("qd0", qd0)
        # The plant's input limits: joint forces for MuJoCo, voltages for a motor-driven plant.
        self.inputs = InputPipeline(self.plant.input_limits, noise_std, velocity_noise_std, delay_steps)
        self.noise_std, self.velocity_noise_std = self.inputs.noise_std, self.inputs.velocity_noise_std
        self.delay_steps, self.limits = self.inputs.delay_steps, self.inputs.limits
        self.model = controller_model or AnalyticModel(params)
        if keep_qpos is not None:
            if keep_qpos_full:
                raise ValueError("Simulation: keep_qpos= and keep_qpos_full= both given: give keep_qpos_full= only")
            renamed("Simulation(keep_qpos=...)", "Simulation(keep_qpos_full=...)")
            keep_qpos_full = keep_qpos
        if not isinstance(keep_qpos_full, (bool, np.bool_)):
            raise TypeError(f"keep_qpos_full: True or False, got {type(keep_qpos_full).__name__}")
        self.hooks, self.keep_qpos_full = [as_hook(h) for h in hooks], bool(keep_qpos_full)
        self.engine_requested, self._meta = engine, dict(meta or {})
        self._ready = False
        self._blown: SimulationUnstable | None = None

    # ---- set-up ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Start the run again from the initial state (``seed``: a new noise seed); returns
        the initial (q, qd)."""
        if seed is not None:
            self.seed = check_seed(seed)
        self.inputs.reset(self.seed)
        self.plant.reset(self.q_init, self.qd0)
        c = self.controller
        if c is not None:
            label = controller_label(c)
            try:
                c.reset(self.model, self.dt)
                c.set_goal(self.trajectory.sample(float(self.trajectory.duration) + 1e9)[0])
            except Exception as e:  # noqa: BLE001 - a user's controller: one line, not a traceback
                raise ControllerError(f"controller {label!r} failed in reset: {describe_exception(e, source=c)}") from e
        engine = self.engine_requested
        if engine != "python":
            blockers = compiled_engine_blockers(self.plant, c, self.hooks)
            if blockers and engine == "compiled":
                raise ValueError("engine = 'compiled' cannot run this simulation: " + "; ".join(blockers))
            engine = "python" if blockers else "compiled"
        if engine == "python" and c is not None:
            # the compiled engine checks its law's diagnostics as it starts; the Python step
            # must log the same columns a plug-in's compiled law would
            check_law_diagnostics(c, c.compiled_law(), controller_label(c))
        self.engine = engine
        self.k = 0
        self.rec = Recorder(self.n_steps, self.dt, self.keep_qpos_full, len(self.plant.qpos_full()))
        self.events: list[dict] = []
        self.wall_time = 0.0
        self.info = self._run_info()
        self._step = PythonStep(c, self.info["controller"], self.plant, self.inputs, self.rec, self.trajectory, self.dt)
        self._stepper: Stepper | None = None
        self._observed_at = -1  # the step the stepper's observation is of
        if engine == "compiled":
            # Compiling (or loading from numba's cache) is kept out of the wall time.
            self._stepper = Stepper(1, shared_model=False)
            self.info["compile_time"] = self._stepper.set(0, self)
            check_law_diagnostics(c, c.compiled_law() if c is not None else None, self.info["controller"])
        self._ready = True
        self._blown = None
        return self.plant.state()

    def _run_info(self) -> dict:
        info = dict(self._meta)
        kind = self.plant.kind
        info.update(
            controller=controller_label(self.controller) if self.controller is not None else "external",
            plant=kind,
            control_rate=self.control_rate,
            physics_rate=self.physics_rate,
            integrator=self.integrator if kind == "mujoco" else "DOP853",
            delay_steps=self.delay_steps,
            seed=self.seed,
            params=self.params.name,
            duration=self.duration,
            params_values=self.params.to_dict(),
            engine=self.engine,
        )
        if self.model.params != self.params:  # the controller's model is not the plant
            info.update(model_params=self.model.params.name, model_params_values=self.model.params.to_dict())
        # Where the plan ends: the final error is measured against this, not against the
        # reference at the last step (which is still moving when a run stops before the end).
        end = float(self.trajectory.duration)
        info.update(plan_duration=end, q_end=np.asarray(self.trajectory.sample(end)[0], float).tolist())
        return info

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
    def step(self, n: int = 1, *, force=None, observe=None) -> int:
        """Advance ``n`` control periods; returns the index of the next step.

        ``force`` (3,) is added to the controller's force at each of these steps (with no
        controller it is the force): forces supplied from outside, e.g. an agent's action
        or a residual on a built-in controller. ``observe``: a float64 array (9,) or None;
        it receives the arm's true q (3), qd (3) and tool point (3, m) after the steps (what
        ``plant.state()`` and ``plant.tool()`` give then, to the bit; the compiled engine's
        single steps compute them in the same call).
        Errors raise :class:`SimulationError` with ``.log`` (the run up to the failure); a
        run that blew up (:class:`~scara_mj.sim.errors.SimulationUnstable`: MuJoCo reset its
        data) raises that error again at every step until :meth:`reset`.
        The compiled engine takes these steps too (a force is added to its law's)."""
        if (type(n) is not int and (isinstance(n, bool) or not isinstance(n, np.integer))) or n < 0:
            raise ValueError(f"n = {n!r}: must be an integer >= 0")
        if not self._ready:
            self.reset()
        if self._blown is not None:  # nothing to go on from but MuJoCo's reset state
            raise self._blown
        if force is not None:
            if type(force) is np.ndarray and force.dtype == np.float64 and force.shape == (3,):
                f = force.tolist()  # (a sum of Python floats: cheaper than numpy's on 3 numbers)
                if not math.isfinite(f[0] + f[1] + f[2]):
                    force = vector3("force", force)  # raises, naming the field
            else:
                force = vector3("force", force)
        elif self.controller is None:
            raise ValueError("force: required at every step of a simulation without a controller")
        if observe is not None and not (
            type(observe) is np.ndarray and observe.dtype == np.float64 and observe.shape == (9,)
        ):
            raise ValueError(f"observe: expected a float64 array of shape (9,), got {observe!r}")
        k0 = self.k
        self._guarded(self._advance, k0 + int(n), force)
        if observe is not None:
            # the compiled step's read-out when it took this call's last step (else the plant)
            if self._stepper is not None and self._observed_at == self.k != k0:
                observe[:] = self._stepper.obs[0]
            else:
                self.observe_into(observe)
        return self.k

    def observe_into(self, out: np.ndarray) -> None:
        """The arm's true q (3), qd (3) and tool point (3, m) now into ``out`` (9,), asked of
        the plant (``plant.state()``, ``plant.tool_into``)."""
        plant = self.plant
        out[0:3], out[3:6] = plant.state()
        plant.tool_into(out[6:9])

    def run(self, progress: bool = False) -> SimLog:
        """Reset, simulate ``duration`` and return the log."""
        self.reset()
        bar = (
            progress_bar(self.n_steps, unit="step", desc=f"simulate ({self.info['controller']})") if progress else None
        )
        try:
            self._guarded(self._advance, self.n_steps, None, bar)
        finally:
            if bar is not None:
                bar.close()
        return self.log

    def before_step(self, t: float) -> None:
        """The hooks at time ``t`` (what the world does before the control step); their
        events go into the log."""
        for hook in self.hooks:
            ev = hook(t, self.plant, self.controller)
            if ev:
                self.events.extend(ev if isinstance(ev, list) else [ev])

    def python_step(self, k: int, force=None, noise=None, ref_row=None) -> None:
        """Control step k in Python (the hooks have run): measure, command, apply, log."""
        self._step(k, force, noise, ref_row)

    def _advance(self, k_target: int, force, bar=None) -> None:
        st = self._stepper
        if st is not None and force is not None:
            st.force[0] = force
        while self.k < k_target:
            k0 = self.k
            if st is not None and self.k < self.n_steps:
                st.advance_one(0, min(k_target, self.n_steps), force is not None)  # one stretch
                self._observed_at = self.k
            else:
                self.before_step(self.k * self.dt)
                self.python_step(self.k, force)
                self.k += 1
            if bar is not None:
                bar.update(self.k - k0)

    # ---- what the compiled engine asks of the run ----------------------------------------------
    def reference_rows(self) -> np.ndarray:
        """(n_steps, 9) float64: the reference q, qd, qdd (3 each) at every control step,
        sampled now and written into the log's reference columns (what the compiled engine
        reads; the Python step samples its own)."""
        rq, rqd, rqdd = self.trajectory.sample_many(self.rec.t[: self.n_steps])
        ref = np.ascontiguousarray(np.hstack([rq, rqd, rqdd]))
        rec: Any = self.rec  # (its reference arrays are set by name)
        rec.q_ref[:], rec.qd_ref[:], rec.qdd_ref[:] = ref[:, :3], ref[:, 3:6], ref[:, 6:]
        return ref

    def sample_reference_rows(self, k: int, k_end: int, ref: np.ndarray) -> None:
        """Steps k .. k_end-1 of a live reference sampled now into the rows ``ref``
        (n_steps, 9) and the log."""
        rq, rqd, rqdd = self.trajectory.sample_many(self.rec.t[k:k_end])
        ref[k:k_end, :3], ref[k:k_end, 3:6], ref[k:k_end, 6:] = rq, rqd, rqdd
        rec: Any = self.rec
        rec.q_ref[k:k_end], rec.qd_ref[k:k_end], rec.qdd_ref[k:k_end] = rq, rqd, rqdd

    def record_progress(self, k: int) -> None:
        """The compiled engine took the steps up to k: the next step is k and the log holds k
        rows."""
        self.k = int(k)
        self.rec.n = int(k)

    def add_wall_time(self, seconds: float) -> None:
        """Add ``seconds`` to the run's wall time (a batch's shared call, shared out)."""
        self.wall_time += float(seconds)

    def attach_partial_log(self, e: SimulationError) -> SimulationError:
        """``e`` with the run so far as its ``.log`` (``meta["failed"]`` its message); a
        blow-up is kept, for :meth:`step` to raise again."""
        self.k = max(self.k, self.rec.n)
        info = self._final_info()
        info["failed"] = str(e)
        e.log = self.rec.finish(info, self.events)
        if isinstance(e, SimulationUnstable):
            self._blown = e
        return e

    def _guarded(self, advance, *args) -> None:
        t0 = time.perf_counter()
        try:
            advance(*args)
        except SimulationError as e:
            self.wall_time += time.perf_counter() - t0
            self.attach_partial_log(e)
            raise
        except KeyboardInterrupt:
            # Keep what the run has: the caller saves the partial log.
            self.wall_time += time.perf_counter() - t0
            msg = f"interrupted at t = {self.rec.n * self.dt:.4f} s"
            info = self._final_info()
            info["failed"] = msg
            raise SimulationInterrupted(msg, self.rec.finish(info, self.events)) from None
        self.wall_time += time.perf_counter() - t0


def simulate(params: ScaraParams, controller, trajectory, *, progress: bool = False, **options) -> SimLog:
    """Run ``controller`` on the plant along ``trajectory`` and return the log: a
    :class:`Simulation` with ``options`` (any of its keywords: ``duration``, ``plant``,
    ``control_rate``, ``q0``, ``noise_std``, ``seed``, ``engine``, ...), run once.

    Raises
    ------
    ControllerError / SimulationError
        With ``.log`` holding the run up to the failure.
    """
    return Simulation(params, controller, trajectory, **options).run(progress=progress)
