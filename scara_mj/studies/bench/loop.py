"""The bench's closed-loop parts: ``closed_loop`` (real-time factors of the pick-and-place),
``mujoco_timers`` (MuJoCo's step timers on and off) and ``plugin_law`` (a plug-in's compiled
law against the built-in PD's)."""

from __future__ import annotations

import statistics
import time
from typing import Any

import mujoco
import numpy as np

from ...control.controllers import make_controller
from ...model.mjcf import build_model
from ...model.params import preset
from ...scenarios import scenario_path
from ...sim.scenario import load_scenario, run, scenario_world

__all__ = ["bench_loop", "bench_mujoco_timers", "bench_plugin_law"]


def bench_loop(repeat: int = 3) -> dict:
    """Real-time factor of the paper's pick-and-place, control at 1 kHz, in two physics
    set-ups: as shipped (``pick_and_place.toml``: RK4 at 2 kHz, every body awake) and fast
    (``pick_and_place_fast.toml``: implicitfast at 2 kHz, MuJoCo sleeping). Per set-up:
    SDRE and PD in the compiled loop (median of ``repeat``), SDRE with the fast kernel in
    the Python loop, and (fast set-up) SDRE with integral action (9 states) in both loops and
    SDRE with scipy's solver in the Python loop."""
    # Compile / load the loop from the cache outside the timings.
    run(load_scenario(scenario_path("pick_and_place_fast")), controller=make_controller("pd"), duration=0.05)

    def rtf(sc, ctrl_factory, reps, engine):
        vals, log = [], None
        ok = True
        for _ in range(reps):
            log = run(sc, controller=ctrl_factory(), engine=engine)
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


def bench_mujoco_timers(repeat: int = 5, steps: int = 4000) -> dict:
    """MuJoCo's step timers (the callback the Python bindings install, see
    :mod:`scara_mj.sim.mujoco_timer`): ``mj_step`` of the arm (``models/scara.xml``) with them
    as shipped and switched off, alternately, and the paper's SDRE run (``paper_path``, the
    compiled loop) both ways; medians of ``repeat``. The other parts run with them as
    shipped; the command line's simulating commands run without."""
    from ...sim.mujoco_timer import timers_off

    m = build_model(preset("paper"))
    d = mujoco.MjData(m)

    def step_us():
        mujoco.mj_resetData(m, d)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, steps)
        return (time.perf_counter() - t0) / steps * 1e6

    sc = load_scenario(scenario_path("paper_path"))
    run(sc)  # compiled kernels loaded

    def run_s():
        t0 = time.perf_counter()
        run(sc)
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


def bench_plugin_law(repeat: int = 3, seconds: float = 4.0) -> dict:
    """A plug-in's compiled law against the built-in PD's, in the same run: the pi/6 path for
    ``seconds`` under PD + gravity written as a plug-in
    (:class:`~scara_mj.studies.bench.plugin_fixture.PluginPD`: a
    :class:`~scara_mj.control.plugin_law.PluginLaw` kernel, called by the compiled engine
    through a function pointer) and under the built-in PD (law data the
    engine knows); real-time factors (median of ``repeat``), their ratio, and the largest
    joint difference between the two (the same law: it must be 0 to rounding)."""
    # Imported here: its kernel compiles (or loads) when the module is imported, which only
    # this part needs; a bench of other parts, or one refused for its options, compiles none.
    from ...sim.core import Simulation
    from .plugin_fixture import PluginPD

    traj_sc = load_scenario(scenario_path("paper_path"))
    params = traj_sc.params

    plan = scenario_world(traj_sc).plan()

    def run(ctrl):
        return Simulation(params, ctrl, plan, duration=seconds, engine="compiled").run()

    run(PluginPD()), run(make_controller("pd"))  # compile / load outside the timings
    rtf: dict[str, list[float]] = {"plugin": [], "builtin": []}
    logs = {}
    for _ in range(repeat):
        for key, factory in (("plugin", PluginPD), ("builtin", lambda: make_controller("pd"))):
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
