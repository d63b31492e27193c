"""Closed-form dynamics against MuJoCo (the independent truth) and against mechanics.

Tolerances: relative error <= 1e-9 in the 2-norm (vectors) / Frobenius norm (matrices);
A correct model agrees with MuJoCo to ~1e-15, so 1e-9 leaves no room for a wrong term.
"""

import mujoco
import numpy as np
import pytest

from scara_mj.model import dynamics as dyn
from scara_mj.model.mjcf import build_model
from scara_mj.model.params import PRESETS, preset, random_params
from scara_mj.model.validate import QUANTITIES, cross_validate, sample_state

TOL = 1e-9


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_match_mujoco(name):
    rep = cross_validate(preset(name), samples=200, seed=1)
    assert rep.ok, rep.table()


def test_many_random_parameter_sets_match_mujoco():
    # 12 random sets (random gravity directions and payloads) x 200 states each.
    rep = cross_validate(samples=12 * 200, seed=7, random_sets=12)
    assert rep.param_sets == 12 and rep.samples == 2400
    for q in QUANTITIES:
        assert rep.max_rel[q] <= TOL, (q, rep.table())


def test_payload_and_tilted_gravity_direct():
    p = preset("paper").with_payload(0.3).replace(gravity=(3.0, -4.0, -8.0))
    m = build_model(p)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, qd, qdd, _ = sample_state(p, rng)
        d.qpos[:], d.qvel[:] = q, qd
        mujoco.mj_forward(m, d)
        M = np.zeros((3, 3))
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(dyn.mass_matrix(p, q), M, rtol=TOL, atol=1e-15)
        np.testing.assert_allclose(dyn.bias_force(p, q, qd), d.qfrc_bias, rtol=TOL, atol=1e-13)
        # With tilted gravity the hinges are loaded (what the paper's eq. 22 describes).
        assert abs(dyn.gravity_vector(p, q)[0]) > 0


def test_horizontal_scara_hinges_feel_no_gravity():
    p = preset("paper")
    for q in np.random.default_rng(1).uniform(p.lower, p.upper, (50, 3)):
        g = dyn.gravity_vector(p, q)
        assert g[0] == 0.0 and g[1] == 0.0
        assert g[2] == pytest.approx(-p.quill_mass * 9.81, rel=1e-15)


@pytest.mark.parametrize("seed", range(4))
def test_mass_matrix_spd_and_skew_property(seed):
    rng = np.random.default_rng(seed)
    p = random_params(rng)
    for _ in range(200):
        q, qd, _, _ = sample_state(p, rng)
        M = dyn.mass_matrix(p, q)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        # dM/dt by central differences along the motion, independent of mass_matrix_dot.
        h = 1e-6
        Mdot_fd = (dyn.mass_matrix(p, q + h * qd) - dyn.mass_matrix(p, q - h * qd)) / (2 * h)
        np.testing.assert_allclose(dyn.mass_matrix_dot(p, q, qd), Mdot_fd, rtol=1e-7, atol=1e-9 * np.abs(M).max())
        N = dyn.mass_matrix_dot(p, q, qd) - 2 * dyn.coriolis_matrix(p, q, qd)
        assert np.abs(N + N.T).max() <= 1e-14 * max(1.0, np.abs(N).max())


def test_forward_inverse_round_trip():
    p = random_params(np.random.default_rng(5))
    rng = np.random.default_rng(6)
    for _ in range(100):
        q, qd, qdd, _ = sample_state(p, rng)
        tau = dyn.inverse_dynamics(p, q, qd, qdd)
        np.testing.assert_allclose(dyn.forward_dynamics(p, q, qd, tau), qdd, rtol=1e-10, atol=1e-10)


def test_unforced_undamped_rollout_conserves_analytic_energy():
    # Springs on (conservative), damping off, no actuation, RK4 at 0.1 ms for 1 s.
    p = random_params(np.random.default_rng(11)).replace(
        damping=(0.0, 0.0, 0.0), theta1_range=(-3.14, 3.14), theta2_range=(-3.14, 3.14)
    )
    m = build_model(p, timestep=1e-4, integrator="RK4")
    m.jnt_limited[:] = 0  # no limit impulses in a free rollout
    d = mujoco.MjData(m)
    d.qpos[:] = [0.2, 0.5, 0.5 * p.d3_range[1]]
    d.qvel[:] = [2.0, -3.0, 0.05]
    mujoco.mj_forward(m, d)
    E = []
    for _ in range(10000):
        mujoco.mj_step(m, d)
        E.append(dyn.potential_energy(p, d.qpos) + dyn.kinetic_energy(p, d.qpos, d.qvel))
    E = np.array(E)
    scale = max(abs(E[0]), dyn.kinetic_energy(p, d.qpos, d.qvel))
    drift = np.abs(E - E[0]).max() / scale
    assert drift < 1e-8, drift
    # The same model with damping loses energy: the check can fail.
    m.dof_damping[:] = 0.05
    d2 = mujoco.MjData(m)
    d2.qpos[:], d2.qvel[:] = [0.2, 0.5, 0.5 * p.d3_range[1]], [2.0, -3.0, 0.05]
    mujoco.mj_forward(m, d2)
    E0 = dyn.potential_energy(p, d2.qpos) + dyn.kinetic_energy(p, d2.qpos, d2.qvel)
    for _ in range(2000):
        mujoco.mj_step(m, d2)
    assert E0 - (dyn.potential_energy(p, d2.qpos) + dyn.kinetic_energy(p, d2.qpos, d2.qvel)) > 1e-6


def test_the_model_a_controller_gets_has_inverse_and_forward_dynamics():
    # What a plug-in author writing a feedforward uses: model.inverse is MuJoCo's
    # qfrc_inverse (mj_inverse), model.forward its inverse map.
    import mujoco

    from scara_mj.model.dynamics import AnalyticModel
    from scara_mj.model.mjcf import build_model
    from scara_mj.model.params import preset

    p = preset("realistic").with_payload(0.05)
    m, d = build_model(p), None
    d = mujoco.MjData(m)
    model = AnalyticModel(p)
    rng = np.random.default_rng(4)
    for _ in range(10):
        q, qd, qdd = rng.uniform(p.lower, p.upper), rng.normal(size=3), rng.normal(size=3)
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        tau = model.inverse(q, qd, qdd)
        np.testing.assert_allclose(tau, d.qfrc_inverse, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(model.forward(q, qd, tau), qdd, rtol=1e-10, atol=1e-11)
