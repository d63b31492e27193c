"""Time-optimal path timing (TOPP-RA) under velocity, acceleration and force limits, the
limit-scaled quintic on the same path, the standard cycle and its repeatability.

Independent truths: the closed-form bang-bang time of a force-limited vertical quill move;
toppra's own joint-torque constraint on a path it can handle (no damping); the closed-form
inverse dynamics (``dynamics.inverse_dynamics``, not the regressor the planner uses) for the
limit check; MuJoCo for tracking.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_mj.control.time_optimal import (
    LIMIT_NAMES,
    BlendedPath,
    DriveLimits,
    TimeOptimal,
    timed_legs,
)
from scara_mj.control.trajectory import PlanError, Trajectory
from scara_mj.model import dynamics as dyn
from scara_mj.model.kinematics import tool_position
from scara_mj.model.params import preset
from scara_mj.scenarios import scenario_path
from scara_mj.sim.scenario import ScenarioError, check_scenario, load_scenario, run_scenario, scenario_from_dict
from scara_mj.studies.cycle import ACROSS, LIFT, cycle_legs, cycle_points, iso_repeatability, repeatability

IND = preset("industrial")
VEL = (7.5, 12.0, 1.1)


@pytest.fixture(scope="module")
def loaded_legs():
    p = IND.with_payload(1.0)
    return p, cycle_legs(p, DriveLimits(velocity=VEL, margin=0.2))


def test_limits_hold_densely_by_the_closed_form_and_one_is_active_almost_always(loaded_legs):
    p, legs = loaded_legs
    for seg in legs:
        planned = seg.planned
        ts = np.linspace(0.0, seg.duration, 3001)
        q, qd, qdd = seg.sample_many(ts)
        tau = np.array([dyn.inverse_dynamics(p, *row) for row in zip(q, qd, qdd)])
        ratios = np.abs(np.hstack([qd, qdd, tau])) / planned
        assert ratios.max() <= 1.0 + 1e-9
        # at least one limit within 2 % of its planned value at almost every instant
        active = np.mean(ratios.max(axis=1) >= 0.98)
        assert active >= 0.85, active
        assert seg.active_fraction >= 0.85
        # rest to rest, on the path's end points
        assert np.allclose(qd[[0, -1]], 0.0, atol=1e-12)
        assert np.allclose(q[-1], seg.qf, atol=1e-12)


def test_force_limited_quill_move_matches_the_bang_bang_closed_form():
    # Only d3 moves, no damping or spring: m qdd = tau + m g (d3 positive down) with |tau| <= F.
    p = preset("paper").replace(stiffness=(0.0, 0.0, 0.0), damping=(0.0, 0.0, 0.0)).with_payload(0.2)
    m, g = p.quill_mass + p.payload_mass, 9.81
    F = p.force_limits[2] * 0.8
    h = 0.1
    path = BlendedPath([[0.3, 0.6, 0.05], [0.3, 0.6, 0.05 + h]], params=p)
    seg = TimeOptimal(p, path, DriveLimits(margin=0.2), grid=2000)
    a1, a2 = (F + m * g) / m, (F - m * g) / m  # down: gravity helps, then brakes against it
    v = math.sqrt(2 * h * a1 * a2 / (a1 + a2))
    T = v / a1 + v / a2
    assert seg.duration == pytest.approx(T, rel=2e-3)
    up = TimeOptimal(
        p, BlendedPath([[0.3, 0.6, 0.05 + h], [0.3, 0.6, 0.05]], params=p), DriveLimits(margin=0.2), grid=2000
    )
    assert up.duration == pytest.approx(T, rel=2e-3)  # the same two phases in the other order


def test_our_force_constraint_reproduces_toppras_joint_torque_constraint():
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    p = preset("paper").with_payload(0.1)  # spring on d3, no damping: toppra's form applies
    path = BlendedPath([[0.0, 0.4, 0.02], [1.2, -0.3, 0.12], [1.5, 0.5, 0.05]], 0.6, params=p)
    ours = TimeOptimal(p, path, DriveLimits(velocity=(3.0, 3.0, 0.5), margin=0.1), grid=300)
    lim = 0.9 * np.asarray(p.force_limits)
    tc = constraint.JointTorqueConstraint(
        lambda q, qd, qdd: dyn.inverse_dynamics(p, q, qd, qdd),
        np.vstack([-lim, lim]).T,
        np.zeros(3),
        discretization_scheme=constraint.DiscretizationType.Interpolation,
    )
    vc = constraint.JointVelocityConstraint(
        np.vstack([-0.9 * np.array([3.0, 3.0, 0.5]), 0.9 * np.array([3.0, 3.0, 0.5])]).T
    )
    inst = algo.TOPPRA([vc, tc], path, gridpoints=ours.grid, solver_wrapper="seidel")
    _, sd, _ = inst.compute_parameterization(0.0, 0.0)
    assert ours.tightened > 0.99
    # same grid, same problem: the same velocity profile up to our final tightening
    assert (
        np.max(np.abs(ours.sd - sd * math.sqrt(ours.tightened))) <= 2e-3 * sd.max()
        or np.max(np.abs(ours.sd - sd)) <= 2e-3 * sd.max()
    )
    assert toppra is not None


def test_time_optimal_beats_the_limit_scaled_quintic_and_a_payload_slows_it():
    lim = DriveLimits(velocity=VEL, margin=0.2)
    times = {}
    for m in (0.0, 1.0):
        p = IND.with_payload(m)
        opt, qnt = cycle_legs(p, lim), cycle_legs(p, lim, "quintic")
        for a, b in zip(opt, qnt):
            assert np.allclose(a.qf, b.qf)  # the same path
            r = b.limit_ratios(np.linspace(0, b.duration, 2001))
            assert r.max() <= 1.0 + 1e-9 and r.max() > 0.999  # the quintic is scaled to touch a limit
        t_opt, t_q = sum(s.duration for s in opt), sum(s.duration for s in qnt)
        assert t_q / t_opt > 1.5
        times[m] = t_opt
    assert times[1.0] > times[0.0]


def test_tracked_in_mujoco_within_the_margin(loaded_legs):
    from scara_mj.studies.cycle import _tracking

    p, legs = loaded_legs
    m, log = _tracking(p, legs)
    assert m["saturated_fraction"] == 0.0
    assert max(m["peak_force_over_limit"]) < 1.0  # the feedback fits in the 20 % left
    assert max(m["peak_velocity_over_limit"]) < 1.0
    assert m["max_tool_error_mm"] < 2.0 and m["final_error_mm"] < 0.01
    # the log says which limit is active along the path
    code = log.diagnostics["active_limit"]
    assert set(np.unique(code)) - {0} and log.meta["limit_names"] == list(LIMIT_NAMES)
    assert m["plan_limits"]["active_fraction"] > 0.85


def test_shipped_standard_cycle_scenario_follows_the_cycle_geometry():
    sc = load_scenario(scenario_path("standard_cycle"))
    p = sc.params
    qa, qau, qbu, qb = cycle_points(p)
    pts = np.array([sc.trajectory["q0"], *sc.trajectory["points"]])
    assert np.allclose(pts, [qa, qau, qbu, qb, qbu, qau, qa], atol=1e-12)
    a, b = tool_position(p, qa), tool_position(p, qb)
    assert np.linalg.norm(b - a) == pytest.approx(ACROSS, abs=1e-12)
    assert tool_position(p, qau)[2] - a[2] == pytest.approx(LIFT, abs=1e-12)
    log, metrics = run_scenario(sc.with_sim(duration=0.8))
    assert metrics["saturated_fraction"] == 0.0
    assert metrics["plan_limits"]["active_fraction"] > 0.85
    assert metrics["plan_limits"]["peak_plan_ratio"] <= 1.0 + 1e-9


def test_a_scenario_can_ask_for_the_quintic_on_the_same_path():
    sc = load_scenario(scenario_path("standard_cycle"))
    raw = dict(sc.raw)
    raw["trajectory"] = {**raw["trajectory"], "timing": "quintic"}
    from scara_mj.sim.scenario import scenario_trajectory

    tq, _ = scenario_trajectory(scenario_from_dict(raw, source="q.toml"))
    to, _ = scenario_trajectory(sc)
    assert tq.duration > 1.5 * to.duration


def test_pick_and_place_with_time_optimal_timing_is_faster_and_places_the_box():
    sc = load_scenario(scenario_path("pick_and_place"))
    raw = dict(sc.raw)
    raw["world"] = {**raw["world"], "objects": raw["world"]["objects"][:1], "timing": "time_optimal"}
    fast = scenario_from_dict(raw, source="to.toml")
    raw_q = dict(raw)
    raw_q["world"] = {**raw["world"], "timing": "quintic"}
    slow = scenario_from_dict(raw_q, source="q.toml")
    from scara_mj.sim.worlds.pickplace import world_from_scenario

    plan_fast, plan_slow = world_from_scenario(fast).plan(), world_from_scenario(slow).plan()
    assert plan_fast.duration < plan_slow.duration
    log, metrics = run_scenario(fast)
    assert metrics["objects"][0]["placed"]
    assert metrics["plan_limits"]["peak_plan_ratio"] <= 1.0 + 1e-9


# ---- refusals ------------------------------------------------------------------------------------
@pytest.mark.parametrize("margin", [0.0, 1.0, 1.5, -0.1, "0.2", True, math.nan])
def test_margin_outside_the_open_unit_interval_is_refused(margin):
    with pytest.raises(PlanError, match="margin"):
        DriveLimits(margin=margin)


@pytest.mark.parametrize("vel", [(0.0, 1.0, 1.0), (1.0, -2.0, 1.0), (1.0, 1.0), (1.0, math.inf, 1.0), "fast"])
def test_bad_velocity_limits_are_refused_by_name(vel):
    with pytest.raises(PlanError, match="velocity_limits"):
        DriveLimits(velocity=vel)


def test_limits_too_low_name_the_segment_and_the_limit():
    p = IND.with_payload(1.0).replace(force_limits=(40.0, 15.0, 15.0))  # quill holds 1.5 kg: 14.7 N > 12 N
    with pytest.raises(
        PlanError,
        match=r"segment 'cycle\[0\]': holding the path needs d3 force 14\.7.*over the 12 N that its force limit "
        r"15 N leaves with margin 0\.2",
    ):
        cycle_legs(p, DriveLimits(velocity=VEL, margin=0.2))


def test_unreachable_via_point_is_refused_naming_the_segment():
    q0 = np.array([0.0, 1.0, 0.05])
    with pytest.raises(PlanError, match=r"segment 'reach'.*out of reach"):
        timed_legs(
            IND,
            [tool_position(IND, q0), [0.5, 0.0, 0.1]],
            DriveLimits(velocity=VEL),
            space="tool",
            q_start=q0,
            label="reach",
        )


def test_a_path_leaving_the_joint_range_is_refused():
    with pytest.raises(PlanError, match=r"segment 'wide'.*leaves the theta1 range"):
        timed_legs(IND, [[0.0, 0.5, 0.05], [3.0, 0.5, 0.05]], DriveLimits(velocity=VEL), label="wide")


def test_scenario_refusals_name_the_key():
    sc = load_scenario(scenario_path("standard_cycle"))
    for change, pattern in (
        ({"margin": 1.2}, r"\[trajectory\] margin = 1\.2: must lie in \(0, 1\)"),
        ({"velocity_limits": [1.0, 0.0, 1.0]}, r"velocity_limits = \[1\.0, 0\.0, 1\.0\]: entries must be > 0"),
        ({"blend": 2.0}, r"blend = 2\.0: must lie in \[0, 1\]"),
        ({"timing": "slow"}, r"timing = 'slow': choose one of time_optimal, quintic"),
    ):
        raw = dict(sc.raw)
        raw["trajectory"] = {**raw["trajectory"], **change}
        with pytest.raises(ScenarioError, match=pattern):
            check_scenario(scenario_from_dict(raw, source="bad.toml"))
    pp = load_scenario(scenario_path("pick_and_place"))
    raw = dict(pp.raw)
    raw["world"] = {**raw["world"], "margin": 0.3}
    with pytest.raises(ScenarioError, match="margin: only with timing = 'time_optimal'"):
        scenario_from_dict(raw, source="pp.toml")
        check_scenario(scenario_from_dict(raw, source="pp.toml"))


# ---- repeatability ----------------------------------------------------------------------------
def test_iso_repeatability_closed_forms():
    a = 2e-6
    pts = np.array([[a, 0, 0], [-a, 0, 0], [0, a, 0], [0, -a, 0]]) + [0.1, 0.2, 0.3]
    r = iso_repeatability(pts)
    assert r["l_mean_m"] == pytest.approx(a, rel=1e-12) and r["S_l_m"] == pytest.approx(0.0, abs=1e-18)
    assert r["RP_m"] == pytest.approx(a, rel=1e-12)
    rng = np.random.default_rng(3)
    P = rng.normal(size=(30, 3))
    l = np.linalg.norm(P - P.mean(axis=0), axis=1)
    assert iso_repeatability(P)["RP_m"] == pytest.approx(
        l.mean() + 3 * math.sqrt(np.sum((l - l.mean()) ** 2) / 29), rel=1e-12
    )


def test_repeatability_is_deterministic_for_a_seed_and_small(loaded_legs):
    p, legs = loaded_legs
    r1, at1 = repeatability(p, legs, cycles=5, seed=4)
    r2, at2 = repeatability(p, legs, cycles=5, seed=4)
    r3, _ = repeatability(p, legs, cycles=5, seed=5)
    assert np.array_equal(at1, at2) and r1 == r2
    assert r3["B"]["RP_m"] != r1["B"]["RP_m"]
    assert 0 < r1["B"]["RP_m"] < 2e-5  # microns: noise of one encoder count
    assert np.linalg.norm(np.array(r1["B"]["barycentre_m"]) - tool_position(p, legs[0].qf)) < 1e-5
    with pytest.raises(ValueError, match="cycles = 1"):
        repeatability(p, legs, cycles=1)


def test_trajectory_limit_activity_is_none_without_limit_timed_segments():
    from scara_mj.control.trajectory import Quintic

    assert Trajectory([Quintic([0, 0, 0], [0.1, 0.1, 0.01], 1.0)]).limit_activity([0.1, 0.5]) is None


@pytest.mark.parametrize("controller", ["computed_torque", "lqr"])
def test_other_built_ins_track_the_time_optimal_cycle_within_the_limits(controller):
    sc = load_scenario(scenario_path("standard_cycle")).with_controller(controller)
    log, m = run_scenario(sc)
    assert m["saturated_fraction"] == 0.0
    assert max(m["max_error_rad_rad_m"]) < 0.01
    assert all(f < lim for f, lim in zip(m["peak_force_Nm_Nm_N"], sc.params.force_limits))


def test_a_tool_space_path_keeps_the_tool_on_its_straight_lines():
    q0 = np.array([-0.6, 1.2, 0.05])
    a = tool_position(IND, q0)
    b, c = a + [-0.06, 0.08, 0.0], a + [-0.06, 0.08, -0.04]
    seg = timed_legs(IND, [a, b, c], DriveLimits(velocity=VEL), space="tool", q_start=q0, label="lines")
    assert len(seg) == 2  # blend 0: a stop at the corner
    for s, (p0, p1) in zip(seg, ((a, b), (b, c))):
        q, qd, _ = s.sample_many(np.linspace(0.0, s.duration, 400))
        pts = np.array([tool_position(IND, x) for x in q])
        u = (p1 - p0) / np.linalg.norm(p1 - p0)
        off = (pts - p0) - ((pts - p0) @ u)[:, None] * u[None, :]
        assert np.abs(off).max() < 1e-9  # on the line, by inverse kinematics
        assert np.linalg.norm(pts[-1] - p1) < 1e-9
        assert s.limit_ratios(np.linspace(0.0, s.duration, 2001)).max() <= 1 + 1e-9


def test_grid_out_of_range_is_refused():
    path = BlendedPath([[0.0, 0.5, 0.05], [0.5, 0.5, 0.05]], params=IND)
    with pytest.raises(PlanError, match="grid = 5"):
        TimeOptimal(IND, path, DriveLimits(velocity=VEL), grid=5)


def test_cycle_command_writes_its_results_and_exits_0(tmp_path, capsys):
    import json

    from scara_mj.apps.cli import main

    out = tmp_path / "cycle"
    assert main(["cycle", "--out", str(out), "--payloads", "0,1", "--cycles", "3", "--no-progress"]) == 0
    r = json.loads((out / "cycle.json").read_text())
    assert [row["payload_kg"] for row in r["payloads"]] == [0.0, 1.0]
    assert all(row["quintic_over_optimal"] > 1.5 for row in r["payloads"])
    assert r["repeatability"]["cycles"] == 3 and (out / "cycle_profiles.png").exists()
    assert "forces within the limits under tracking, every payload: yes" in capsys.readouterr().out
    assert main(["cycle", "--out", str(tmp_path / "bad"), "--margin", "1.0"]) == 2
    assert not (tmp_path / "bad").exists()


def test_shipped_time_optimal_pick_and_place_plan_is_shorter_and_within_limits():
    from scara_mj.control.time_optimal import TimeOptimal as TO
    from scara_mj.sim.worlds.pickplace import world_from_scenario

    fast = world_from_scenario(load_scenario(scenario_path("pick_and_place_time_optimal"))).plan()
    slow = world_from_scenario(load_scenario(scenario_path("pick_and_place"))).plan()
    assert fast.duration < 0.92 * slow.duration
    moves = [s for s in fast.segments if isinstance(s, TO)]
    assert len(moves) == 18
    for s in moves:  # each with the parameters it was planned for (payload on board)
        ts = np.linspace(0.0, s.duration, 400)
        q, qd, qdd = s.sample_many(ts)
        tau = np.array([dyn.inverse_dynamics(s.params, *row) for row in zip(q, qd, qdd)])
        assert (np.abs(np.hstack([qd, qdd, tau])) / s.planned).max() <= 1 + 1e-9, s.label
    assert any(s.params.payload_mass > 0 for s in moves) and any(s.params.payload_mass == 0 for s in moves)


def test_lift_adds_the_vertical_retreat_and_approach_and_gives_the_cycle_path():
    sc = load_scenario(scenario_path("standard_cycle"))
    qa, qau, qbu, qb = cycle_points(sc.params)
    raw = dict(sc.raw)
    raw["trajectory"] = {
        **raw["trajectory"],
        "q0": [float(x) for x in qa],
        "points": [[float(x) for x in qb]],
        "lift": LIFT,
    }
    from scara_mj.sim.scenario import scenario_trajectory

    traj, _ = scenario_trajectory(scenario_from_dict(raw, source="lift.toml"))
    seg = traj.segments[0]
    assert len(traj.segments) == 1
    np.testing.assert_allclose(seg.path.points, [qa, qau, qbu, qb], atol=1e-12)
    legs = cycle_legs(sc.params, seg.limits)
    assert seg.duration == pytest.approx(legs[0].duration, rel=1e-9)
    with pytest.raises(ScenarioError, match="lift = -0.01: must be >= 0"):
        raw["trajectory"]["lift"] = -0.01
        scenario_from_dict(raw, source="lift.toml")
