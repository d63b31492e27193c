"""The bench's ``sweep`` part: sweep samples one by one and batched against the bare physics
floor of their own plant models."""

from __future__ import annotations

import time

import mujoco

from ...scenarios import sweep_path
from ...sim.scenario import load_scenario, scenario_world

__all__ = ["bench_sweep"]


def bench_sweep(samples: int = 48) -> dict:
    """The first ``samples`` of the shipped sweep ``robustness_random`` (three controllers, model
    errors, friction, noise, delay; the pi/6 path): one by one (:func:`run_sample`), and as
    batches (:func:`run_samples`) on 1 thread and on every core; against the bare physics
    floor: MuJoCo's own ``mj_step(nstep=)`` for the same number of RK4 steps on each sample's
    own plant model (its payload body and damping), from rest, in this process, timed before
    and after the runs (the mean; both reported). Per-sample costs in ms, ratios to the floor."""
    from ...sim.batch import thread_count
    from ..sweep import load_sweep, run_sample, run_samples, sample_simulation, sample_specs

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
        pm = sample_simulation(sc, x, spec.duration)[0].plant.m  # the sample's own MuJoCo model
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
