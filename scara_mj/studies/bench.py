"""``scara-mj bench``: every hot path measured side by side, in one run, on this machine.

Figures are ratios against a baseline measured in the same run (machines are shared and
noisy), with medians over repeats. Nothing here is asserted in tests.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import shutil
import site
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from .._blas import single_threaded_blas
from .._progress import progress_bar
from ..atomic import atomic_write_bytes
from ..control.controllers import Controller, SDREController, make_controller
from ..control.controllers.sdc import sdc_coupled
from ..control.plugin_law import PluginLaw, plugin_kernel
from ..control.riccati import care_residual
from ..control.sdre_kernel import SdreWorkspace, sdc_constants, sdre_gains_along, warm_up
from ..model import closed_form as cf
from ..model.closed_form import N_TERMS, terms_into
from ..model.dynamics import AnalyticModel
from ..model.mjcf import build_model
from ..model.params import preset
from ..outputs.render import VideoOptions, render_log
from ..scenarios import scenario_path, sweep_path
from ..sim import runner
from ..sim.scenario import load_scenario, scenario_world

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


def _timeit(f, n: int, repeat: int = 1) -> np.ndarray:
    """Per-call times in microseconds (n calls, each timed)."""
    out = np.empty(n * repeat)
    pc = time.perf_counter
    for i in range(n * repeat):
        t0 = pc()
        f(i % n)
        out[i] = pc() - t0
    return out * 1e6


def _stats(us: np.ndarray) -> dict:
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99)), "n": int(len(us))}


def _states_along_path(n: int):
    """(q, qd) samples along the paper's pick-and-place plan (real trajectory states)."""
    sc = load_scenario(scenario_path("pick_and_place"))
    plan = scenario_world(sc).plan()
    ts = np.linspace(0.0, plan.duration, n)
    q, qd, _ = plan.sample_many(ts)
    return sc, q, qd


def _gains_in_one_compiled_call(model, Q, R, q, qd, P0) -> dict:
    """The SDRE kernel as the compiled loop calls it: the gains along the states (q, qd)
    (n, 3) in one compiled call (no Python between steps), warm-started from ``P0`` at the
    first state; the median of 5 repeats, us a gain, and its Newton steps."""
    n = len(q)
    w = SdreWorkspace(Q, R)
    cst = sdc_constants(model)
    t2, w1, w2 = (np.ascontiguousarray(a) for a in (q[:, 1], qd[:, 0], qd[:, 1]))
    Kseq, sts, its = np.zeros((n, 3, 6)), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)

    def seq_once():
        w.set_P(P0)
        return sdre_gains_along(cst, t2, w1, w2, w.buf, w.L, w.x, w.qmin, 1e-9, 1e-12, 8, Kseq, sts, its)

    seq_once()  # compile / load from the cache
    seq_times = []
    for _ in range(5):
        t0 = time.perf_counter()
        stopped = seq_once()
        seq_times.append((time.perf_counter() - t0) / n * 1e6)
    return {
        "mean_us_per_gain": float(statistics.median(seq_times)),
        "repeats": 5,
        "completed": int(stopped),
        "of": n,
        "mean_newton_iterations": float(its[:stopped].mean()),
    }


def bench_gain(n: int = 1500) -> dict:
    """The SDRE gain: the compiled kernel per Python call and in one compiled sequence against scipy's
    solve_continuous_are (and python-control's lqr), along the pick-and-place plan's states; residuals and
    gain errors."""
    import scipy.linalg as sla

    warm_up()
    sc, Q_, QD = _states_along_path(n)
    model = AnalyticModel(sc.params)
    ctrl = SDREController(solver="fast")
    ctrl.reset(model, 1e-3)
    Q, R = ctrl.work.Q, ctrl.work.R
    pairs = [sdc_coupled(model, Q_[i], QD[i]) for i in range(n)]
    # Fast: the whole SDRE step (SDC, controllability, warm-started Newton, checks), in
    # trajectory order so the warm start is the previous step's P, as in the loop.
    Ks_fast = []

    def fast(i):
        Ks_fast.append(ctrl.gain(Q_[i], QD[i]))

    t_fast = _timeit(fast, n)
    # Reference: scipy's solver on the same (A, B) (SDC built outside the timed call).
    Ps = []

    def ref(i):
        Ps.append(sla.solve_continuous_are(pairs[i][0], pairs[i][1], Q, R))

    t_scipy = _timeit(ref, n)
    gain_err = []
    for i in range(n):
        A, B = pairs[i]
        Kref = np.linalg.solve(R, B.T @ Ps[i])
        gain_err.append(np.linalg.norm(Ks_fast[i] - Kref) / np.linalg.norm(Kref))
    # The residual of every fast P (a second, untimed pass over the same states).
    ctrl2 = SDREController(solver="fast")
    ctrl2.reset(model, 1e-3)
    worst_res = 0.0
    for i in range(n):
        ctrl2.gain(Q_[i], QD[i])
        worst_res = max(worst_res, care_residual(*pairs[i], Q, R, ctrl2.P))
    out_seq = _gains_in_one_compiled_call(model, Q, R, Q_, QD, Ps[0])
    out = {
        "fast": _stats(t_fast),
        "fast_in_compiled_sequence": out_seq,
        "scipy_solve_continuous_are": _stats(t_scipy),
        "ratio_median": float(np.median(t_scipy) / np.median(t_fast)),
        "ratio_median_compiled_sequence": float(np.median(t_scipy) / out_seq["mean_us_per_gain"]),
        "max_relative_residual_fast": float(worst_res),
        "max_gain_rel_error_vs_scipy": float(max(gain_err)),
        "fallbacks_to_scipy": int(ctrl2.stats.fallbacks),
        "calls": int(ctrl2.stats.calls),
    }
    try:
        import control  # noqa: F401

        def pyctrl(i):
            control.lqr(pairs[i][0], pairs[i][1], Q, R)

        out["python_control_lqr"] = _stats(_timeit(pyctrl, min(n, 300)))
    except ImportError:
        out["python_control_lqr"] = "not installed"
    return out


def bench_model(n: int = 3000) -> dict:
    """The analytic M and bias (per function and fused kernel) against MuJoCo's fwdPosition + fullM + rne
    from Python."""
    p = preset("paper")
    model = AnalyticModel(p)
    m = build_model(p)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    qs = rng.uniform(p.lower, p.upper, (n, 3))
    qds = rng.normal(size=(n, 3))
    Mout = np.zeros((3, 3))
    bias = np.zeros(3)

    def analytic(i):
        model.M(qs[i])
        model.bias(qs[i], qds[i])

    def mj(i):
        d.qpos[:] = qs[i]
        d.qvel[:] = qds[i]
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fullM(m, d, Mout)
        mujoco.mj_rne(m, d, 0, bias)

    def fused(i):
        model.mass_and_bias(qs[i], qds[i])

    model.mass_and_bias(qs[0], qds[0])  # compile / load from cache outside the timing
    ta, tf, tm = _timeit(analytic, n), _timeit(fused, n), _timeit(mj, n)
    return {
        "analytic_M_plus_bias": _stats(ta),
        "analytic_fused_terms": _stats(tf),
        "mujoco_fwdPosition_fullM_rne": _stats(tm),
        "ratio_mujoco_over_analytic": float(np.median(tm) / np.median(ta)),
        "ratio_mujoco_over_fused": float(np.median(tm) / np.median(tf)),
    }


def bench_mujoco_timers(repeat: int = 5, steps: int = 4000) -> dict:
    """MuJoCo's step timers (the callback the Python bindings install, see
    :mod:`scara_mj.sim.mujoco_timer`): ``mj_step`` of the arm (``models/scara.xml``) with them
    as shipped and switched off, alternately, and the paper's SDRE run (``paper_path``, the
    compiled loop) both ways; medians of ``repeat``. The other parts run with them as
    shipped; the command line's simulating commands run without."""
    from ..sim.mujoco_timer import timers_off

    m = build_model(preset("paper"))
    d = mujoco.MjData(m)

    def step_us():
        mujoco.mj_resetData(m, d)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, steps)
        return (time.perf_counter() - t0) / steps * 1e6

    sc = load_scenario(scenario_path("paper_path"))
    runner.run(sc)  # compiled kernels loaded

    def run_s():
        t0 = time.perf_counter()
        runner.run(sc)
        return time.perf_counter() - t0

    on, off, run_on, run_off = [], [], [], []
    for _ in range(repeat):
        on.append(step_us())
        run_on.append(run_s())
        with timers_off():
            off.append(step_us())
            run_off.append(run_s())
    med = statistics.median
    return {
        "mj_step_us_timers_on": med(on),
        "mj_step_us_timers_off": med(off),
        "mj_step_speedup": med(on) / med(off),
        "paper_path_run_s_timers_on": med(run_on),
        "paper_path_run_s_timers_off": med(run_off),
        "paper_path_run_speedup": med(run_on) / med(run_off),
    }


def bench_loop(repeat: int = 3) -> dict:
    """Real-time factor of the paper's pick-and-place, control at 1 kHz, in two physics
    set-ups: as shipped (``pick_and_place.toml``: RK4 at 2 kHz, every body awake) and fast
    (``pick_and_place_fast.toml``: implicitfast at 2 kHz, MuJoCo sleeping). Per set-up:
    SDRE and PD in the compiled loop (median of ``repeat``), SDRE with the fast kernel in
    the Python loop, and (fast set-up) SDRE with integral action (9 states) in both loops and
    SDRE with scipy's solver in the Python loop."""
    # Compile / load the loop from the cache outside the timings.
    runner.run(load_scenario(scenario_path("pick_and_place_fast")), controller=make_controller("pd"), duration=0.05)

    def rtf(sc, ctrl_factory, reps, engine):
        vals, log = [], None
        ok = True
        for _ in range(reps):
            log = runner.run(sc, controller=ctrl_factory(), engine=engine)
            vals.append(log.meta["real_time_factor"])
            ok = ok and all(o["placed"] for o in log.meta["objects"])
        return {
            "real_time_factor_median": float(statistics.median(vals)),
            "runs": vals,
            "engine": log.meta["engine"],
            "all_objects_placed": ok,
            "simulated_s": float(log.t[-1] + 1e-3),
            "placement_error_mm": [1e3 * o["placement_error_m"] for o in log.meta["objects"]],
        }, log

    out: dict[str, Any] = {"control_rate_hz": 1000.0}
    logs = {}
    for key, fname in (("shipped", "pick_and_place.toml"), ("fast_physics", "pick_and_place_fast.toml")):
        sc = load_scenario(scenario_path(fname))
        r: dict[str, Any] = {
            "scenario": fname,
            "physics": f"{sc.sim.integrator} at {sc.sim.physics_rate:.0f} Hz, sleep {'on' if sc.sim.sleep else 'off'}",
        }
        r["sdre_compiled"], logs[key] = rtf(sc, lambda: make_controller("sdre", solver="fast"), repeat, "compiled")
        r["pd_compiled"], _ = rtf(sc, lambda: make_controller("pd"), repeat, "compiled")
        r["sdre_python_loop"], _ = rtf(sc, lambda: make_controller("sdre", solver="fast"), 1, "python")
        if key == "fast_physics":
            r["sdre_integral_compiled"], _ = rtf(sc, lambda: make_controller("sdre", integral=True), repeat, "compiled")
            r["sdre_integral_python_loop"], _ = rtf(sc, lambda: make_controller("sdre", integral=True), 1, "python")
            r["sdre_scipy_python_loop"], _ = rtf(sc, lambda: make_controller("sdre", solver="scipy"), 1, "python")
            r["sdre_compiled_over_scipy"] = (
                r["sdre_compiled"]["real_time_factor_median"] / r["sdre_scipy_python_loop"]["real_time_factor_median"]
            )
        r["pd_over_sdre_compiled"] = (
            r["pd_compiled"]["real_time_factor_median"] / r["sdre_compiled"]["real_time_factor_median"]
        )
        r["compiled_over_python_loop"] = (
            r["sdre_compiled"]["real_time_factor_median"] / r["sdre_python_loop"]["real_time_factor_median"]
        )
        out[key] = r
    a, b = logs["shipped"], logs["fast_physics"]
    n = min(len(a), len(b))
    out["fast_vs_shipped_max_joint_difference"] = np.abs(a.q[:n] - b.q[:n]).max(axis=0).tolist()
    return out


def bench_plugin_law(repeat: int = 3, seconds: float = 4.0) -> dict:
    """A plug-in's compiled law against the built-in PD's, in the same run: the pi/6 path for
    ``seconds`` under PD + gravity written as a plug-in (a :class:`PluginLaw` kernel, called by
    the compiled engine through a function pointer) and under the built-in PD (law data the
    engine knows); real-time factors (median of ``repeat``), their ratio, and the largest
    joint difference between the two (the same law: it must be 0 to rounding)."""
    traj_sc = load_scenario(scenario_path("paper_path"))
    params = traj_sc.params
    from ..sim.core import Simulation

    plan = scenario_world(traj_sc).plan()

    def run(ctrl):
        return Simulation(params, ctrl, plan, duration=seconds, engine="compiled").run()

    run(_PluginPD()), run(make_controller("pd"))  # compile / load outside the timings
    rtf: dict[str, list[float]] = {"plugin": [], "builtin": []}
    logs = {}
    for _ in range(repeat):
        for key, factory in (("plugin", _PluginPD), ("builtin", lambda: make_controller("pd"))):
            logs[key] = run(factory())
            rtf[key].append(logs[key].meta["real_time_factor"])
    med = {k: float(statistics.median(v)) for k, v in rtf.items()}
    return {
        "seconds_simulated": seconds,
        "plugin_real_time_factor_median": med["plugin"],
        "builtin_pd_real_time_factor_median": med["builtin"],
        "builtin_over_plugin": med["builtin"] / med["plugin"],
        "runs": rtf,
        "engines": [logs["plugin"].meta["engine"], logs["builtin"].meta["engine"]],
        "max_joint_difference": float(np.abs(logs["plugin"].q - logs["builtin"].q).max()),
    }


@plugin_kernel
def _pd_gravity_kernel(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):
    """The built-in PD + gravity + spring (integral off) as a plug-in kernel would be written."""
    T = np.empty(N_TERMS)
    terms_into(constants, q, qd, T)
    for i in range(3):
        u[i] = (
            params[i] * (rq[i] - q[i])
            + params[3 + i] * (rqd[i] - qd[i])
            + T[18 + i]
            + constants[cf.K + i] * (q[i] - constants[cf.QREF + i])
        )
    return 0


class _PluginPD(Controller):
    """PD + gravity as a plug-in: the same gains as the built-in's defaults."""

    name = "pd_plugin"

    def __init__(self):
        d = make_controller("pd")
        self.gains = np.concatenate([d.kp, d.kd])
        self.state = np.zeros(1)

    def __call__(self, t, q, qd, ref):
        m = self.model
        return (
            self.gains[:3] * (ref.q - q)
            + self.gains[3:] * (ref.qd - qd)
            + m.G(q)
            + m.stiffness_matrix() @ (q - m.spring_ref())
        )

    def compiled_law(self):
        return PluginLaw(_pd_gravity_kernel, self.model.constants, self.gains, self.state)


def bench_render(frames: int | None = None) -> dict:
    """The whole video path (render, overlay, caption, H.264, GIF) at 640x480 on the
    three-box pick-and-place (the demo's video: its whole plan, 452 frames at 30 fps, or
    the first ``frames``), in both profiles, against MuJoCo's Renderer alone drawing the
    same frames as the scene ships (the baseline, measured in the same run)."""
    import mujoco

    from ..outputs.render import model_for_log, open_renderer

    sc = load_scenario(scenario_path("pick_and_place_fast"))
    log = runner.run(sc, duration=frames / 30.0) if frames else runner.run(sc)
    assert log.qpos_full is not None  # a pick-and-place scene records every qpos
    frames = int(np.floor((log.t[-1] + 1e-3) * 30.0))
    model, _ = model_for_log(log)
    data = mujoco.MjData(model)
    r = open_renderer(model, 640, 480)  # MuJoCo's Renderer, on the headless backend
    idx = np.minimum(np.round(np.arange(frames) / 30.0 / 1e-3).astype(int), len(log.t) - 1)
    t0 = time.perf_counter()
    for k in idx:
        data.qpos[:] = log.qpos_full[k]
        mujoco.mj_forward(model, data)
        r.update_scene(data, camera="overview")
        r.render()
    base = frames / (time.perf_counter() - t0)
    r.close()
    out: dict[str, Any] = {"size": "640x480", "frames": frames, "mujoco_renderer_alone_fps": base}
    with tempfile.TemporaryDirectory() as tmp:
        for prof in ("fast", "quality"):
            t0 = time.perf_counter()
            info = render_log(
                log, Path(tmp) / f"{prof}.mp4", gif=Path(tmp) / f"{prof}.gif", options=VideoOptions(profile=prof)
            )
            fps = info["frames"] / (time.perf_counter() - t0)
            out[prof] = {"whole_video_path_fps": fps, "over_renderer_alone": fps / base}
        out["gl_renderer"] = info["gl_renderer"]
    return out


def _env_step_us(env, action, n: int) -> float:
    """us a step of ``env`` over n steps from a reset, resetting where an episode ends (as
    training does: a step past an episode's end is not one)."""
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - t0) / n * 1e6


def _mj_step_us(m, d, nsub: int, n: int) -> float:
    """us of ``mj_step(m, d, nsub)``, n times."""
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d, nsub)
    return (time.perf_counter() - t0) / n * 1e6


def _replay_floor_us(sim, n: int) -> float:
    """The same physics work as the episodes just run: a fresh MjData from the last
    episode's initial state, each step's applied forces, the same substeps; n steps, from
    the initial state again where that episode's log ends."""
    m, log = sim.plant.m, sim.log
    d = mujoco.MjData(m)
    rows = len(log.tau)
    nsub = int(round(sim.dt * sim.physics_rate))
    t0 = time.perf_counter()
    for k in range(n):
        if k % rows == 0:
            mujoco.mj_resetData(m, d)
            d.qpos[:3], d.qvel[:3] = sim.q_init, sim.qd0
        d.ctrl[:3] = log.tau[k % rows]
        mujoco.mj_step(m, d, nsub)
    return (time.perf_counter() - t0) / n * 1e6


def _median3(f) -> float:
    return float(statistics.median(f() for _ in range(3)))


def bench_env(steps: int = 3000) -> dict:
    """Environment steps against their physics floor (a raw ``mj_step`` loop of the same model
    at the same substeps, replaying the same states: the episode's own forces from its
    initial state; medians of 3 repeats), for ScaraReach (torque and residual modes; the
    default engine, and ``engine="python"`` beside it) and, when gymnasium's
    MuJoCo environments are installed, Gymnasium's own Reacher-v5; each through
    ``gymnasium.make`` (with its wrappers) and unwrapped. Ratios are per step."""
    try:
        import gymnasium

        from .. import envs  # noqa: F401  (registers the environments)
    except ImportError:
        return {"skipped": "gymnasium not installed (pip install 'scara-mj[rl]')"}

    out: dict[str, Any] = {}
    for mode in ("torque", "residual"):
        env = gymnasium.make("scara_mj/ScaraReach-v0", action_mode=mode)  # engine "auto"
        py = gymnasium.make("scara_mj/ScaraReach-v0", action_mode=mode, engine="python")
        _env_step_us(env, np.zeros(3), 50)  # warm: the compiled step loaded from numba's cache
        wrapped = _median3(lambda env=env: _env_step_us(env, np.zeros(3), steps))
        raw = _median3(lambda env=env: _env_step_us(env.unwrapped, np.zeros(3), steps))
        fl = _median3(lambda env=env: _replay_floor_us(env.unwrapped.sim, steps))
        raw_py = _median3(lambda py=py: _env_step_us(py.unwrapped, np.zeros(3), steps))
        out[f"scara_reach_{mode}"] = {
            "step_us": raw,
            "step_us_make": wrapped,
            "step_us_python_engine": raw_py,
            "physics_floor_us": fl,
            "over_floor": raw / fl,
            "over_floor_make": wrapped / fl,
            "python_engine_over_floor": raw_py / fl,
        }
        env.close()
        py.close()
    try:
        env = gymnasium.make("Reacher-v5")
        wrapped = _median3(lambda: _env_step_us(env, np.zeros(2), steps))
        u: Any = env.unwrapped
        u.reset(seed=0)
        d0 = mujoco.MjData(u.model)
        d0.qpos[:], d0.qvel[:] = u.data.qpos, u.data.qvel  # the same start as the timed episode
        raw = _median3(lambda: _env_step_us(u, np.zeros(2), steps))

        def reacher_floor():
            d = mujoco.MjData(u.model)
            d.qpos[:], d.qvel[:] = d0.qpos, d0.qvel
            return _mj_step_us(u.model, d, u.frame_skip, steps)

        fl = _median3(reacher_floor)
        out["gymnasium_reacher_v5"] = {
            "step_us": raw,
            "step_us_make": wrapped,
            "physics_floor_us": fl,
            "over_floor": raw / fl,
            "over_floor_make": wrapped / fl,
        }
        env.close()
    except Exception as e:  # noqa: BLE001 - gymnasium without its MuJoCo extra
        out["gymnasium_reacher_v5"] = f"not available ({type(e).__name__}: {e})"
    return out


def bench_planning(repeat: int = 3) -> dict:
    """Time-optimal planning of one standard-cycle leg (industrial preset, 1 kg): our TOPP-RA
    set-up (vectorised force coefficients, damping iterations, dense check) against one
    solve with toppra's own JointTorqueConstraint (inverse dynamics called per grid point,
    no damping: the form it supports) on the same grid, and the limit-scaled quintic's
    bisection on the same path."""
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    from ..control.time_optimal import DriveLimits, TimeOptimal, min_path_quintic
    from ..model import dynamics as dyn
    from .cycle import INDUSTRIAL_VELOCITY, cycle_legs

    p = preset("industrial").with_payload(1.0)
    lim = DriveLimits(velocity=INDUSTRIAL_VELOCITY)
    leg = cycle_legs(p, lim)[0]
    path = leg.path

    def ours():
        return TimeOptimal(p, path, lim, label="bench")

    def quintic():
        return min_path_quintic(p, path, lim, label="bench")

    rigid = p.replace(damping=(0.0, 0.0, 0.0))
    f = 0.8 * np.asarray(p.force_limits)
    v = 0.8 * np.asarray(INDUSTRIAL_VELOCITY)

    def toppra_own():
        tc = constraint.JointTorqueConstraint(
            lambda q, qd, qdd: dyn.inverse_dynamics(rigid, q, qd, qdd),
            np.vstack([-f, f]).T,
            np.zeros(3),
            discretization_scheme=constraint.DiscretizationType.Interpolation,
        )
        vc = constraint.JointVelocityConstraint(np.vstack([-v, v]).T)
        return algo.TOPPRA([vc, tc], path, gridpoints=leg.grid, solver_wrapper="seidel").compute_parameterization(0, 0)

    times = {}
    for name, fn in (("ours", ours), ("toppra_joint_torque_one_solve", toppra_own), ("quintic_bisection", quintic)):
        fn()
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            out = fn()
            ts.append(time.perf_counter() - t0)
        times[name] = statistics.median(ts) * 1e3
        if name == "ours":
            solves = out.solves
    return {
        "plan_ms": times["ours"],
        "solves": solves,
        "ms_per_solve": times["ours"] / solves,
        "toppra_joint_torque_one_solve_ms": times["toppra_joint_torque_one_solve"],
        "quintic_bisection_ms": times["quintic_bisection"],
        "toppra_own_over_our_solve": times["toppra_joint_torque_one_solve"] / (times["ours"] / solves),
        "grid_points": int(len(leg.grid)),
        "leg_duration_s": leg.duration,
    }


def bench_vector_env(num_envs: int = 64, steps: int = 400) -> dict:
    """``num_envs`` ScaraReach episodes a step: the native vector environment
    (``vector_entry_point``) against Gymnasium's ``SyncVectorEnv`` over the single
    environment, and against the batched physics floor, ``mujoco.batch.Batch.step`` alone
    replaying the episodes' own forces from their initial states on as many threads; torque
    and residual modes, microseconds per vector step over the same ``steps`` steps of the same
    episodes (seed 0, medians of 3). Resets apart: the time of a reset of every
    sub-environment, and the step with it shared over an episode (2000 steps)."""
    try:
        import gymnasium

        from .. import envs  # noqa: F401  (registers the environments)
    except ImportError:
        return {"skipped": "gymnasium not installed (pip install 'scara-mj[rl]')"}
    from mujoco import batch as mjb

    from ..envs.scara import ScaraReachEnv

    episode = int(round(ScaraReachEnv.EPISODE_S * 1000.0))  # control steps (1 kHz, paper_path)
    a = np.zeros((num_envs, 3))

    def per_step(env):
        """us a step over steps 2 .. steps + 1 of the seed-0 episodes."""
        env.reset(seed=0)
        env.step(a)
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(a)
        return (time.perf_counter() - t0) / steps * 1e6

    def reset_ms(env):
        t0 = time.perf_counter()
        env.reset(seed=1)
        return (time.perf_counter() - t0) * 1e3

    out: dict[str, Any] = {"num_envs": num_envs, "episode_steps": episode}
    for mode in ("torque", "residual"):
        ve = gymnasium.make_vec(
            "scara_mj/ScaraReach-v0", num_envs=num_envs, vectorization_mode="vector_entry_point", action_mode=mode
        )
        vec = float(statistics.median(per_step(ve) for _ in range(3)))
        u: Any = ve.unwrapped
        u.batch.sync_all()  # the sub-environments' logs as far as they ran (kept lazily)
        sims = [e.sim for e in u.envs]
        taus = np.stack([s.log.tau[: steps + 1] for s in sims], axis=1)
        q_init = [s.q_init.copy() for s in sims]
        nsub = int(round(sims[0].dt * sims[0].physics_rate))
        model, threads = sims[0].plant.m, u.batch.threads
        vec_reset = float(statistics.median(reset_ms(ve) for _ in range(3)))

        def floor(model=model, threads=threads, q_init=q_init, taus=taus, nsub=nsub):
            b = mjb.Batch(model, nsim=num_envs, nthread=threads)
            qpos, ctrl = b.bind("qpos"), b.bind("ctrl")
            for i, q in enumerate(q_init):
                qpos[i, :3] = q
            t0 = time.perf_counter()
            for k in range(steps + 1):
                ctrl[:, :3] = taus[k]
                b.step(nstep=nsub)
            return (time.perf_counter() - t0) / (steps + 1) * 1e6

        fl = float(statistics.median(floor() for _ in range(3)))
        sv = gymnasium.make_vec(
            "scara_mj/ScaraReach-v0", num_envs=num_envs, vectorization_mode="sync", action_mode=mode
        )
        sync = float(statistics.median(per_step(sv) for _ in range(3)))
        sync_reset = float(statistics.median(reset_ms(sv) for _ in range(3)))
        vec_all = vec + 1e3 * vec_reset / episode
        sync_all = sync + 1e3 * sync_reset / episode
        out[mode] = {
            "vector_us_per_step": vec,
            "sync_vector_env_us_per_step": sync,
            "batch_physics_floor_us_per_step": fl,
            "vector_over_sync_speedup": sync / vec,
            "vector_over_floor": vec / fl,
            "vector_reset_all_ms": vec_reset,
            "sync_reset_all_ms": sync_reset,
            "vector_us_per_step_with_resets": vec_all,
            "sync_us_per_step_with_resets": sync_all,
            "with_resets_speedup": sync_all / vec_all,
            "with_resets_over_floor": vec_all / fl,
            "backend": u.batch.backend,
            "threads": threads,
        }
        ve.close()
        sv.close()
    return out


def bench_sweep(samples: int = 48) -> dict:
    """The first ``samples`` of the shipped sweep ``robustness_random`` (three controllers, model
    errors, friction, noise, delay; the pi/6 path): one by one (:func:`run_sample`), and as
    batches (:func:`run_samples`) on 1 thread and on every core; against the bare physics
    floor: MuJoCo's own ``mj_step(nstep=)`` for the same number of RK4 steps on each sample's
    own plant model (its payload body and damping), from rest, in this process, timed before
    and after the runs (the mean; both reported). Per-sample costs in ms, ratios to the floor."""
    from ..sim.batch import thread_count
    from .sweep import _sample_simulation, load_sweep, run_sample, run_samples, sample_specs

    spec = load_sweep(sweep_path("robustness_random"))
    todo = sample_specs(spec)[:samples]
    n = thread_count(None)
    for threads in sorted({1, n}):  # warm: compile (or load) the serial and the threaded kernels
        run_samples(spec.scenario, todo[:2], spec.duration, spec.success_error, threads=threads)
    run_sample(spec.scenario, todo[0], spec.duration, spec.success_error)
    sc = load_scenario(spec.scenario)
    plan = scenario_world(sc).plan()
    duration = spec.duration or plan.duration + 0.5
    nsub = int(round(sc.sim.physics_rate / sc.sim.control_rate))
    steps = int(round(duration * sc.sim.control_rate)) * nsub
    plants = []
    for x in todo:
        pm = _sample_simulation(sc, x, spec.duration)[0].plant.m  # the sample's own MuJoCo model
        plants.append((pm, mujoco.MjData(pm)))

    def physics_floor() -> float:
        t0 = time.perf_counter()
        for pm, pd in plants:
            mujoco.mj_resetData(pm, pd)
            mujoco.mj_step(pm, pd, nstep=steps)
        return (time.perf_counter() - t0) / samples

    floor_before = physics_floor()
    t0 = time.perf_counter()
    one = [run_sample(spec.scenario, x, spec.duration, spec.success_error) for x in todo]
    serial = (time.perf_counter() - t0) / samples
    t0 = time.perf_counter()
    run_samples(spec.scenario, todo, spec.duration, spec.success_error, threads=1)
    batch1 = (time.perf_counter() - t0) / samples
    t0 = time.perf_counter()
    for i in range(0, samples, 8):  # the sweep command's default batch: cost linear in samples
        run_samples(spec.scenario, todo[i : i + 8], spec.duration, spec.success_error, threads=1)
    batch8 = (time.perf_counter() - t0) / samples
    t0 = time.perf_counter()
    rows = run_samples(spec.scenario, todo, spec.duration, spec.success_error, threads=n)
    batchn = (time.perf_counter() - t0) / samples
    floor_after = physics_floor()
    floor = 0.5 * (floor_before + floor_after)
    same = all(a.get("max_err_theta1") == b.get("max_err_theta1") for a, b in zip(one, rows))
    return {
        "samples": samples,
        "physics_steps_per_sample": steps,
        "floor_ms_per_sample": 1e3 * floor,
        "floor_before_after_ms": [1e3 * floor_before, 1e3 * floor_after],
        "one_by_one_ms_per_sample": 1e3 * serial,
        "batch_1_thread_ms_per_sample": 1e3 * batch1,
        "batches_of_8_1_thread_ms_per_sample": 1e3 * batch8,
        "batches_of_8_over_floor": batch8 / floor,
        "threads": n,
        "batch_all_threads_ms_per_sample": 1e3 * batchn,
        "one_by_one_over_floor": serial / floor,
        "batch_1_thread_over_floor": batch1 / floor,
        "batch_all_threads_over_floor_per_core": batchn * n / floor,
        "speedup_1_to_all_threads": batch1 / batchn,
        "rows_identical": bool(same),
    }


def bench_identification(repeat: int = 3) -> dict:
    """Identification of the shipped excitation log (20 s at 1 kHz, a robot with MuJoCo
    Coulomb friction, sensors emulated at 0.2 % force noise): the best of ``repeat`` wall
    times of ``identify`` + ``make_consistent`` + ``to_params``, against simulating that log
    (the same run, same process). The comparison with ``mujoco.sysid`` on the same log takes
    minutes and an extra: ``python scripts/sysid_comparison.py`` (``pip install ".[sysid]"``)."""
    from ..model.identify import emulate_sensors, identify, make_consistent, to_params
    from ..sim import runner
    from ..sim.scenario import load_scenario
    from .identification import robot_with_friction

    sc = load_scenario(scenario_path("excitation"))
    p = sc.params
    truth = robot_with_friction("paper")
    t0 = time.perf_counter()
    log = runner.run(sc.with_plant(truth))
    sim_s = time.perf_counter() - t0
    q, tau = emulate_sensors(p, log.q, log.tau, force_noise=0.002, seed=0)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        ident = identify(log.t, q, tau, p.gravity)
        to_params(make_consistent(ident, p), p)
        best = min(best, time.perf_counter() - t0)
    diag = ident.diagnostics
    assert diag is not None  # identify always diagnoses its fit
    return {
        "log_s": float(log.t[-1]),
        "identify_wall_s": best,
        "simulate_log_wall_s": sim_s,
        "identify_over_simulate": best / sim_s,
        "rows_left_out_near_reversal": diag.excluded_share.tolist(),
        "calibrated": diag.calibrated,
        "sysid_comparison": "python scripts/sysid_comparison.py",
    }


def bench_memory() -> dict:
    """The main job as a user runs it (``scara-mj demo``: simulation, video, GIF, figures,
    the paper's experiments) in a child process: wall time and peak RSS."""
    # The child reports its own high-water mark (Linux: VmHWM, of the program after exec).
    # getrusage's ru_maxrss of children would include the moment between fork and exec, when
    # the child still shares this (large) process's pages: it read 1.4 GB for a 470 MB demo.
    code = (
        "import atexit, sys\n"
        "def _hwm():\n"
        "    try:\n"
        "        for line in open('/proc/self/status'):\n"
        "            if line.startswith('VmHWM:'):\n"
        "                print('VMHWM_KB', line.split()[1], flush=True)\n"
        "    except OSError:\n"
        "        pass\n"
        "atexit.register(_hwm)\n"
        "from scara_mj.apps.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        r = subprocess.run(
            [sys.executable, "-c", code, "demo", "--no-progress", "--out", tmp], capture_output=True, text=True
        )
        wall = time.perf_counter() - t0
    kb = [int(x.split()[1]) for x in r.stdout.splitlines() if x.startswith("VMHWM_KB ")]
    if kb:
        peak, how = kb[-1] / 1024.0, "VmHWM of the child"
    else:  # no /proc: the children's ru_maxrss (an upper bound, see above)
        peak, how = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0, "ru_maxrss of children"
    return {
        "command": "scara-mj demo",
        "exit_code": r.returncode,
        "peak_rss_MB": peak,
        "measured_as": how,
        "wall_s": wall,
    }


#: The Python API's first call, as the README's short tour makes it.
_API_CODE = "import scara_mj; scara_mj.run(scara_mj.load_scenario(scara_mj.scenario_path('paper_path')))"
#: The command line as a child process runs it (``scara-mj`` is that module's entry point).
_CLI = [sys.executable, "-m", "scara_mj.apps.cli"]
#: Of the line the package prints when numba compiles (not loads) one of its kernels.
_COMPILING = "compiling the numba kernels"


def _run_timed(argv: list[str], env: dict, cwd: Path, timeout: float = 1800.0) -> dict:
    """One child process, timed from outside.

    Parameters
    ----------
    argv : list of str
        The command.
    env : dict
        Its environment.
    cwd : Path
        Its working folder.
    timeout : float
        Seconds before it is killed (a failure).

    Returns
    -------
    dict
        ``wall_s`` (``time.perf_counter`` around ``subprocess.run``), ``returncode``,
        ``said_compiling`` (the package announced a compilation on stderr) and, for a
        failure, ``error`` (the last line of its stderr).
    """
    t0 = time.perf_counter()
    try:
        r = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
        code, err = r.returncode, r.stderr
    except subprocess.TimeoutExpired as e:
        got = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
        code, err = -1, f"{got}\ntimed out after {timeout:.0f} s"
    out: dict[str, Any] = {"wall_s": time.perf_counter() - t0, "returncode": code, "said_compiling": _COMPILING in err}
    if code != 0:
        lines = [x.strip() for x in err.splitlines() if x.strip()]
        out["error"] = lines[-1] if lines else f"exit {code}, nothing on stderr"
    return out


def _cold_then_warm(argv: list[str], env: dict, cwd: Path, warm: int = 2) -> dict:
    """``argv`` once in ``env``'s (empty) numba cache, then ``warm`` times with the cache it filled.

    Returns
    -------
    dict
        ``cold_s``, ``warm_s`` (a list), ``ratio_cold_over_warm`` (cold over the median of
        the warm runs that succeeded; None if the cold one failed or no warm one succeeded),
        ``said_compiling`` (cold first) and, if any failed, ``errors`` (run -> the last line
        of its stderr).
    """
    runs = [_run_timed(argv, env, cwd) for _ in range(1 + warm)]
    names = ["cold"] + [f"warm {i + 1}" for i in range(warm)]
    ok = [r["wall_s"] for r in runs[1:] if r["returncode"] == 0]
    cold_ok = runs[0]["returncode"] == 0
    res: dict[str, Any] = {
        "cold_s": runs[0]["wall_s"],
        "warm_s": [r["wall_s"] for r in runs[1:]],
        "ratio_cold_over_warm": runs[0]["wall_s"] / statistics.median(ok) if ok and cold_ok else None,
        "said_compiling": [r["said_compiling"] for r in runs],
    }
    errors = {name: r["error"] for name, r in zip(names, runs) if r["returncode"] != 0}
    if errors:
        res["errors"] = errors
    return res


def _child_env() -> dict:
    """This environment, with the folder this ``scara_mj`` was imported from first on
    ``PYTHONPATH`` (a checkout run as ``python -m`` from its folder is found by the working
    folder, which the children do not share), unless it is a site-packages folder already."""
    root = str(Path(__file__).resolve().parents[2])
    sites = {str(Path(p).resolve()) for p in [*site.getsitepackages(), site.getusersitepackages()]}
    path = os.environ.get("PYTHONPATH")
    if root not in sites:
        path = os.pathsep.join(p for p in (root, path) if p)
    return {**os.environ, "PYTHONPATH": path} if path else dict(os.environ)


def _fresh_cache(tmp: Path, name: str, base: dict) -> tuple[dict, bool]:
    """A new numba cache folder under ``tmp``: the environment for it, and whether it is empty."""
    d = tmp / f"numba_cache_{name}"
    d.mkdir()
    return {**base, "NUMBA_CACHE_DIR": str(d)}, not any(d.iterdir())


def _plugin_first_run(tmp: Path, env: dict) -> dict:
    """The example plug-in's scenario (its compiled ``PluginLaw`` kernel) in ``env``'s numba
    cache, which holds the package's kernels already: first (the plug-in compiles), then warm.

    The example is installed as its README says (``pip install``: its controller and trajectory
    type are entry points), from a copy, into a folder under ``tmp`` put on ``PYTHONPATH``.

    Returns
    -------
    dict
        ``command``, ``first_s``, ``warm_s``, ``first_minus_warm_s`` (None if one failed),
        ``said_compiling`` and, for failures, ``errors``; or ``skipped`` (no example beside
        the package: a checkout only) or ``error`` (its install failed).
    """
    example = Path(__file__).resolve().parents[2] / "examples" / "scara_mj_plugin_example"
    if not (example / "pyproject.toml").is_file():
        return {"skipped": "no examples/scara_mj_plugin_example beside the package (a checkout has it)"}
    src, target = tmp / "plugin_src", tmp / "plugin_site"
    shutil.copytree(example, src, ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info"))
    pip = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation"]
    inst = _run_timed([*pip, "--target", str(target), str(src)], env, tmp, timeout=600.0)
    if inst["returncode"] != 0:
        return {"error": f"pip install of the example failed: {inst['error']}"}
    env = {**env, "PYTHONPATH": os.pathsep.join(p for p in (str(target), env.get("PYTHONPATH")) if p)}
    scen = src / "scenarios" / "feedforward_circle.toml"
    argv = [*_CLI, "simulate", str(scen), "--out", str(tmp / "plugin"), "--no-progress"]
    r = _cold_then_warm(argv, env, tmp, warm=1)
    ok = r["ratio_cold_over_warm"] is not None
    res = {
        "command": "scara-mj simulate examples/scara_mj_plugin_example/scenarios/feedforward_circle.toml"
        " --out <tmp>/plugin --no-progress (the example pip-installed into <tmp>, on PYTHONPATH)",
        "first_s": r["cold_s"],
        "warm_s": r["warm_s"][0],
        "first_minus_warm_s": r["cold_s"] - r["warm_s"][0] if ok else None,
        "said_compiling": r["said_compiling"],
    }
    if "errors" in r:
        res["errors"] = {k.replace("cold", "first"): v for k, v in r["errors"].items()}
    return res


def bench_cold_start(quick: bool = False) -> dict:
    """The first-run cost a new user pays: commands in fresh processes, each first with an
    empty numba cache (``NUMBA_CACHE_DIR``, folders under a temporary one removed at the
    end), then warm with the cache it filled, as ratios cold / warm of wall times.

    Parameters
    ----------
    quick : bool
        Skip the demo (the longest of them).

    Returns
    -------
    dict
        ``simulate`` (``scara-mj simulate paper_path``), ``python_api`` (``run`` of it from
        Python), ``demo`` (``scara-mj demo`` rendering, figures skipped; or ``skipped``), each
        with ``cold_s``, ``warm_s``, ``ratio_cold_over_warm`` (see :func:`_cold_then_warm`);
        ``plugin`` (the example plug-in's first run with the package's kernels cached, see
        :func:`_plugin_first_run`); ``commands``; ``numba_cache_dir_was_empty`` (every cold
        run's); ``cpu_count``; ``loadavg_before`` and ``loadavg_after`` (1, 5, 15 min).
    """
    load0 = list(os.getloadavg())
    base = _child_env()
    res: dict[str, Any] = {"cpu_count": os.cpu_count(), "loadavg_before": load0}
    empty = []
    with tempfile.TemporaryDirectory(prefix="scara_cold_") as t:
        tmp = Path(t)
        sim = ["simulate", "paper_path", "--out", "<tmp>/a", "--no-progress"]
        demo = ["demo", "--no-progress", "--no-figures", "--profile", "fast", "--out", "<tmp>/demo"]
        res["commands"] = {
            "simulate": "scara-mj " + " ".join(sim),
            "python_api": f'python -c "{_API_CODE}"',
            "demo": "scara-mj " + " ".join(demo),
        }

        def argv(args):
            return [*_CLI, *(a.replace("<tmp>", t) for a in args)]

        env, was_empty = _fresh_cache(tmp, "cli", base)
        empty.append(was_empty)
        res["simulate"] = _cold_then_warm(argv(sim), env, tmp)
        res["plugin"] = _plugin_first_run(tmp, env)  # in the cache the simulate runs filled
        res["commands"]["plugin"] = res["plugin"].get("command")
        env_api, was_empty = _fresh_cache(tmp, "api", base)
        empty.append(was_empty)
        res["python_api"] = _cold_then_warm([sys.executable, "-c", _API_CODE], env_api, tmp)
        if quick:
            res["demo"] = {"skipped": "quick"}
        else:
            env_demo, was_empty = _fresh_cache(tmp, "demo", base)
            empty.append(was_empty)
            res["demo"] = _cold_then_warm(argv(demo), env_demo, tmp)
    res["numba_cache_dir_was_empty"] = all(empty)
    res["loadavg_after"] = list(os.getloadavg())
    return res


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
    """Run the benchmarks of this module in one process and write the JSON ``out``.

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
