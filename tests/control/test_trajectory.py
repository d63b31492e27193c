import math

import numpy as np
import pytest

from scara_mj.control.trajectory import (
    CartesianLine,
    Hold,
    PlanError,
    Quintic,
    Trajectory,
    min_duration,
    quintic_coefficients,
    via_path,
)
from scara_mj.model import dynamics as dyn
from scara_mj.model.kinematics import tool_position
from scara_mj.model.params import preset
from scara_mj.sim.worlds.pickplace import PickPlaceMove, pick_and_place_plan  # the plan belongs to its world

P = preset("paper")


def test_table2_quintic_matches_closed_form():
    # Rest-to-rest quintic: a3 = 10 h / T^3, a4 = -15 h / T^4, a5 = 6 h / T^5 (closed form).
    h, T = math.pi / 6, 2.0
    c = quintic_coefficients([0.0], [0.0], [0.0], [h], [0.0], [0.0], T)[:, 0]
    np.testing.assert_allclose(c, [0, 0, 0, 10 * h / T**3, -15 * h / T**4, 6 * h / T**5], rtol=1e-14, atol=1e-15)
    seg = Quintic([0, 0, 0.05], [h, h, 0.05], T)
    q, qd, qdd = seg.sample(1.0)
    np.testing.assert_allclose(q[:2], h / 2, rtol=1e-14)  # symmetric midpoint
    np.testing.assert_allclose(qd[:2], 15 * h / (8 * T), rtol=1e-14)  # peak velocity
    np.testing.assert_allclose(qdd[:2], 0.0, atol=1e-14)


def test_quintic_general_boundary_conditions():
    rng = np.random.default_rng(0)
    for _ in range(20):
        b = rng.normal(size=(6, 3))
        T = rng.uniform(0.2, 3.0)
        seg = Quintic(b[0], b[3], T, v0=b[1], vf=b[4], a0=b[2], af=b[5])
        for tau, (q, v, a) in ((0.0, b[0:3]), (T, b[3:6])):
            out = seg.sample(tau)
            np.testing.assert_allclose(out[0], q, atol=1e-11)
            np.testing.assert_allclose(out[1], v, atol=1e-10)
            np.testing.assert_allclose(out[2], a, atol=1e-9)
        # derivatives consistent with finite differences
        t, h = 0.37 * T, 1e-6
        np.testing.assert_allclose(
            (seg.sample(t + h)[0] - seg.sample(t - h)[0]) / (2 * h), seg.sample(t)[1], rtol=1e-6, atol=1e-7
        )


def test_via_path_is_c2_continuous():
    pts = [[0, 0.5, 0.02], [0.6, 1.0, 0.1], [1.2, 0.4, 0.05], [0.3, -0.6, 0.12]]
    traj = Trajectory(via_path(pts, [1.0, 1.2, 1.5]))
    for tb in (1.0, 2.2):
        a, b = traj.sample(tb - 1e-9), traj.sample(tb + 1e-9)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, atol=1e-6)
    np.testing.assert_allclose(traj.sample(2.2)[0], pts[2], atol=1e-12)
    np.testing.assert_allclose(traj.sample(99.0)[0], pts[-1], atol=1e-12)
    with pytest.raises(PlanError, match="durations"):
        via_path(pts, [1.0, -1.0, 1.0])


def test_cartesian_line_is_straight_and_consistent():
    q0 = np.array([-0.5, 1.6, 0.1])
    p1 = [0.20, 0.09, 0.15]
    seg = CartesianLine(P, q0, p1, 1.0)
    p0 = tool_position(P, q0)
    d = (np.asarray(p1) - p0) / np.linalg.norm(np.asarray(p1) - p0)
    for tau in np.linspace(0, 1, 21):
        q, qd, qdd = seg.sample(tau)
        r = tool_position(P, q) - p0
        assert np.linalg.norm(r - (r @ d) * d) < 1e-12  # on the line
        h = 1e-6
        if 0 < tau < 1:
            np.testing.assert_allclose((seg.sample(tau + h)[0] - seg.sample(tau - h)[0]) / (2 * h), qd, atol=1e-6)
            np.testing.assert_allclose((seg.sample(tau + h)[1] - seg.sample(tau - h)[1]) / (2 * h), qdd, atol=1e-4)
    np.testing.assert_allclose(tool_position(P, seg.sample(1.0)[0]), p1, atol=1e-12)
    with pytest.raises(PlanError, match="line"):
        CartesianLine(P, q0, [0.5, 0.0, 0.2], 1.0)  # leaves the annulus


def test_min_duration_respects_limits():
    q0, qf = np.zeros(3), np.array([1.0, -0.5, 0.1])
    T = min_duration(P, q0, qf, v_max=(1.0, 1.0, 1.0), a_max=(100, 100, 100), torque_fraction=1.0)
    assert T == pytest.approx(15 / 8 * 1.0, rel=1e-12)  # velocity-bound on joint 1
    seg = Quintic(q0, qf, T)
    peak_v = max(np.abs(seg.sample(t)[1]).max() for t in np.linspace(0, T, 401))
    assert peak_v == pytest.approx(1.0, rel=1e-4)
    # Torque-limited: the result is the shortest T keeping |tau| within 80 % of the limits.
    T2 = min_duration(P, q0, qf, torque_fraction=0.8)
    for TT, ok in ((T2, True), (0.97 * T2, False)):
        s = Quintic(q0, qf, TT)
        r = max(
            np.max(np.abs(dyn.inverse_dynamics(P, *s.sample(t))) / (0.8 * np.array(P.force_limits)))
            for t in np.linspace(0, TT, 101)
        )
        assert (r <= 1.0 + 1e-6) == ok


def test_pick_and_place_plan_structure_and_errors():
    tasks = [PickPlaceMove("a", (0.2, 0.05, 0.03), (0.05, 0.2, 0.03))]
    traj = pick_and_place_plan(P, tasks, [0.0, 0.5, 0.0])
    labels = [s.label for s in traj.segments]
    assert labels == [
        "a: approach",
        "a: descend",
        "a: grasp",
        "a: lift",
        "a: move",
        "a: descend to place",
        "a: release",
        "a: retreat",
        "settle",
    ]
    assert [e.kind for e in traj.events] == ["grasp", "release"]
    tg = traj.events[0].t
    np.testing.assert_allclose(tool_position(P, traj.sample(tg + 0.1)[0]), (0.2, 0.05, 0.03), atol=1e-12)
    tr = traj.events[1].t
    np.testing.assert_allclose(tool_position(P, traj.sample(tr + 0.1)[0]), (0.05, 0.2, 0.03), atol=1e-12)
    with pytest.raises(PlanError, match=r"'b: approach'.*out of reach"):
        pick_and_place_plan(P, [PickPlaceMove("b", (0.5, 0.0, 0.03), (0.1, 0.1, 0.03))], [0, 0.5, 0])
    with pytest.raises(PlanError, match=r"'c: descend to place'.*stroke"):
        pick_and_place_plan(P, [PickPlaceMove("c", (0.2, 0.0, 0.1), (0.1, 0.1, 0.005))], [0, 0.5, 0])


def test_check_ranges_names_segment():
    traj = Trajectory([Hold([0, 0, 0.1], 0.5, "rest"), Quintic([0, 0, 0.1], [0, 3.0, 0.1], 1.0, label="too far")])
    with pytest.raises(PlanError, match="'too far' leaves the theta2 range"):
        traj.check_ranges(P)
