"""General inertial parameters: centres of mass off the links' axes (issue 35).

Truths: MuJoCo (``mj_fullM``, ``qfrc_bias``, ``qfrc_passive``, ``mj_inverse``) on the MJCF of
random off-axis parameters, 1e-12 relative; Pinocchio on the URDF of the same; the on-axis
formula of the closed form as it was (written out here), bit for bit, for every preset; a
central difference of M for the Christoffel structure and of the bias for its Jacobians.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scara_mj.model import closed_form as cf
from scara_mj.model.dynamics import AnalyticModel
from scara_mj.model.params import PRESETS, ScaraParams, load_params, params_toml, preset, random_params
from scara_mj.model.regressor import (
    OFF_AXIS_PARAMETERS,
    PARAMETERS,
    identifiable,
    inverse_dynamics_many,
    parameters,
    regressor,
)
from scara_mj.model.validate import cross_validate


def _on_axis_constants(p: ScaraParams) -> list[float]:
    """The packed constants as the closed form computed them before issue 35 (on the axes)."""
    L1, L2 = p.link1_length, p.link2_length
    m1, m2 = p.link1_mass, p.link2_mass
    m3 = p.quill_mass + p.payload_mass
    Iz3 = p.quill_inertia + p.payload_inertia
    lc1, lc2 = p.link1_com * L1, p.link2_com * L2
    a = p.link1_inertia + m1 * lc1**2 + p.link2_inertia + m2 * (L1**2 + lc2**2) + Iz3 + m3 * (L1**2 + L2**2)
    b = m2 * L1 * lc2 + m3 * L1 * L2
    d = p.link2_inertia + m2 * lc2**2 + Iz3 + m3 * L2**2
    arm = p.armature
    return [
        a + arm[0],
        b,
        d,
        d + arm[1],
        m3 + arm[2],
        m3,
        m1 * lc1 + (m2 + m3) * L1,
        m2 * lc2 + m3 * L2,
        *p.gravity,
        *p.stiffness,
        *p.spring_ref,
        *p.damping,
        *p.frictionloss,
    ]


def _off_axis_sets(n: int, seed: int = 0) -> list[ScaraParams]:
    rng = np.random.default_rng(seed)
    return [random_params(rng, off_axis=True) for _ in range(n)]


def test_on_the_axes_every_constant_and_term_is_the_same_float_as_before():
    rng = np.random.default_rng(5)
    sets = [preset(n) for n in PRESETS] + [preset("industrial").with_payload(1.0, 1e-3)]
    sets += [random_params(rng) for _ in range(5)]
    for p in sets:
        assert (p.link1_com_lateral, p.link2_com_lateral, p.quill_com_x, p.quill_com_y) == (0.0, 0.0, 0.0, 0.0)
        k = cf.pack(p)
        assert k[: len(_on_axis_constants(p))].tolist() == _on_axis_constants(p)  # bit for bit
        assert k[[cf.BY, cf.S1Y, cf.S2Y]].tolist() == [0.0, 0.0, 0.0]
    # the random sets without offsets are the same sets as before for a seed
    a = random_params(np.random.default_rng(9))
    b = random_params(np.random.default_rng(9), off_axis=True)
    assert a == b.replace(link1_com_lateral=0.0, link2_com_lateral=0.0, quill_com_x=0.0, quill_com_y=0.0)


def test_off_axis_closed_form_equals_mujoco_to_1e12():
    rep = cross_validate(samples=300, seed=3, random_sets=6, off_axis=True, tol=1e-12)
    for q in ("M", "bias", "passive", "inverse", "FK", "Jacobian", "energy"):
        assert rep.max_rel[q] <= 1e-12, (q, rep.max_rel[q])
    assert rep.max_rel["forward"] <= 1e-10  # M^-1 amplifies by M's condition number


def test_a_lateral_offset_changes_the_model_where_the_sin_terms_say():
    """Without the sin terms the model would be wrong: MuJoCo's M differs from the on-axis
    model by m2 y2^2 - 2 by sin t2 in M11 and m2 y2^2 - by sin t2 in M12 (by = L1 m2 y2)."""
    import mujoco

    from scara_mj.model.mjcf import build_model

    p = preset("paper").replace(link2_com_lateral=0.03)
    m = build_model(p)
    d = mujoco.MjData(m)
    q = np.array([0.3, 1.1, 0.05])
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    M = np.zeros((3, 3))
    mujoco.mj_fullM(m, d, M)
    on_axis = AnalyticModel(p.replace(link2_com_lateral=0.0)).M(q)
    by = p.link1_length * p.link2_mass * 0.03
    lateral = p.link2_mass * 0.03**2  # the parallel-axis term of the offset
    np.testing.assert_allclose(M[0, 0] - on_axis[0, 0], -2 * by * math.sin(q[1]) + lateral, rtol=0, atol=1e-14)
    np.testing.assert_allclose(M[0, 1] - on_axis[0, 1], -by * math.sin(q[1]) + lateral, rtol=0, atol=1e-14)
    np.testing.assert_allclose(AnalyticModel(p).M(q), M, rtol=0, atol=1e-14)


def test_christoffel_structure_and_jacobians_with_offsets():
    p = _off_axis_sets(1, seed=11)[0]
    am = AnalyticModel(p)
    k = cf.pack(p)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q, qd = rng.uniform(p.lower, p.upper), rng.normal(size=3)
        h = 1e-6
        dM = sum((am.M(q + h * e) - am.M(q - h * e)) / (2 * h) * qd[i] for i, e in enumerate(np.eye(3)))
        Md = np.empty((3, 3))
        cf.mass_matrix_dot_into(k, q, qd, Md)
        np.testing.assert_allclose(Md, dM, rtol=0, atol=1e-8 * np.abs(dM).max())
        S = Md - 2 * am.C(q, qd)
        np.testing.assert_allclose(S, -S.T, rtol=0, atol=1e-14)
        dt2 = np.empty((3, 3))
        cf.mass_derivative_t2_into(k, q, dt2)
        np.testing.assert_allclose(dt2, (am.M(q + h * np.eye(3)[1]) - am.M(q - h * np.eye(3)[1])) / (2 * h), atol=1e-8)
        dq, dqd = np.empty((3, 3)), np.empty((3, 3))
        cf.bias_jacobians_into(k, q, qd, dq, dqd)
        f = lambda qq, vv: am.bias(qq, vv) - am.passive(qq, vv)  # noqa: E731
        num_q = np.column_stack([(f(q + h * e, qd) - f(q - h * e, qd)) / (2 * h) for e in np.eye(3)])
        num_v = np.column_stack([(f(q, qd + h * e) - f(q, qd - h * e)) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(dq, num_q, rtol=0, atol=1e-7 * max(1.0, np.abs(num_q).max()))
        np.testing.assert_allclose(dqd, num_v, rtol=0, atol=1e-7 * max(1.0, np.abs(num_v).max()))


def test_the_off_axis_regressor_columns_reproduce_the_closed_form():
    for p in _off_axis_sets(4, seed=4):
        rng = np.random.default_rng(1)
        q = rng.uniform(p.lower, p.upper, (40, 3))
        qd, qdd = rng.normal(size=(40, 3)), rng.normal(size=(40, 3))
        am = AnalyticModel(p.replace(frictionloss=(0.0, 0.0, 0.0)))
        want = np.array([am.inverse(a, b, c) for a, b, c in zip(q, qd, qdd)])
        Y = regressor(q, qd, qdd, p.gravity, off_axis=True)
        assert Y.shape == (40, 3, len(PARAMETERS) + len(OFF_AXIS_PARAMETERS))
        got = Y @ parameters(p.replace(frictionloss=(0.0, 0.0, 0.0)), off_axis=True)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
        np.testing.assert_allclose(
            inverse_dynamics_many(p.replace(frictionloss=(0.0, 0.0, 0.0)), q, qd, qdd),
            want,
            atol=1e-12 * np.abs(want).max(),
        )
        # on-axis columns alone miss the offsets' forces
        assert np.abs(regressor(q, qd, qdd, p.gravity) @ parameters(p) - want).max() > 1e-6 * np.abs(want).max()


def test_off_axis_base_parameters():
    names, T = identifiable((0.0, 0.0, -9.81), off_axis=True)
    # gravity along z: the lateral first moments leave no trace, MY2L1 does
    assert "MY2L1" in names and "S1Y" not in names and "S2Y" not in names
    assert names == identifiable((0.0, 0.0, -9.81))[0] + ["MY2L1"]
    tilted, _ = identifiable((1.0, 2.0, -9.0), off_axis=True)
    assert {"S1Y", "S2Y", "MY2L1"} <= set(tilted)
    p = _off_axis_sets(1, seed=8)[0].replace(gravity=(0.0, 0.0, -9.81))
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.uniform(p.lower, p.upper, (30, 3)), rng.normal(size=(30, 3)), rng.normal(size=(30, 3))
    Y = regressor(q, qd, qdd, p.gravity, off_axis=True)
    allnames = list(PARAMETERS + OFF_AXIS_PARAMETERS)
    idx = [allnames.index(n) for n in names]
    theta = parameters(p, off_axis=True)
    np.testing.assert_allclose(Y[..., idx] @ (T @ theta), Y @ theta, rtol=1e-10, atol=1e-12)


def test_parameter_files_carry_the_offsets(tmp_path):
    p = _off_axis_sets(1, seed=6)[0]
    path = tmp_path / "p.toml"
    path.write_text(params_toml(p))
    assert load_params(path) == p
    with pytest.raises(ValueError, match="quill_com_x"):
        ScaraParams(quill_com_x=math.nan)
    with pytest.raises(ValueError, match="link1_com_lateral = 'a'"):
        ScaraParams(link1_com_lateral="a")


def test_pinocchio_on_the_urdf_of_off_axis_params(tmp_path):
    pin = pytest.importorskip("pinocchio")
    from scara_mj.model.urdf import write_urdf

    rng = np.random.default_rng(21)
    sets = _off_axis_sets(4, seed=12)
    sets.append(sets[0].with_payload(0.7, 2e-4))  # the payload lumped into an off-axis quill
    for p in sets:
        p = p.replace(armature=(0.0, 0.0, 0.0))
        model = pin.buildModelFromUrdf(str(write_urdf(p, tmp_path / "arm.urdf")))
        model.gravity.linear = np.asarray(p.gravity)
        data = model.createData()
        am = AnalyticModel(p)
        for _ in range(15):
            q, qd = rng.uniform(p.lower, p.upper), rng.normal(size=3)
            M = pin.crba(model, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            assert np.abs(M - am.M(q)).max() <= 1e-12 * np.abs(am.M(q)).max()
            b = pin.rnea(model, data, q, qd, np.zeros(3))
            assert np.abs(b - am.bias(q, qd)).max() <= 1e-12 * np.abs(am.bias(q, qd)).max()
