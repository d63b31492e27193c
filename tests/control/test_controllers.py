import math
import sys
import textwrap

import numpy as np
import pytest
import scipy.linalg as sla

from scara_mj.control.controllers import SDREController, available_controllers, make_controller
from scara_mj.control.controllers.sdc import sdc_coupled
from scara_mj.control.riccati import CareStats, care_residual, is_controllable, lqr_gain, solve_care
from scara_mj.control.trajectory import Hold, Quintic, Trajectory
from scara_mj.model.dynamics import AnalyticModel
from scara_mj.model.params import preset
from scara_mj.sim import ControllerError, simulate
from scara_mj.sim.scenario import load_scenario, run, scenario_from_dict

P = preset("paper")
M = AnalyticModel(P)
Q6 = np.diag([9, 9, 1e4, 0.01, 0.01, 1.0])
R3 = np.eye(3)


def test_builtins_registered():
    names = available_controllers()
    for n in ("sdre", "lqr", "computed_torque", "pd"):
        assert names[n] == "builtin"
    with pytest.raises(ValueError, match="unknown"):
        make_controller("nope")
    with pytest.raises(ValueError, match="unknown setting.*'q_weight'"):
        make_controller("sdre", q_weight=[1, 1, 1])
    with pytest.raises(ValueError, match="r_weights"):
        make_controller("sdre", r_weights=[1, 0, 1])


def _states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(P.lower, P.upper), rng.uniform(-4, 4, 3) * [1, 1, 0.2]


def test_newton_care_matches_scipy_along_states():
    P_prev = None
    stats = CareStats()
    for q, qd in _states(200):
        A, B = sdc_coupled(M, q, qd)
        Pref = sla.solve_continuous_are(A, B, Q6, R3)
        Pn = solve_care(A, B, Q6, R3, method="newton", P0=P_prev if P_prev is not None else Pref, stats=stats)
        assert care_residual(A, B, Q6, R3, Pn) <= 1e-9
        np.testing.assert_allclose(Pn, Pn.T, rtol=0, atol=1e-12 * np.abs(Pn).max())
        assert np.linalg.eigvalsh(Pn).min() > 0
        K, Kref = np.linalg.solve(R3, B.T @ Pn), np.linalg.solve(R3, B.T @ Pref)
        assert np.linalg.norm(K - Kref) <= 1e-8 * np.linalg.norm(Kref)
        assert np.linalg.eigvals(A - B @ K).real.max() < 0  # closed loop Hurwitz
        P_prev = Pn
    assert stats.calls == 200


def test_newton_falls_back_on_a_bad_start():
    q, qd = np.array([0.3, 0.2, 0.1]), np.array([1.0, -1.0, 0.0])
    A, B = sdc_coupled(M, q, qd)
    stats = CareStats()
    Pbad = -np.eye(6)  # not stabilising
    Pn = solve_care(A, B, Q6, R3, method="newton", P0=Pbad, stats=stats)
    assert stats.fallbacks == 1
    np.testing.assert_allclose(Pn, sla.solve_continuous_are(A, B, Q6, R3), rtol=1e-9)


def test_sdre_gain_at_goal_equals_lqr_of_linearisation():
    goal = np.array([math.pi / 3, math.pi / 6, 0.15])
    c = SDREController(solver="scipy")
    c.reset(M, 1e-3)
    K_sdre = c.gain(goal, np.zeros(3))

    # Independent linearisation: Jacobian of the closed-loop error dynamics by finite
    # differences of the analytic forward dynamics at the goal (rest).
    def f(x, v):
        q, qd = goal + x[:3], x[3:]
        tau_ff = M.G(q) - M.passive(goal, np.zeros(3))  # feedforward at rest
        return np.concatenate([qd, M.forward(q, qd, tau_ff + v)])

    h = 1e-7
    A = np.column_stack([(f(h * e, np.zeros(3)) - f(-h * e, np.zeros(3))) / (2 * h) for e in np.eye(6)])
    B = np.column_stack([(f(np.zeros(6), h * e) - f(np.zeros(6), -h * e)) / (2 * h) for e in np.eye(3)])
    K_lin, _ = lqr_gain(A, B, Q6, R3)
    np.testing.assert_allclose(K_sdre, K_lin, rtol=1e-6, atol=1e-6 * np.abs(K_lin).max())
    lqr = make_controller("lqr")
    lqr.reset(M, 1e-3)
    lqr.set_goal(goal)
    np.testing.assert_allclose(lqr.K, K_sdre, rtol=1e-12, atol=1e-12)


def test_controllability_loss_falls_back_to_last_pair():
    # An SDC that loses controllability whenever theta1 > 0.5: B's columns collapse.
    def lossy_sdc(model, q, qd):
        A, B = sdc_coupled(model, q, qd)
        if q[0] > 0.5:
            B = B.copy()
            B[3:, :] = 0.0
            B[3, 0] = 1e-30
        return A, B

    A_bad, B_bad = lossy_sdc(M, np.array([0.6, 0, 0]), np.zeros(3))
    assert not is_controllable(A_bad, B_bad)
    assert is_controllable(*sdc_coupled(M, np.zeros(3), np.zeros(3)))
    c = SDREController(sdc=lossy_sdc)
    traj = Trajectory([Quintic([0, 0, 0.05], [1.0, 0.3, 0.05], 1.0)])
    log = simulate(P, c, traj, duration=1.5)
    fb = log.diagnostics["sdre_fallbacks"]
    crossed = log.q[:, 0] > 0.5
    assert crossed.any() and fb[-1] == crossed.sum()  # every uncontrollable step fell back
    assert np.all(np.isfinite(log.tau))
    assert np.abs(log.q[-1] - log.q_ref[-1]).max() < 1e-3  # and the run still converged


def test_paper_structure_two_loops_runs():
    c = make_controller("sdre", structure="paper")
    c.reset(M, 1e-3)
    K = c.gain(np.array([0.3, 0.4, 0.1]), np.array([0.5, 0.1, 0.0]))
    assert K.shape == (3, 6)
    assert np.all(K[:2, [2, 5]] == 0) and np.all(K[2, [0, 1, 3, 4]] == 0)  # decoupled link 3
    sc = load_scenario("scenarios/paper_fixed_point.toml").with_controller("sdre", {"structure": "paper"})
    log = run(sc)
    assert np.abs(log.q[-1] - log.q_ref[-1]).max() < 1e-3


def test_bad_controller_outputs_stop_with_named_error_and_keep_log():
    class Bad:
        name = "bad_one"

        def reset(self, model, dt):
            self.n = 0

        def __call__(self, t, q, qd, ref):
            self.n += 1
            return np.zeros(3) if self.n < 50 else np.array([0.0, np.nan, 0.0])

    traj = Trajectory([Hold([0, 0, 0.1], 1.0)])
    with pytest.raises(ControllerError, match=r"'bad_one'.*non-finite.*t = 0\.049") as e:
        simulate(P, Bad(), traj)
    assert len(e.value.log) == 49

    class Shape(Bad):
        def __call__(self, t, q, qd, ref):
            return np.zeros(2)

    with pytest.raises(ControllerError, match=r"shape \(2,\)"):
        simulate(P, Shape(), traj)


def test_integral_action_removes_unmodelled_payload_error():
    plant_params = P.with_payload(0.1)  # the controller thinks there is none
    traj = Trajectory([Hold([0.5, 0.5, 0.1], 3.0)])
    kw = dict(duration=3.0, q0=[0.5, 0.5, 0.1], controller_model=AnalyticModel(P))
    plain = simulate(plant_params, make_controller("sdre"), traj, **kw)
    integ = simulate(plant_params, make_controller("sdre", integral=True), traj, **kw)
    assert abs(plain.q[-1, 2] - 0.1) > 5e-5  # gravity on the unknown payload sags the quill
    assert abs(integ.q[-1, 2] - 0.1) < 1e-5
    pd_i = simulate(plant_params, make_controller("pd", integral=True), traj, **kw)
    assert abs(pd_i.q[-1, 2] - 0.1) < 1e-4


EXTERNAL = textwrap.dedent('''
    import numpy as np
    class HoldStill:
        """A tiny external controller: PD with gravity compensation, written by a user."""
        def __init__(self, kp=5.0, kd=0.5):
            self.kp, self.kd = kp, kd
        def reset(self, model, dt):
            self.model = model
        def __call__(self, t, q, qd, ref):
            k = np.array([self.kp, self.kp, 100 * self.kp])
            return k * (ref.q - q) + 0.1 * k * (ref.qd - qd) + self.model.G(q)
''')


def test_external_controller_via_entry_point(tmp_path, monkeypatch):
    # Install a minimal distribution the way pip lays one out: the module plus a
    # .dist-info with entry_points.txt, on sys.path.
    (tmp_path / "my_ctrl_pkg.py").write_text(EXTERNAL)
    di = tmp_path / "my_ctrl_pkg-0.1.dist-info"
    di.mkdir()
    (di / "METADATA").write_text("Metadata-Version: 2.1\nName: my-ctrl-pkg\nVersion: 0.1\n")
    (di / "entry_points.txt").write_text("[scara_mj.controllers]\nhold_still = my_ctrl_pkg:HoldStill\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert available_controllers()["hold_still"] == "my_ctrl_pkg:HoldStill"
    sc = scenario_from_dict(
        {
            "controller": {"name": "hold_still", "settings": {"kp": 8.0}},
            "trajectory": {"type": "quintic", "q0": [0, 0, 0.05], "qf": [0.3, 0.2, 0.08], "duration": 1.0},
            "sim": {"duration": 2.0},
        }
    )
    log = run(sc)
    assert log.meta["controller"] == "HoldStill"
    assert np.abs(log.q[-1] - [0.3, 0.2, 0.08]).max() < 5e-3
    # and as a "module:Class" string
    c = make_controller("my_ctrl_pkg:HoldStill", kd=0.3)
    assert c.kd == 0.3
    sys.modules.pop("my_ctrl_pkg", None)
