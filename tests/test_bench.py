"""The benchmark's correctness outputs (not its timings, which are never asserted)."""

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
        assert m["backend"] == "state rows"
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
