import math

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scara_mj.model.kinematics import (
    OutOfReachError,
    forward_kinematics,
    inverse_kinematics,
    jacobian,
    tool_position,
    workspace,
)
from scara_mj.model.mjcf import build_model
from scara_mj.model.params import preset, random_params


@pytest.mark.parametrize("seed", range(5))
def test_fk_and_jacobian_match_mujoco(seed):
    rng = np.random.default_rng(seed)
    p = random_params(rng) if seed else preset("paper")
    m = build_model(p)
    d = mujoco.MjData(m)
    jp, jr = np.zeros((3, 3)), np.zeros((3, 3))
    for _ in range(100):
        q = rng.uniform(p.lower, p.upper)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        T = forward_kinematics(p, q)
        np.testing.assert_allclose(T[:3, 3], d.site_xpos[0], rtol=0, atol=1e-14)
        np.testing.assert_allclose(T[:3, :3], d.site_xmat[0].reshape(3, 3), rtol=0, atol=1e-14)
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0, abs=1e-14)  # a rotation (erratum 10)
        mujoco.mj_jacSite(m, d, jp, jr, 0)
        np.testing.assert_allclose(jacobian(p, q), np.vstack([jp, jr]), rtol=0, atol=1e-14)


P = preset("paper")
WS = workspace(P)


@settings(max_examples=300, deadline=None)
@given(
    r=st.floats(WS.r_min + 1e-6, WS.r_max - 1e-6),
    phi=st.floats(-math.pi, math.pi),
    d3=st.floats(*P.d3_range),
    elbow=st.sampled_from(["up", "down"]),
)
def test_ik_fk_round_trip(r, phi, d3, elbow):
    target = np.array([r * math.cos(phi), r * math.sin(phi), P.base_height - d3])
    try:
        q = inverse_kinematics(P, target, elbow=elbow)
    except OutOfReachError as e:
        # Only the theta1 sector (+-170 deg) may refuse a target inside the annulus.
        assert "joint range" in str(e)
        return
    assert (q[1] >= 0) if elbow == "up" else (q[1] <= 0)
    np.testing.assert_allclose(tool_position(P, q), target, rtol=0, atol=1e-12)


def test_ik_nearest_branch():
    q_true = np.array([0.4, -1.1, 0.05])
    x = tool_position(P, q_true)
    q = inverse_kinematics(P, x, elbow=None, q_near=q_true + 0.05)
    np.testing.assert_allclose(q, q_true, atol=1e-12)
    q_other = inverse_kinematics(P, x, elbow="up")
    assert q_other[1] == pytest.approx(1.1, abs=1e-12)


def test_workspace_paper():
    assert WS.r_max == pytest.approx(0.30, rel=1e-15)
    # theta2 limited to +-150 deg: r_min = sqrt(2 L^2 (1 + cos 150deg))
    assert WS.r_min == pytest.approx(math.sqrt(2 * 0.15**2 * (1 + math.cos(math.radians(150)))), rel=1e-14)
    assert (WS.z_min, WS.z_max) == pytest.approx((0.01, 0.26))


@pytest.mark.parametrize(
    "target,needle",
    [
        ((0.5, 0.0, 0.1), "out of reach"),
        ((0.0, 0.0, 0.1), "out of reach"),
        ((0.2, 0.0, 0.4), "out of stroke"),
        ((0.2, 0.0, 0.0), "out of stroke"),
    ],
)
def test_unreachable_targets_give_clear_errors(target, needle):
    with pytest.raises(OutOfReachError) as e:
        inverse_kinematics(P, target)
    msg = str(e.value)
    assert needle in msg and "reachable radius" in msg and "\n" not in msg
