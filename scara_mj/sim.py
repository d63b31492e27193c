"""Closed-loop simulation: a controller at its own rate on a plant (MuJoCo or the analytic
model), with torque saturation, optional sensor noise and control delay, and a log.

Timing: the controller runs every ``1/control_rate`` s with a zero-order hold; the MuJoCo
plant takes ``physics_rate/control_rate`` substeps of its integrator (RK4 by default) in
between; the analytic plant integrates the same interval with ``solve_ivp`` (DOP853,
rtol 1e-11, atol 1e-12). Joint limits act only in the MuJoCo plant (as constraints).

Two loops run this (``engine``): the Python loop, which takes any controller and plant, and
the compiled loop of :mod:`scara_mj.fastloop` (built-in controller laws on the MuJoCo
plant), which gives the same log several times faster. The log rows are written into
preallocated arrays either way; the tool position logged at a step is MuJoCo's tool site
at that step's state (``mj_kinematics`` first: the ``site_xpos`` a step leaves behind is
that of the state before its integration).
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .atomic import atomic_write_bytes
from .controllers.base import Reference, make_controller
from .dynamics import AnalyticModel, forward_dynamics
from .kinematics import tool_position
from .params import ScaraParams

__all__ = ["MujocoPlant", "AnalyticPlant", "SimLog", "SimulationError", "ControllerError", "SimulationInterrupted",
           "simulate", "compute_metrics", "atomic_write_bytes", "ENGINES", "compiled_engine_blockers"]


class SimulationError(RuntimeError):
    """A run that stopped early; ``.log`` holds everything up to the failure."""

    def __init__(self, msg: str, log: "SimLog | None" = None):
        super().__init__(msg)
        self.log = log


class SimulationInterrupted(SimulationError):
    """Ctrl-C during a run; ``.log`` holds the steps done."""


class ControllerError(SimulationError):
    """The controller returned a wrong shape, NaN or inf."""


# --------------------------------------------------------------------------------------
# Plants
# --------------------------------------------------------------------------------------
class MujocoPlant:
    """The arm in MuJoCo. ``q = qpos[:3]`` (the arm joints come first in the MJCF).

    Parameters
    ----------
    params : ScaraParams
    physics_rate : float
        Physics steps per second (timestep = 1 / physics_rate).
    integrator : str
        MuJoCo integrator ("RK4", "implicitfast", "implicit", "Euler").
    model : mujoco.MjModel, optional
        A prebuilt model (e.g. a pick-and-place scene); otherwise built from ``params``.
    """

    kind = "mujoco"

    def __init__(self, params: ScaraParams, physics_rate: float = 2000.0, integrator: str = "RK4",
                 model=None):
        import mujoco

        from .mjcf import build_model

        self._mj = mujoco
        self.params = params
        self.m = model if model is not None else build_model(params, timestep=1.0 / physics_rate,
                                                            integrator=integrator)
        if model is not None:
            self.m.opt.timestep = 1.0 / physics_rate
        self.d = mujoco.MjData(self.m)
        self.integrator = integrator
        self.physics_rate = physics_rate
        self.site = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_SITE, "tool")

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)) -> None:
        self._mj.mj_resetData(self.m, self.d)
        self.d.qpos[:3] = q0
        self.d.qvel[:3] = qd0
        self._mj.mj_forward(self.m, self.d)

    def step(self, tau, dt: float) -> None:
        n = int(round(dt * self.physics_rate))
        self.d.ctrl[:3] = tau
        self._mj.mj_step(self.m, self.d, n)

    @property
    def time(self) -> float:
        return float(self.d.time)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.d.qpos[:3].copy(), self.d.qvel[:3].copy()

    def tool(self) -> np.ndarray:
        """Tool point (3,) of the current state. MuJoCo's ``site_xpos`` is what the last
        step computed *before* integrating (one physics step old); ``mj_kinematics``
        brings it to the current qpos (the next step recomputes it anyway)."""
        self._mj.mj_kinematics(self.m, self.d)
        return self.d.site_xpos[self.site].copy()

    def full_qpos(self) -> np.ndarray:
        return self.d.qpos.copy()


class AnalyticPlant:
    """The closed-form model as the plant, integrated with ``scipy.integrate.solve_ivp``."""

    kind = "analytic"

    def __init__(self, params: ScaraParams, rtol: float = 1e-11, atol: float = 1e-12):
        self.params = params
        self.rtol, self.atol = rtol, atol
        self.t = 0.0

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)) -> None:
        self.y = np.concatenate([np.asarray(q0, float), np.asarray(qd0, float)])
        self.t = 0.0

    def step(self, tau, dt: float) -> None:
        from scipy.integrate import solve_ivp

        tau = np.asarray(tau, float)
        p = self.params
        f = lambda _t, y: np.concatenate([y[3:], forward_dynamics(p, y[:3], y[3:], tau)])
        sol = solve_ivp(f, (0.0, dt), self.y, method="DOP853", rtol=self.rtol, atol=self.atol)
        if not sol.success:
            raise SimulationError(f"analytic plant: integration failed at t = {self.t:.4f} s: {sol.message}")
        self.y = sol.y[:, -1]
        self.t += dt

    @property
    def time(self) -> float:
        return self.t

    def state(self):
        return self.y[:3].copy(), self.y[3:].copy()

    def tool(self):
        return tool_position(self.params, self.y[:3])

    def full_qpos(self):
        return self.y[:3].copy()


# --------------------------------------------------------------------------------------
# Log
# --------------------------------------------------------------------------------------
LOG_ARRAYS = ("t", "q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tool", "saturated")


@dataclass
class SimLog:
    """Everything a run produced, one row per control step."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    tool: np.ndarray
    saturated: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    qpos_full: np.ndarray | None = None
    events: list[dict] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def tool_yaw(self) -> np.ndarray:
        """Tool yaw theta1 + theta2 about the vertical, rad, wrapped to (-pi, pi] (the tool
        pose is ``tool`` (position) and this yaw; the tool z axis always points down)."""
        return np.remainder(self.q[:, 0] + self.q[:, 1] + np.pi, 2 * np.pi) - np.pi

    def save_npz(self, path) -> Path:
        arrays = {k: getattr(self, k) for k in LOG_ARRAYS}
        for k, v in self.diagnostics.items():
            arrays[f"diag_{k}"] = v
        if self.qpos_full is not None:
            arrays["qpos_full"] = self.qpos_full
        arrays["meta_json"] = np.array(json.dumps({"meta": self.meta, "events": self.events}, default=float))
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load_npz(cls, path) -> "SimLog":
        path = Path(path)
        if not path.exists():
            raise ValueError(f"log {str(path)!r} does not exist")
        with np.load(path, allow_pickle=False) as z:
            extra = json.loads(str(z["meta_json"]))
            return cls(**{k: z[k] for k in LOG_ARRAYS},
                       diagnostics={k[5:]: z[k] for k in z.files if k.startswith("diag_")},
                       qpos_full=z["qpos_full"] if "qpos_full" in z.files else None,
                       events=extra["events"], meta=extra["meta"])

    def save_csv(self, path) -> Path:
        buf = io.StringIO()
        w = csv.writer(buf)
        cols = ["t"]
        for name in ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau"):
            cols += [f"{name}{i + 1}" for i in range(3)]
        cols += ["tool_x", "tool_y", "tool_z", "tool_yaw", "saturated"] + list(self.diagnostics)
        w.writerow(cols)
        yaw = self.tool_yaw
        for k in range(len(self.t)):
            row = [self.t[k]]
            for name in ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau"):
                row += list(getattr(self, name)[k])
            row += list(self.tool[k]) + [float(yaw[k]), int(self.saturated[k])] + [v[k] for v in self.diagnostics.values()]
            w.writerow([f"{x:.12g}" if isinstance(x, float) else x for x in row])
        return atomic_write_bytes(path, buf.getvalue().encode())


class _Recorder:
    """Preallocated log arrays, one row per control step; rows 0 .. n-1 are filled."""

    def __init__(self, n_steps: int, dt: float, keep_qpos: bool, nq: int):
        self.n = 0
        self.t = np.arange(n_steps) * dt
        for k in ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau_cmd", "tau", "tool"):
            setattr(self, k, np.zeros((n_steps, 3)))
        self.saturated = np.zeros(n_steps, dtype=bool)
        self.qpos = np.zeros((n_steps, nq)) if keep_qpos else None
        self.diag: dict[str, np.ndarray] = {}
        self.diag_block = np.zeros((0, 0))

    def diag_column(self, name: str) -> np.ndarray:
        if name not in self.diag:
            self.diag[name] = np.full(len(self.t), math.nan)
        return self.diag[name]

    def use_diag_block(self, names) -> np.ndarray:
        """(n_steps, len(names)) array whose columns are the named diagnostics (the
        compiled loop writes the block, Python steps the columns: the same memory)."""
        names = tuple(names)
        if not names:
            return np.zeros((0, 0))
        if self.diag_block.shape[1:] != (len(names),) or tuple(self.diag) != names:
            block = np.full((len(self.t), len(names)), math.nan)
            for i, nm in enumerate(names):
                if nm in self.diag:
                    block[:, i] = self.diag[nm]
                self.diag[nm] = block[:, i]
            self.diag_block = block
        return self.diag_block

    def finish(self, meta, events) -> SimLog:
        n = self.n
        arr = {k: getattr(self, k)[:n] for k in LOG_ARRAYS}
        diag = {k: np.ascontiguousarray(v[:n]) for k, v in self.diag.items()}
        qpos = self.qpos[:n] if self.qpos is not None and n else None
        return SimLog(**arr, diagnostics=diag, qpos_full=qpos, events=list(events), meta=dict(meta))


# --------------------------------------------------------------------------------------
# The loop
# --------------------------------------------------------------------------------------
ENGINES = ("auto", "python", "compiled")
_CHUNK = 4096      # compiled steps between returns to Python (Ctrl-C, progress bar)


def _controller_label(c) -> str:
    return getattr(c, "name", None) or type(c).__name__


def _first_step_at(tn: float, k_min: int, dt: float) -> int:
    """The first step k >= k_min with k dt >= tn - 1e-12: the test a hook makes (the Python
    loop calls hooks every step; the compiled one must stop at the same step)."""
    k = max(k_min, math.ceil((tn - 1e-12) / dt))
    while k > k_min and (k - 1) * dt >= tn - 1e-12:
        k -= 1
    while k * dt < tn - 1e-12:
        k += 1
    return k


def compiled_engine_blockers(plant, controller, hooks, observe=None) -> list[str]:
    """Why ``engine="compiled"`` cannot run this set-up (empty: it can)."""
    from . import fastloop

    why = []
    if not fastloop.AVAILABLE:
        why.append(f"the compiled loop is unavailable ({fastloop.unavailable_reason()})")
    if type(plant) is not MujocoPlant:
        why.append(f"plant {type(plant).__name__}: only MujocoPlant (a motor or analytic plant runs in Python)")
    if observe is not None:
        why.append("the controller observes extra sensors")
    law = getattr(controller, "compiled_law", None)
    if law is None or law() is None:
        why.append(f"controller {_controller_label(controller)!r} offers no compiled law "
                   "(built-ins: pd, computed_torque, lqr, sdre with the coupled structure and solver fast)")
    for h in hooks:
        if not callable(getattr(h, "next_time", None)):
            why.append(f"hook {h!r} has no next_time(t) (it would have to run every step)")
    return why


def simulate(params: ScaraParams, controller, trajectory, *, duration: float | None = None,
             plant=None, control_rate: float = 1000.0, physics_rate: float = 2000.0,
             integrator: str = "RK4", q0=None, qd0=(0.0, 0.0, 0.0), noise_std=(0.0, 0.0, 0.0),
             velocity_noise_std=(0.0, 0.0, 0.0), delay_steps: int = 0, seed: int = 0,
             controller_model: AnalyticModel | None = None,
             hooks: Sequence[Callable] = (), progress: bool = False, keep_qpos: bool = False,
             meta: dict | None = None, engine: str = "auto") -> SimLog:
    """Run ``controller`` on ``plant`` along ``trajectory``.

    Parameters
    ----------
    params : ScaraParams
        The plant's parameters (and the controller's model unless ``controller_model``).
    controller : str or controller object (see :func:`scara_mj.controllers.make_controller`)
    trajectory : object with ``sample(t) -> (q, qd, qdd)`` and ``duration``
    duration : float, optional
        Simulated time, s (default: the trajectory's end + 0.5 s).
    plant : MujocoPlant or AnalyticPlant, optional (default: MuJoCo at ``physics_rate``)
    control_rate, physics_rate : float
        Hz. ``physics_rate`` must be an integer multiple of ``control_rate``.
    q0 : (3,), optional
        Initial joint position (default: the trajectory at t = 0).
    noise_std, velocity_noise_std : (3,)
        Standard deviation of Gaussian noise on the measured q and qd.
    delay_steps : int
        Control delay: the force computed at step k is applied at step k + delay_steps.
    seed : int
        Seed of the noise generator (the run is deterministic for a given seed; both
        engines draw the same numbers in the same order).
    hooks : callables ``hook(t, plant, controller)`` run before each control step (e.g.
        grasp / release in pick-and-place). A hook with ``next_time(t)`` (the earliest time
        >= t it has something to do) lets the compiled engine run until then.
    engine : {"auto", "python", "compiled"}
        "python": the reference loop, any controller and plant. "compiled": controller law,
        log and ``mj_step`` in one numba loop (:mod:`scara_mj.fastloop`) for a MuJoCo plant
        and a controller with ``compiled_law()``; refuses with the reasons otherwise.
        "auto" (default): compiled where it can run, else Python. Both give the same log
        (tests compare them); ``log.meta["engine"]`` says which ran.

    Raises
    ------
    ControllerError / SimulationError
        With ``.log`` holding the run up to the failure.
    """
    if isinstance(controller, str):
        controller = make_controller(controller)
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}: choose one of {', '.join(ENGINES)}")
    if not (control_rate > 0 and math.isfinite(control_rate)):
        raise ValueError(f"control_rate = {control_rate!r}: must be > 0 Hz")
    ratio = physics_rate / control_rate
    if plant is None:
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"physics_rate = {physics_rate} Hz must be an integer multiple of "
                             f"control_rate = {control_rate} Hz")
        plant = MujocoPlant(params, physics_rate=physics_rate, integrator=integrator)
    if delay_steps < 0 or int(delay_steps) != delay_steps:
        raise ValueError(f"delay_steps = {delay_steps!r}: must be an integer >= 0")
    delay_steps = int(delay_steps)
    noise_std = np.asarray(noise_std, float)
    velocity_noise_std = np.asarray(velocity_noise_std, float)
    if np.any(noise_std < 0) or np.any(velocity_noise_std < 0):
        raise ValueError("noise_std / velocity_noise_std: must be >= 0")
    dt = 1.0 / control_rate
    if duration is None:
        duration = float(trajectory.duration) + 0.5
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"duration = {duration!r}: must be > 0 s")
    n_steps = int(round(duration * control_rate))
    rng = np.random.default_rng(seed)
    # The plant's input limits: joint forces for MuJoCo, voltages for a motor-driven plant.
    lim = np.asarray(getattr(plant, "input_limits", params.force_limits), float)

    q_init = np.asarray(trajectory.sample(0.0)[0] if q0 is None else q0, float)
    plant.reset(q_init, qd0)
    model = controller_model or AnalyticModel(params)
    controller.reset(model, dt)
    if hasattr(controller, "set_goal"):
        controller.set_goal(trajectory.sample(float(trajectory.duration) + 1e9)[0])
    # Extra sensors (motor currents) reach controllers that ask for them.
    observe = getattr(controller, "observe", None) if hasattr(plant, "sensors") else None
    if engine != "python":
        blockers = compiled_engine_blockers(plant, controller, hooks, observe)
        if blockers and engine == "compiled":
            raise ValueError("engine = 'compiled' cannot run this simulation: " + "; ".join(blockers))
        engine = "python" if blockers else "compiled"
    nq = len(plant.full_qpos())
    rec = _Recorder(n_steps, dt, keep_qpos, nq)
    delay_buf = np.zeros((delay_steps, 3))     # ring buffer of commands, oldest at head
    head = np.zeros(1, dtype=np.int64)
    events: list[dict] = []
    label = _controller_label(controller)
    info = dict(meta or {})
    info.update(controller=label, plant=getattr(plant, "kind", type(plant).__name__),
                control_rate=control_rate, physics_rate=physics_rate,
                integrator=integrator if getattr(plant, "kind", "") == "mujoco" else "DOP853",
                delay_steps=delay_steps, seed=seed, params=params.name, duration=duration,
                params_values=params.to_dict(), engine=engine)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_steps, unit="step", desc=f"simulate ({label})", leave=False)
    noisy_q, noisy_qd = bool(np.any(noise_std)), bool(np.any(velocity_noise_std))
    has_diag = hasattr(controller, "diagnostics")
    L0, L1, L2 = (float(x) for x in lim)

    def run_hooks(t):
        for hook in hooks:
            ev = hook(t, plant, controller)
            if ev:
                events.extend(ev if isinstance(ev, list) else [ev])

    def python_step(k, rq, rqd, rqdd, nz_q, nz_qd):
        """One control step in Python (hooks already run); noise given (or None)."""
        t = k * dt
        q, qd = plant.state()
        qm = q + nz_q if nz_q is not None else q
        qdm = qd + nz_qd if nz_qd is not None else qd
        if observe is not None:
            observe(plant.sensors())
        ref = Reference(rq if type(rq) is np.ndarray else np.asarray(rq, float),
                        rqd if type(rqd) is np.ndarray else np.asarray(rqd, float),
                        rqdd if type(rqdd) is np.ndarray else np.asarray(rqdd, float))
        try:
            out = controller(t, qm, qdm, ref)
        except (ValueError, np.linalg.LinAlgError, ArithmeticError) as e:
            raise ControllerError(f"controller {label!r} failed at t = {t:.4f} s: {e}") from e
        tau_cmd = (out if type(out) is np.ndarray and out.dtype == np.float64
                   else np.asarray(out, dtype=float) if out is not None else np.array([np.nan]))
        if tau_cmd.shape != (3,):
            raise ControllerError(f"controller {label!r} returned shape {tau_cmd.shape} at "
                                  f"t = {t:.4f} s; expected (3,)")
        if not math.isfinite(float(tau_cmd.sum())):   # NaN or +-inf anywhere
            raise ControllerError(f"controller {label!r} returned a non-finite force "
                                  f"{tau_cmd.tolist()} at t = {t:.4f} s")
        if delay_steps:
            h = int(head[0])
            applied = delay_buf[h].copy()
            delay_buf[h] = tau_cmd
            head[0] = (h + 1) % delay_steps
        else:
            applied = tau_cmd
        # Saturation on plain floats (three entries: cheaper than numpy's small-array ops).
        c0, c1, c2 = applied.tolist()
        tau_applied = np.array([min(max(c0, -L0), L0), min(max(c1, -L1), L1), min(max(c2, -L2), L2)])
        a0, a1, a2 = tau_cmd.tolist()
        rec.q[k], rec.qd[k] = q, qd
        rec.q_ref[k], rec.qd_ref[k], rec.qdd_ref[k] = ref.q, ref.qd, ref.qdd
        rec.tau_cmd[k], rec.tau[k], rec.tool[k] = tau_cmd, tau_applied, plant.tool()
        rec.saturated[k] = abs(a0) > L0 or abs(a1) > L1 or abs(a2) > L2
        if rec.qpos is not None:
            rec.qpos[k] = plant.full_qpos()
        if has_diag:
            for name, v in (controller.diagnostics() or {}).items():
                rec.diag_column(name)[k] = float(v)
        rec.n = k + 1
        plant.step(tau_applied, dt)
        if not math.isfinite(float(plant.state()[0].sum())):
            raise SimulationError(f"plant state became non-finite at t = {t + dt:.4f} s")

    def draw_noise(m):
        """(m, 6) noise rows in the order the Python loop draws them (q, then qd, per step)."""
        if noisy_q and noisy_qd:
            return rng.normal(0.0, np.concatenate([noise_std, velocity_noise_std]), size=(m, 6))
        z = np.zeros((m, 6))
        if noisy_q:
            z[:, :3] = rng.normal(0.0, noise_std, size=(m, 3))
        elif noisy_qd:
            z[:, 3:] = rng.normal(0.0, velocity_noise_std, size=(m, 3))
        return z

    def run_python():
        for k in range(n_steps):
            t = k * dt
            run_hooks(t)
            nz_q = rng.normal(0.0, noise_std) if noisy_q else None
            nz_qd = rng.normal(0.0, velocity_noise_std) if noisy_qd else None
            rq, rqd, rqdd = trajectory.sample(t)
            python_step(k, rq, rqd, rqdd, nz_q, nz_qd)
            if bar is not None:
                bar.update(1)

    def run_compiled():
        from . import fastloop as fl

        ts = rec.t
        if hasattr(trajectory, "sample_many"):
            rq, rqd, rqdd = trajectory.sample_many(ts)
        else:
            rows = [trajectory.sample(float(t)) for t in ts]
            rq, rqd, rqdd = (np.array(x, float) for x in zip(*rows))
        ref = np.ascontiguousarray(np.hstack([rq, rqd, rqdd]))
        rec.q_ref[:], rec.qd_ref[:], rec.qdd_ref[:] = ref[:, :3], ref[:, 3:6], ref[:, 6:]
        m, d = plant.m, plant.d
        nsub = int(round(dt * plant.physics_rate))
        # Views into mjData (valid while d lives): the compiled loop reads and writes them.
        qpos, qvel, ctrl, site_xpos = d.qpos, d.qvel, d.ctrl, d.site_xpos
        status = np.zeros(1, dtype=np.int64)
        empty_noise = np.zeros((0, 6))
        qpos_log = rec.qpos if rec.qpos is not None else np.zeros((0, 0))

        def call(k0, k1, law, noise, diag_block):
            buf, L, x, has_P, qmin = fl.law_arrays(law)
            return fl.run_chunk(
                k0, k1, dt, nsub, m._address, d._address, qpos, qvel, ctrl, site_xpos, plant.site,
                ref, lim, noise, delay_buf, head,
                law.kind, law.gains, law.z, law.model, law.K, law.sdre_cst, buf, L, x, has_P, qmin,
                law.ctrb_tol, law.tol, law.max_iter, law.counts, law.diag_index,
                rec.q, rec.qd, rec.tau_cmd, rec.tau, rec.tool, rec.saturated, qpos_log, diag_block, status)

        # A call of zero steps compiles the loop (or loads it from numba's cache) outside
        # the wall time: the first run after installing takes a few seconds for it.
        t_c = time.perf_counter()
        law0 = controller.compiled_law()
        call(0, 0, law0, empty_noise, rec.use_diag_block(law0.diag_names))
        excluded[0] = time.perf_counter() - t_c
        info["compile_time"] = excluded[0]
        k = 0
        while k < n_steps:
            t = k * dt
            run_hooks(t)
            law = controller.compiled_law()
            if law is None:
                raise SimulationError(f"controller {label!r} stopped offering a compiled law at t = {t:.4f} s")
            # Run until the first step at which a hook has something to do.
            k_end = min(n_steps, k + _CHUNK)
            for h in hooks:
                tn = h.next_time(t)
                if math.isfinite(tn):
                    k_end = min(k_end, _first_step_at(tn, k + 1, dt))
            noise = draw_noise(k_end - k) if (noisy_q or noisy_qd) else empty_noise
            diag_block = rec.use_diag_block(law.diag_names)
            ks = k
            while ks < k_end:
                stop, why = call(ks, k_end, law, noise[ks - k:] if noise.shape[0] else empty_noise, diag_block)
                rec.n = stop
                if why == fl.DONE:
                    break
                ts_ = stop * dt
                if why == fl.NEED_PYTHON:    # e.g. an SDRE solve the kernel could not certify
                    nz = noise[stop - k] if noise.shape[0] else None
                    python_step(stop, ref[stop, :3], ref[stop, 3:6], ref[stop, 6:],
                                None if nz is None or not noisy_q else nz[:3].copy(),
                                None if nz is None or not noisy_qd else nz[3:].copy())
                    ks = stop + 1
                elif why == fl.BAD_COMMAND:
                    raise ControllerError(f"controller {label!r} returned a non-finite force "
                                          f"{rec.tau_cmd[stop].tolist()} at t = {ts_:.4f} s")
                else:
                    rec.n = stop + 1
                    raise SimulationError(f"plant state became non-finite at t = {ts_ + dt:.4f} s")
            if bar is not None:
                bar.update(k_end - k)
            k = k_end
        if hasattr(controller, "after_compiled_run"):
            controller.after_compiled_run()

    excluded = [0.0]      # compile time of the compiled loop, not part of the run
    wall0 = time.perf_counter()
    try:
        run_compiled() if engine == "compiled" else run_python()
    except SimulationError as e:
        info["wall_time"] = time.perf_counter() - wall0 - excluded[0]
        info["failed"] = str(e)
        e.log = rec.finish(info, events)
        raise
    except KeyboardInterrupt:
        # Keep what the run has: the caller saves the partial log.
        tk = rec.n * dt
        info["wall_time"] = time.perf_counter() - wall0 - excluded[0]
        info["failed"] = f"interrupted at t = {tk:.4f} s"
        raise SimulationInterrupted(f"interrupted at t = {tk:.4f} s", rec.finish(info, events)) from None
    finally:
        if bar is not None:
            bar.close()
    info["wall_time"] = time.perf_counter() - wall0 - excluded[0]
    info["real_time_factor"] = duration / info["wall_time"] if info["wall_time"] > 0 else math.inf
    return rec.finish(info, events)


# --------------------------------------------------------------------------------------
# Metrics
# --------------------------------------------------------------------------------------
def compute_metrics(log: SimLog, params: ScaraParams, band=(1e-3, 1e-3, 1e-3)) -> dict[str, Any]:
    """Tracking and effort metrics of a run.

    Per joint: RMS and max |q - q_ref|, final error, settling time (first time after which
    |q - q_ref| stays within ``band``), overshoot (% of the step beyond the final
    reference, for a net move), peak and RMS force; and in all: energy used (integral of
    sum |tau_i qd_i| dt, J), the fraction of steps with a saturated command.
    """
    band = np.asarray(band, float)
    e = log.q - log.q_ref
    dt = float(log.t[1] - log.t[0]) if len(log.t) > 1 else 0.0
    out: dict[str, Any] = {"joints": ["theta1", "theta2", "d3"], "units": ["rad", "rad", "m"]}
    out["rms_error"] = np.sqrt(np.mean(e**2, axis=0)).tolist()
    out["max_error"] = np.max(np.abs(e), axis=0).tolist()
    out["final_error"] = np.abs(e[-1]).tolist()
    settle = []
    for j in range(3):
        outside = np.nonzero(np.abs(e[:, j]) > band[j])[0]
        if outside.size == 0:
            settle.append(0.0)
        elif outside[-1] == len(e) - 1:
            settle.append(math.inf)
        else:
            settle.append(float(log.t[outside[-1] + 1]))
    out["settling_time"] = settle
    out["settling_band"] = band.tolist()
    step = log.q_ref[-1] - log.q[0]
    over = []
    for j in range(3):
        if abs(step[j]) < 1e-9:
            over.append(0.0)
        else:
            beyond = (log.q[:, j] - log.q_ref[-1, j]) * np.sign(step[j])
            over.append(float(max(0.0, beyond.max()) / abs(step[j]) * 100.0))
    out["overshoot_percent"] = over
    out["peak_force"] = np.max(np.abs(log.tau), axis=0).tolist()
    out["rms_force"] = np.sqrt(np.mean(log.tau**2, axis=0)).tolist()
    out["force_limits"] = list(params.force_limits)
    out["energy_used_J"] = float(np.sum(np.abs(log.tau * log.qd)) * dt)
    out["saturated_fraction"] = float(np.mean(log.saturated)) if len(log.saturated) else 0.0
    out["duration_s"] = float(log.t[-1] + dt) if len(log.t) else 0.0
    for key in ("wall_time", "real_time_factor", "controller", "plant"):
        if key in log.meta:
            out[key] = log.meta[key]
    for k, v in log.diagnostics.items():
        if len(v):
            out[f"diag_{k}_final"] = float(v[-1])
    return out
