"""The benchmark's correctness outputs (not its timings, which are never asserted)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from scara_mj.studies.bench import bench_gain, bench_model


def test_bench_gain_reports_certified_gains():
    g = bench_gain(n=120)
    assert g["max_relative_residual_fast"] <= 1e-9
    assert g["max_gain_rel_error_vs_scipy"] <= 1e-8
    assert g["fallbacks_to_scipy"] == 0 and g["calls"] == 120
    seq = g["fast_in_compiled_sequence"]
    assert seq["completed"] == seq["of"] == 120  # no state needed the reference
    for key in ("fast", "scipy_solve_continuous_are"):
        assert g[key]["n"] == 120 and g[key]["median_us"] > 0 and g[key]["p99_us"] >= g[key]["median_us"]


def test_bench_model_times_all_three_paths():
    m = bench_model(n=200)
    for key in ("analytic_M_plus_bias", "analytic_fused_terms", "mujoco_fwdPosition_fullM_rne"):
        assert m[key]["n"] == 200 and m[key]["median_us"] > 0


def test_bench_plugin_law_runs_the_plugin_and_the_builtin_pd_to_the_same_trajectory():
    """The part's plug-in (the bench's fixture, the built-in PD's law written as a plug-in) and
    the built-in PD, both in the compiled engine, give the same joints (the same law, two
    implementations: to rounding)."""
    from scara_mj.studies.bench import bench_plugin_law

    r = bench_plugin_law(repeat=1, seconds=0.5)
    assert r["engines"] == ["compiled", "compiled"]
    assert r["max_joint_difference"] <= 1e-12
    assert len(r["runs"]["plugin"]) == len(r["runs"]["builtin"]) == 1


def test_the_bench_package_keeps_the_names_it_had():
    """Every name of the bench's API, and the shared timing helpers, importable from
    ``scara_mj.studies.bench`` as when it was one module; the helpers still compute."""
    import numpy as np

    import scara_mj.studies.bench as bench

    for name in bench.__all__:
        assert callable(getattr(bench, name)) or name == "BENCH_PARTS", name
    s = bench._stats(np.array([3.0, 1.0, 2.0]))
    # the 99th percentile of 1, 2, 3 interpolated linearly: 2 + 0.98 (3 - 2)
    assert s["median_us"] == 2.0 and s["p99_us"] == pytest.approx(2.98, rel=1e-15) and s["n"] == 3
    seen = []
    us = bench._timeit(seen.append, 4, repeat=2)
    assert seen == [0, 1, 2, 3, 0, 1, 2, 3] and us.shape == (8,) and np.all(us >= 0.0)


def test_bench_planning_times_the_leg_it_plans():
    from scara_mj.studies.bench import bench_planning

    r = bench_planning(repeat=1)
    assert r["solves"] >= 2 and r["grid_points"] == 401
    assert 0.2 < r["leg_duration_s"] < 0.5
    assert r["plan_ms"] > 0 and r["toppra_joint_torque_one_solve_ms"] > 0 and r["quintic_bisection_ms"] > 0


def test_bench_vector_env_replays_the_episodes_it_timed():
    """The vector-environment part runs end to end (the sub-environments' logs are read after
    a sync: they are kept lazily) and reports every figure, for both action modes."""
    from scara_mj.studies.bench import bench_vector_env

    r = bench_vector_env(num_envs=4, steps=20)
    for mode in ("torque", "residual"):
        m = r[mode]
        assert m["state_storage"] == "state rows"
        for key in ("vector_us_per_step", "sync_vector_env_us_per_step", "batch_physics_floor_us_per_step",
                    "vector_reset_all_ms", "with_resets_over_floor"):  # fmt: skip
            assert m[key] > 0.0, key


def test_bench_sweep_batches_give_the_rows_of_single_samples():
    from scara_mj.studies.bench import bench_sweep

    r = bench_sweep(samples=3)
    assert r["rows_identical"] is True and r["physics_steps_per_sample"] == 5000


def test_bench_mujoco_timers_measures_both_ways_and_puts_the_timer_back():
    from scara_mj.sim.mujoco_timer import timers_state
    from scara_mj.studies.bench import bench_mujoco_timers

    before = timers_state()  # "on" with MuJoCo 4.0's bindings
    r = bench_mujoco_timers(repeat=1, steps=200)
    assert all(r[k] > 0 for k in ("mj_step_us_timers_on", "mj_step_us_timers_off", "paper_path_run_s_timers_off"))
    assert timers_state() == before


# ---- issue 33, item 12: a part that fails loses no other part; an installed package has it all --
def test_a_part_that_fails_loses_none_of_the_others(tmp_path, monkeypatch, capsys):
    """The issue's case: a part raising after minutes of others wrote nothing. Now the others'
    results are written, the failed part is named with its error, and the exit code says so."""
    import scara_mj.studies.bench as bench
    from scara_mj.apps import cli

    why = "sweep file '/x/site-packages/sweeps/robustness_random.toml' does not exist"

    def broken(n):
        raise ValueError(why)

    monkeypatch.setattr(bench, "bench_gain", broken)
    out = tmp_path / "bench.json"
    code = cli.main(["bench", "--quick", "--no-progress", "--parts", "sdre_gain,model_eval", "--out", str(out)])
    cap = capsys.readouterr()
    assert code == 1
    r = json.loads(out.read_text())
    assert r["parts"] == ["sdre_gain", "model_eval"] and r["quick"] is True
    assert r["failed_parts"] == {"sdre_gain": f"ValueError: {why}"}
    assert "sdre_gain" not in r and r["model_eval"]["analytic_M_plus_bias"]["n"] == 1000  # quick: 1000 states
    assert f"bench: part sdre_gain failed: ValueError: {why}" in cap.err.splitlines()
    assert cap.err.strip().splitlines()[-1] == (
        f"scara-mj bench: 1 of 2 parts failed: sdre_gain (ValueError: {why}); the others' results are in {out}"
    )
    assert f"sdre_gain: FAILED: ValueError: {why}" in cap.out and "analytic M + bias [us]" in cap.out


def test_an_interrupted_bench_keeps_the_parts_it_measured(tmp_path, monkeypatch):
    import scara_mj.studies.bench as bench

    def interrupted(repeat):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "bench_planning", interrupted)
    out = tmp_path / "bench.json"
    with pytest.raises(KeyboardInterrupt):
        bench.run_bench(out, quick=True, parts=["planning", "model_eval"])  # run in the bench's order
    r = json.loads(out.read_text())
    assert r["parts"] == ["model_eval", "planning"] and "model_eval" in r and "planning" not in r


def test_an_unknown_part_is_refused_before_anything_runs(tmp_path):
    from scara_mj.studies.bench import BENCH_PARTS, run_bench

    with pytest.raises(ValueError, match=r"parts: 'swep': not a part of the bench; its parts: sdre_gain, "):
        run_bench(tmp_path / "b.json", parts=["model_eval", "swep"])
    with pytest.raises(ValueError, match="parts: none named"):
        run_bench(tmp_path / "b.json", parts=[])
    with pytest.raises(ValueError, match="parts: 'memory' named twice; name each part once"):
        run_bench(tmp_path / "b.json", parts=["memory", "model_eval", "memory"])
    assert not (tmp_path / "b.json").exists() and "sweep" in BENCH_PARTS


@pytest.mark.parametrize("given", ["memory,", "memory,,model_eval", ",memory", " , "])
def test_a_parts_list_with_an_empty_name_is_refused_in_one_line(tmp_path, given):
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "scara_mj.apps.cli", "bench", "--parts", given, "--out", str(tmp_path / "b.json")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 2 and r.stderr.strip() == (
        f"scara-mj bench: error: --parts {given!r}: an empty name between commas; e.g. --parts sweep,memory"
    )
    assert not (tmp_path / "b.json").exists()


_PROBE = r"""
import json, os, sys
from pathlib import Path

opened = []


def hook(event, args):
    if event == "open" and isinstance(args[0], (str, os.PathLike)) and str(args[0]).endswith(".toml"):
        opened.append(os.path.realpath(args[0]))


import scara_mj
import scara_mj.studies.bench as bench
import scara_mj.studies.sweep as sweep
from scara_mj.scenarios import resolve_scenario
from scara_mj.sim.scenario import load_scenario, paper_scenarios


class Stop(Exception):
    pass


def stop(*args, **kwargs):
    raise Stop


sweep.run_samples = stop  # the bench's sweep part up to its first run: every file it reads is read by then
sys.addaudithook(hook)
errors = []
try:
    bench.bench_sweep(2)
except Stop:
    pass
except Exception as e:
    errors.append(f"bench_sweep: {type(e).__name__}: {e}")
try:
    from scara_mj.scenarios import resolve_sweep, shipped_sweeps
except ImportError as e:
    errors.append(f"no shipped sweeps: {e}")
    resolve_sweep, shipped_sweeps = None, lambda: []
for name in shipped_sweeps():  # as `scara-mj sweep NAME` loads them
    spec = sweep.load_sweep(resolve_sweep(name))
    load_scenario(spec.scenario)
load_scenario(resolve_scenario("pick_and_place"))  # the demo's scenario
paper_scenarios()  # the demo's and compare's experiments
print(json.dumps({
    "package": os.path.realpath(Path(scara_mj.__file__).parent),
    "sweeps": shipped_sweeps(),
    "opened": opened,
    "errors": errors,
}))
"""


def test_the_bench_and_sweep_find_their_files_in_an_installed_package(tmp_path):
    """A real non-editable install (pip, no build isolation, into a folder), run from a folder
    that is not the checkout: every scenario and sweep file the bench's sweep part, the shipped
    sweeps and the demo's scenarios read lies inside the installed package (the bench looked
    for ../../sweeps/robustness_random.toml beside the package: there in a checkout only)."""
    root = Path(__file__).resolve().parents[2]
    src = tmp_path / "src"  # a copy: a build in the checkout would leave build/ and *.egg-info there
    src.mkdir()
    for f in ("pyproject.toml", "README.md"):
        shutil.copy(root / f, src / f)
    shutil.copytree(root / "scara_mj", src / "scara_mj", ignore=shutil.ignore_patterns("__pycache__"))
    site = tmp_path / "site"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--target",
         str(site), str(src)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    r = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, cwd=work, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    pkg = Path(got["package"])
    assert pkg == (site / "scara_mj").resolve()  # the installed copy, not the checkout
    assert got["errors"] == []
    assert {"payload_mismatch", "robustness_random"} <= set(got["sweeps"])
    opened = [Path(p) for p in got["opened"]]
    assert pkg / "scenarios" / "sweeps" / "robustness_random.toml" in opened
    assert pkg / "scenarios" / "pick_and_place.toml" in opened
    outside = [str(p) for p in opened if not p.is_relative_to(pkg)]
    assert outside == []


# ---- issue 38: the first run a new user pays, cold against warm ---------------------------------
def test_the_cold_start_part_takes_its_ratios_from_the_runs_it_timed(monkeypatch):
    """The part's shape and arithmetic, with the child processes faked (fixed wall times, no
    timing measured): cold / median(warm) per command, the plug-in's first run minus its warm
    one, a failed run named by its stderr's last line and left out of the median, every cold
    run in an empty numba cache of its own (the plug-in in the simulate runs' one), all of
    them removed at the end."""
    import scara_mj.studies.bench as bench
    import scara_mj.studies.bench.cold_start as cold_start

    times = {"simulate": [20.0, 2.0, 4.0], "plugin": [5.0, 3.5], "api": [12.0, 3.0, 5.0], "demo": [30.0, 6.0, 10.0]}
    calls = []

    def fake(argv, env, cwd, timeout=1800.0):
        kind = ("pip" if "pip" in argv else "api" if "-c" in argv else "demo" if "demo" in argv
                else "plugin" if any(a.endswith("feedforward_circle.toml") for a in argv) else "simulate")  # fmt: skip
        cache = Path(env["NUMBA_CACHE_DIR"])
        calls.append((kind, cache, env["PYTHONPATH"], cache.is_dir() and not any(cache.iterdir())))
        if kind == "pip":
            return {"wall_s": 1.0, "returncode": 0, "said_compiling": False}
        if kind == "api" and len([c for c in calls if c[0] == "api"]) == 3:  # the second warm run fails
            return {"wall_s": 0.5, "returncode": 1, "said_compiling": False, "error": "ValueError: boom"}
        n = len([c for c in calls if c[0] == kind]) - 1
        return {"wall_s": times[kind][n], "returncode": 0, "said_compiling": n == 0}

    monkeypatch.setattr(cold_start, "_run_timed", fake)  # the part's module: what it calls
    r = bench.bench_cold_start(quick=False)
    assert r["simulate"]["cold_s"] == 20.0 and r["simulate"]["warm_s"] == [2.0, 4.0]
    assert r["simulate"]["ratio_cold_over_warm"] == pytest.approx(20.0 / 3.0, rel=1e-15)
    assert r["simulate"]["said_compiling"] == [True, False, False] and "errors" not in r["simulate"]
    assert r["python_api"]["ratio_cold_over_warm"] == pytest.approx(4.0, rel=1e-15)  # the failed run left out
    assert r["python_api"]["errors"] == {"warm 2": "ValueError: boom"}
    assert r["demo"]["ratio_cold_over_warm"] == pytest.approx(30.0 / 8.0, rel=1e-15)
    pl = r["plugin"]
    assert (pl["first_s"], pl["warm_s"]) == (5.0, 3.5) and pl["first_minus_warm_s"] == pytest.approx(1.5, rel=1e-15)
    assert r["numba_cache_dir_was_empty"] is True and r["cpu_count"] == os.cpu_count()
    assert len(r["loadavg_before"]) == len(r["loadavg_after"]) == 3
    assert set(r["commands"]) == {"simulate", "python_api", "demo", "plugin"}
    kinds = [c[0] for c in calls]
    assert kinds == ["simulate"] * 3 + ["pip"] + ["plugin"] * 2 + ["api"] * 3 + ["demo"] * 3
    cache = {k: {c[1] for c in calls if c[0] == k} for k in set(kinds)}
    assert all(len(v) == 1 for v in cache.values())
    assert cache["plugin"] == cache["simulate"] and len(cache["simulate"] | cache["api"] | cache["demo"]) == 3
    assert [c[3] for c in calls if c[0] in ("simulate", "api", "demo")][::3] == [True, True, True]  # cold: empty
    assert all(str(next(iter(cache["pip"])).parent / "plugin_site") in c[2] for c in calls if c[0] == "plugin")
    assert not any(c[1].exists() for c in calls)  # the temporary folder is gone

    calls.clear()
    quick = bench.bench_cold_start(quick=True)
    assert quick["demo"] == {"skipped": "quick"} and "demo" not in [c[0] for c in calls]
    assert quick["numba_cache_dir_was_empty"] is True


def test_the_cold_start_part_is_printed_in_the_bench_report():
    from scara_mj.outputs.report import format_bench

    run = {"cold_s": 20.0, "warm_s": [2.0, 4.0], "ratio_cold_over_warm": 20 / 3, "said_compiling": [True, False, False]}
    part = {
        "cpu_count": 2, "loadavg_before": [1.5, 1.0, 0.5], "loadavg_after": [2.5, 1.2, 0.6],
        "numba_cache_dir_was_empty": True, "simulate": run, "python_api": {**run, "errors": {"warm 1": "boom"}},
        "demo": {"skipped": "quick"}, "commands": {},
        "plugin": {"first_s": 5.0, "warm_s": 3.5, "first_minus_warm_s": 1.5, "said_compiling": [True, False]},
    }  # fmt: skip
    versions = {k: "x" for k in ("cpu_count", "machine", "python", "numpy", "scipy", "mujoco", "numba")}
    text = format_bench({"versions": versions, "cold_start": part, "bench_wall_s": 1.0})
    assert "scara-mj simulate paper_path: cold 20.0 s, warm 3.0 s (2.0-4.0), cold / warm 6.7" in text
    assert "python API run(paper_path): cold 20.0 s, warm 3.0 s (2.0-4.0), cold / warm 6.7; failed: warm 1: boom" in (
        text
    )
    assert "scara-mj demo --no-figures: skipped (quick)" in text
    assert "plug-in law (package kernels cached): first 5.0 s, warm 3.5 s, first - warm 1.5 s" in text
