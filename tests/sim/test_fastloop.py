"""The compiled engine against the Python loop (the reference), the pieces it relies on
against independent truths, and MuJoCo sleeping in the pick-and-place scene.

Engine equivalence tolerances: the two engines evaluate the same laws with the same
floating-point operations except for the order of a few sums (feedforward, M v), so
states agree to ~1e-14; the bounds below (1e-11 on q, 1e-9 relative on forces) leave room
for that drift to grow over thousands of steps, and stay far below any physical effect.
"""

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from scara_mj.control.controllers import make_controller
from scara_mj.control.sdre_kernel import lyap_structured
from scara_mj.control.trajectory import CartesianLine, Hold, Quintic, Trajectory
from scara_mj.model.drives import pololu_37d_drives, with_drives
from scara_mj.model.dynamics import AnalyticModel
from scara_mj.model.params import preset
from scara_mj.sim import AnalyticPlant, ControllerError, MujocoPlant, simulate
from scara_mj.sim.engine import first_step_at as _first_step_at
from scara_mj.sim.plants import MotorPlant
from scara_mj.sim.scenario import load_scenario, run, scenario_from_dict
from scara_mj.sim.worlds.pickplace import world_from_scenario

P = preset("paper")
TRAJ = Trajectory(
    [
        Quintic([0.0, 0.3, 0.02], [1.2, -0.9, 0.2], 1.2),
        Hold([1.2, -0.9, 0.2], 0.2),
        Quintic([1.2, -0.9, 0.2], [0.4, 0.8, 0.05], 0.8),
    ]
)


def _pair(ctrl_factory, **kw):
    runs = {}
    for engine in ("python", "compiled"):
        plant = MujocoPlant(P, physics_rate=kw.pop("physics_rate", 2000.0), integrator=kw.pop("integrator", "RK4"))
        runs[engine] = simulate(P, ctrl_factory(), TRAJ, duration=2.5, plant=plant, engine=engine, **kw)
    return runs["python"], runs["compiled"]


def _assert_same(a, b):
    assert a.meta["engine"] == "python" and b.meta["engine"] == "compiled"
    assert len(a) == len(b)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.q_ref, b.q_ref)  # same reference, bit for bit
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(b.qd, a.qd, rtol=0, atol=1e-9)
    scale = np.abs(a.tau_cmd).max()
    np.testing.assert_allclose(b.tau_cmd, a.tau_cmd, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(b.tool, a.tool, rtol=0, atol=1e-11)
    np.testing.assert_array_equal(a.saturated, b.saturated)
    assert set(a.diagnostics) == set(b.diagnostics)
    for k in a.diagnostics:
        np.testing.assert_array_equal(a.diagnostics[k], b.diagnostics[k])


@pytest.mark.parametrize(
    "name, kw",
    [
        ("pd", {}),
        ("pd", {"integral": True}),
        ("computed_torque", {}),
        ("computed_torque", {"integral": True}),
        ("lqr", {}),
        ("lqr", {"integral": True}),
        ("lqr", {"feedforward": False}),
        ("sdre", {}),
        ("sdre", {"feedforward": False}),
        ("sdre", {"integral": True}),
    ],
)
def test_compiled_engine_equals_python_loop(name, kw):
    a, b = _pair(lambda: make_controller(name, **kw))
    _assert_same(a, b)
    # The comparison can fail: a different gain is visibly different.
    other = simulate(P, make_controller("pd", kp=(5.0, 4.0, 150.0)), TRAJ, duration=2.5, engine="compiled")
    assert np.abs(other.q - a.q).max() > 1e-6


def test_engines_agree_with_noise_delay_and_saturation():
    # Same seed: the compiled engine draws the noise in blocks in the order the Python loop
    # draws it per step; a 2-step delay and a force limit that saturates.
    weak = P.replace(force_limits=(0.05, 0.02, 30.0))
    runs = {}
    for engine in ("python", "compiled"):
        runs[engine] = simulate(
            weak,
            make_controller("sdre"),
            TRAJ,
            duration=2.5,
            engine=engine,
            seed=7,
            noise_std=(1e-4, 1e-4, 1e-5),
            velocity_noise_std=(1e-3, 1e-3, 1e-4),
            delay_steps=2,
        )
    a, b = runs["python"], runs["compiled"]
    assert a.saturated.any()
    _assert_same(a, b)
    c = simulate(
        weak,
        make_controller("sdre"),
        TRAJ,
        duration=2.5,
        engine="compiled",
        seed=8,
        noise_std=(1e-4, 1e-4, 1e-5),
        velocity_noise_std=(1e-3, 1e-3, 1e-4),
        delay_steps=2,
    )
    assert np.abs(c.q - b.q).max() > 0  # another seed, another run


def test_kernel_fallbacks_hand_over_to_python_and_back():
    # A controllability threshold that marks part of the theta2 range uncontrollable: the
    # compiled loop must stop there, let the controller reuse the last pair, and go on.
    traj = Trajectory([Quintic([0.0, 2.4, 0.02], [0.5, 0.1, 0.1], 1.5)])

    M = AnalyticModel(P).M
    ratio = lambda t2: np.linalg.det(M([0, t2, 0])[:2, :2]) / (M([0, t2, 0])[0, 0] * M([0, t2, 0])[1, 1])
    tol = ratio(1.2)
    runs = {}
    for engine in ("python", "compiled"):
        runs[engine] = simulate(P, make_controller("sdre", ctrb_tol=tol), traj, duration=2.0, engine=engine)
    a, b = runs["python"], runs["compiled"]
    assert a.diagnostics["sdre_uncontrollable"][-1] > 100  # the hand-over happened many times
    _assert_same(a, b)


def test_newton_failures_hand_over_identically():
    # One Newton iteration allowed: every step that needs two fails the residual check in
    # the compiled loop, goes to Python, fails there the same way (the kernel restores the
    # warm start on failure) and is solved by scipy. Both loops must count the same.
    def ctrl():
        c = make_controller("sdre")
        c.KERNEL_MAX_ITER = 1
        return c

    a, b = _pair(ctrl)
    assert a.diagnostics["care_fallbacks"][-1] > 50
    _assert_same(a, b)


def test_compiled_engine_refuses_with_reasons_and_auto_falls_back():
    class Custom:
        def reset(self, model, dt):
            pass

        def __call__(self, t, q, qd, ref):
            return np.zeros(3)

    with pytest.raises(ValueError, match="offers no compiled law"):
        simulate(P, Custom(), TRAJ, duration=0.1, engine="compiled")
    with pytest.raises(ValueError, match="only MujocoPlant"):
        simulate(P, make_controller("pd"), TRAJ, duration=0.1, plant=AnalyticPlant(P), engine="compiled")
    with pytest.raises(ValueError, match="offers no compiled law"):
        simulate(P, make_controller("sdre", structure="paper"), TRAJ, duration=0.1, engine="compiled")
    with pytest.raises(ValueError, match="next_time"):
        simulate(P, make_controller("pd"), TRAJ, duration=0.1, engine="compiled", hooks=[lambda t, p, c: None])
    drives = pololu_37d_drives()
    pm = with_drives(P, drives)
    with pytest.raises(ValueError, match="MotorPlant"):
        simulate(pm, make_controller("pd"), TRAJ, duration=0.1, plant=MotorPlant(pm, drives), engine="compiled")
    with pytest.raises(ValueError, match="engine = 'fast'"):
        simulate(P, make_controller("pd"), TRAJ, duration=0.1, engine="fast")
    assert simulate(P, Custom(), TRAJ, duration=0.1).meta["engine"] == "python"
    # A subclass that changes the law must not run its parent's compiled law.
    from scara_mj.control.controllers.pd import PDGravityController
    from scara_mj.control.controllers.sdre import SDREController

    class Softer(PDGravityController):
        def __call__(self, t, q, qd, ref):
            return 0.5 * super().__call__(t, q, qd, ref)

    class MyGain(SDREController):
        def gain(self, q, qd):
            return 2.0 * super().gain(q, qd)

    for c in (Softer(), MyGain()):
        assert simulate(P, c, TRAJ, duration=0.1).meta["engine"] == "python"
        with pytest.raises(ValueError, match="offers no compiled law"):
            simulate(P, c, TRAJ, duration=0.1, engine="compiled")
    assert simulate(P, make_controller("pd"), TRAJ, duration=0.1).meta["engine"] == "compiled"


def test_non_finite_command_in_the_compiled_loop_keeps_the_log():
    ctrl = make_controller("pd")
    law_of = ctrl.compiled_law

    def poisoned():
        law = law_of()
        law.kp[0] = math.nan if t_now[0] >= 0.05 else law.kp[0]
        return law

    t_now = [0.0]

    class Clock:  # a hook that stops the compiled loop at 0.05 s
        def __call__(self, t, plant, controller):
            t_now[0] = t

        def next_time(self, t):
            return 0.05 if t < 0.05 else math.inf

    ctrl.compiled_law = poisoned
    with pytest.raises(ControllerError, match="non-finite force") as e:
        simulate(P, ctrl, TRAJ, duration=0.2, engine="compiled", hooks=[Clock()])
    assert len(e.value.log) == 50 and np.all(np.isfinite(e.value.log.q))


@settings(max_examples=300, deadline=None)
@given(tn=st.floats(0.0, 20.0), k_min=st.integers(0, 50), rate=st.sampled_from([100.0, 500.0, 1000.0, 2000.0, 3000.0]))
def test_first_step_at_is_the_python_loops_test(tn, k_min, rate):
    dt = 1.0 / rate
    k = _first_step_at(tn, k_min, dt)
    assert k >= k_min and k * dt >= tn - 1e-12
    assert k == k_min or (k - 1) * dt < tn - 1e-12


def test_logged_tool_is_the_tool_of_the_logged_state():
    # Independent truth: the analytic forward kinematics of the logged q (both engines).
    from scara_mj.model.kinematics import tool_position

    for engine in ("python", "compiled"):
        log = simulate(P, make_controller("sdre"), TRAJ, duration=1.0, engine=engine)
        fk = np.array([tool_position(P, q) for q in log.q])
        np.testing.assert_allclose(log.tool, fk, rtol=0, atol=1e-12)


def test_sample_many_equals_sample_bit_for_bit():
    q_start = np.array([0.1, 1.3, 0.02])
    line = CartesianLine(P, q_start, (0.2, 0.1, 0.08), 0.6)
    q1 = line.sample(0.6)[0]
    tr = Trajectory([Quintic([0.0, 1.3, 0.0], q_start, 0.7), line, Hold(q1, 0.3), Quintic(q1, [0.1, 0.2, 0.03], 0.5)])
    ts = np.arange(0, int((tr.duration + 0.4) * 1000)) * 1e-3
    many = tr.sample_many(ts)
    for j, t in enumerate(ts):
        one = tr.sample(float(t))
        for a, b in zip(many, one):
            assert np.array_equal(a[j], b), t


@pytest.mark.parametrize("blocks", [2, 3])
def test_structured_lyapunov_equals_scipy(blocks):
    # Closed loops of the SDC: block companion [[0, I], [F]] (e, e') or [[0, I, 0], [0, 0, I],
    # [G]] with the integral states (z, e, e').
    from scara_mj.control.sdre_kernel import lyap_structured_integral

    n = 3 * blocks
    solve, m = (lyap_structured, 15) if blocks == 2 else (lyap_structured_integral, 24)
    rng = np.random.default_rng(4 + blocks)
    for _ in range(50):
        Ak = np.zeros((n, n))
        Ak[: n - 3, 3:] = np.eye(n - 3)
        Ak[n - 3 :] = rng.normal(size=(3, n)) * rng.uniform(0.1, 10)
        W = rng.normal(size=(n, n))
        W = W @ W.T + 1e-3 * np.eye(n)
        X = np.zeros((n, n))
        assert solve(Ak, W, np.zeros((m, m)), np.zeros(m), X)
        Xr = sla.solve_continuous_lyapunov(Ak.T, -W)
        np.testing.assert_allclose(X, Xr, rtol=0, atol=1e-10 * np.abs(Xr).max())
        np.testing.assert_array_equal(X, X.T)


def test_raw_mj_step_matches_the_bindings():
    # The compiled loop's mj_step (C symbol, raw pointers) against mujoco.mj_step.
    plant = MujocoPlant(P, physics_rate=2000)
    a = simulate(P, make_controller("pd"), TRAJ, duration=0.3, plant=plant, engine="compiled")
    plant2 = MujocoPlant(P, physics_rate=2000)
    plant2.reset(a.q[0])
    for k in range(len(a)):
        plant2.step(a.tau[k], 1e-3)
    np.testing.assert_array_equal(plant2.d.qpos, plant.d.qpos)
    np.testing.assert_array_equal(plant2.d.qvel, plant.d.qvel)


# ---- MuJoCo sleeping in the pick-and-place scene ------------------------------------------
@pytest.fixture(scope="module")
def fast_runs():
    sc = load_scenario("scenarios/pick_and_place_fast.toml")
    w = world_from_scenario(sc)
    out = {}
    for sleep in (False, True):
        for engine in ("python", "compiled") if sleep else ("compiled",):
            out[(sleep, engine)] = run(sc, world=replace(w, sleep=sleep), engine=engine)
    return out


def test_pick_and_place_engines_agree_with_sleeping_and_events(fast_runs):
    a, b = fast_runs[(True, "python")], fast_runs[(True, "compiled")]
    _assert_same(a, b)
    np.testing.assert_allclose(b.qpos_full, a.qpos_full, rtol=0, atol=1e-9)
    assert [(e["kind"], e["object"], e["t"], e["ok"]) for e in a.events] == [
        (e["kind"], e["object"], e["t"], e["ok"]) for e in b.events
    ]
    assert all(o["placed"] for o in b.meta["objects"])


def test_sleeping_boxes_rest_where_awake_boxes_rest(fast_runs):
    # Sleeping must not change where the boxes end: awake and asleep runs agree to 5 um in
    # height (a box freezing mid-drop at release was off by ~1 mm, one sleeping in its
    # contact's creep by 20 um) and in placement.
    awake, asleep = fast_runs[(False, "compiled")], fast_runs[(True, "compiled")]
    for oa, os_ in zip(awake.meta["objects"], asleep.meta["objects"]):
        assert abs(oa["final_position"][2] - os_["final_position"][2]) < 5e-6
        assert abs(oa["placement_error_m"] - os_["placement_error_m"]) < 5e-6


def test_sleep_with_rk4_is_refused():
    from scara_mj.model.mjcf import mjcf_text

    with pytest.raises(ValueError, match="sleep = True.*RK4"):
        mjcf_text(P, integrator="RK4", sleep=True)
    with pytest.raises(ValueError, match="sleep_tolerance"):
        mjcf_text(P, integrator="implicitfast", sleep=True, sleep_tolerance=0.0)
    with pytest.raises(ValueError, match=r"\[sim\] sleep = true.*RK4"):
        scenario_from_dict(
            {"trajectory": {"type": "hold", "target": [0, 0, 0], "duration": 1.0}, "sim": {"sleep": True}}
        )
    with pytest.raises(ValueError, match=r"\[sim\] engine"):
        scenario_from_dict(
            {"trajectory": {"type": "hold", "target": [0, 0, 0], "duration": 1.0}, "sim": {"engine": "turbo"}}
        )
