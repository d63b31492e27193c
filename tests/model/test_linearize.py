"""The analytic linearisation against MuJoCo's own finite-difference transition Jacobians,
against python-control's LQR, and against the SDC pair at the paper's fixed point."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from scara_mj.control.controllers import LQRController
from scara_mj.control.controllers.sdc import sdc_coupled
from scara_mj.model.dynamics import AnalyticModel
from scara_mj.model.linearize import dynamics_jacobians, holding_force, linearize, statespace
from scara_mj.model.mjcf import build_model
from scara_mj.model.params import preset, random_params

control = pytest.importorskip("control")


def _euler_map(params, q, qd, tau, h):
    """MuJoCo's Euler step as a map of (q, qd, u), linearised from the analytic pieces:
    v+ = v + h (M + h D)^-1 f (damping implicit, as MuJoCo integrates it), q+ = q + h v+."""
    J = dynamics_jacobians(params, q, qd, tau)
    D = np.diag(params.damping)
    Mh_inv = np.linalg.inv(J["M"] + h * D)
    a = Mh_inv @ J["f"]
    da_dq = Mh_inv @ J["df_dq"]
    da_dq[:, 1] -= Mh_inv @ J["dM_dtheta2"] @ a
    da_dqd = Mh_inv @ J["df_dqd"]
    Ev = np.hstack([h * da_dq, np.eye(3) + h * da_dqd])
    Eq = np.hstack([np.eye(3), np.zeros((3, 3))]) + h * Ev
    return np.vstack([Eq, Ev]), np.vstack([h * h * Mh_inv, h * Mh_inv])


@pytest.mark.parametrize("damped", [False, True])
def test_against_mujoco_transition_fd(damped):
    rng = np.random.default_rng(11 + damped)
    worst = 0.0
    for _ in range(8):
        p = random_params(rng).replace(frictionloss=(0.0, 0.0, 0.0))
        if not damped:
            p = p.replace(damping=(0.0, 0.0, 0.0))
        m = build_model(p, integrator="Euler")
        d = mujoco.MjData(m)
        q, qd = rng.uniform(p.lower + 0.05, p.upper - 0.05), rng.normal(size=3)
        tau = rng.uniform(-0.5, 0.5, 3) * np.array(p.force_limits)
        d.qpos[:], d.qvel[:], d.ctrl[:] = q, qd, tau
        mujoco.mj_forward(m, d)
        Ad, Bd = np.zeros((6, 6)), np.zeros((6, 3))
        mujoco.mjd_transitionFD(m, d, 1e-6, True, Ad, Bd, None, None)
        if not damped:
            # Undamped, MuJoCo's Euler is the plain semi-implicit step: convert (A, B) directly.
            A, B = linearize(p, q, qd, tau)
            h = m.opt.timestep
            Ev = np.hstack([np.zeros((3, 3)), np.eye(3)]) + h * A[3:]
            Ad2 = np.vstack([np.hstack([np.eye(3), np.zeros((3, 3))]) + h * Ev, Ev])
            Bd2 = np.vstack([h * h * B[3:], h * B[3:]])
        else:
            Ad2, Bd2 = _euler_map(p, q, qd, tau, m.opt.timestep)
        worst = max(worst, np.abs(Ad2 - Ad).max() / np.abs(Ad).max(), np.abs(Bd2 - Bd).max() / np.abs(Bd).max())
    assert worst <= 1e-6, worst


def test_lqr_on_the_statespace_is_the_projects_lqr_gain():
    p = preset("realistic")
    goal = np.array([0.4, 0.8, 0.1])
    sys = statespace(p, goal)
    c = LQRController(goal=goal)
    c.reset(AnalyticModel(p), 1e-3)
    K, _, _ = control.lqr(sys.A, sys.B, c.Q, c.R)
    np.testing.assert_allclose(K, c.K, rtol=1e-8, atol=1e-10 * np.abs(c.K).max())
    assert sys.ninputs == 3 and sys.nstates == 6 and sys.state_labels[2] == "d3"


def test_at_the_paper_fixed_point_it_is_the_sdc_pair():
    p = preset("paper")
    q_fp = np.array([np.pi / 3, np.pi / 6, 0.15])
    A, B = linearize(p, q_fp)  # at rest, holding force
    As, Bs = sdc_coupled(AnalyticModel(p), q_fp, np.zeros(3))
    np.testing.assert_allclose(A, As, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(B, Bs, rtol=1e-12, atol=0)
    # With gravity along -z only the quill needs a holding force: m3 g against the spring.
    np.testing.assert_allclose(holding_force(p, q_fp), [0.0, 0.0, -p.quill_mass * 9.81 + 0.15 * 0.15], atol=1e-12)


def test_bad_operating_points_are_refused():
    with pytest.raises(ValueError, match="q = "):
        linearize(preset("paper"), [0.0, 1.0])
    with pytest.raises(ValueError, match="tau = "):
        linearize(preset("paper"), [0.0, 1.0, 0.1], tau=[0.0, np.nan, 0.0])
