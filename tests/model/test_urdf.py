"""The robot as URDF.

Truths: the parameters themselves, read back by an independent URDF parser (yourdfpy); the
closed-form mass matrix and bias forces, against Pinocchio's CRBA and RNEA on the URDF at
random states (1e-12 relative); MuJoCo on the MJCF of the same parameters (the two files
describe one robot: the same forward kinematics of the tool).
"""

from __future__ import annotations

import numpy as np
import pytest

from scara_mj.apps.cli import main
from scara_mj.model.dynamics import AnalyticModel
from scara_mj.model.kinematics import forward_kinematics
from scara_mj.model.params import preset, random_params
from scara_mj.model.urdf import urdf_text, write_urdf

pin = pytest.importorskip("pinocchio")
yourdfpy = pytest.importorskip("yourdfpy")


def _params():
    rng = np.random.default_rng(7)
    out = [preset("paper"), preset("industrial").with_payload(1.0, 1e-3)]
    out += [random_params(rng).replace(armature=(0.0, 0.0, 0.0)) for _ in range(6)]
    return out


def test_an_independent_parser_reads_back_the_parameters(tmp_path):
    p = preset("industrial").replace(damping=(0.5, 0.2, 5.0), frictionloss=(0.3, 0.1, 2.0))
    path = write_urdf(p, tmp_path / "arm.urdf")
    r = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    joints = {j.name: j for j in r.robot.joints}
    assert [joints[n].type for n in ("theta1", "theta2", "d3")] == ["revolute", "revolute", "prismatic"]
    for i, n in enumerate(("theta1", "theta2", "d3")):
        j = joints[n]
        lo, hi = (p.theta1_range, p.theta2_range, p.d3_range)[i]
        assert (j.limit.lower, j.limit.upper, j.limit.effort) == (lo, hi, p.force_limits[i])
        assert (float(j.dynamics.damping), float(j.dynamics.friction)) == (p.damping[i], p.frictionloss[i])
    links = {lk.name: lk for lk in r.robot.links}
    assert links["link1"].inertial.mass == p.link1_mass and links["quill"].inertial.mass == p.quill_mass
    assert links["link2"].inertial.origin[0, 3] == pytest.approx(p.link2_com * p.link2_length, rel=1e-15)
    assert links["link1"].inertial.inertia[2, 2] == p.link1_inertia
    # the tool frame where the DH kinematics puts it, at random joint positions
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(p.lower, p.upper)
        r.update_cfg(dict(zip(("theta1", "theta2", "d3"), q)))
        np.testing.assert_allclose(r.get_transform("tool", "base"), forward_kinematics(p, q), rtol=0, atol=1e-12)


@pytest.mark.parametrize("k", range(8))
def test_pinocchio_on_the_urdf_gives_the_closed_form_mass_matrix_and_bias(tmp_path, k):
    p = _params()[k]
    path = write_urdf(p, tmp_path / "arm.urdf")
    model = pin.buildModelFromUrdf(str(path))
    model.gravity.linear = np.asarray(p.gravity)
    data = model.createData()
    am = AnalyticModel(p)
    rng = np.random.default_rng(k)
    for _ in range(25):
        q, qd = rng.uniform(p.lower, p.upper), rng.normal(size=3)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle
        bias = pin.rnea(model, data, q, qd, np.zeros(3))  # C qd + G
        Mc, bc = am.M(q), am.bias(q, qd)
        assert np.abs(M - Mc).max() <= 1e-12 * np.abs(Mc).max()
        assert np.abs(bias - bc).max() <= 1e-12 * max(np.abs(bc).max(), 1e-300)
    # the joints' friction and damping as Pinocchio reads them
    np.testing.assert_array_equal(model.damping, p.damping)
    np.testing.assert_array_equal(model.friction, p.frictionloss)


def test_what_urdf_cannot_say_is_said_in_the_file_and_by_the_command(tmp_path, capsys):
    p = preset("paper")  # the quill spring k3 = 0.15
    text = urdf_text(p)
    assert "Not expressible in URDF" in text and "stiffness [0.0, 0.0, 0.15]" in text
    assert main(["model", "--preset", "paper", "--format", "urdf", "--out", str(tmp_path / "a.urdf")]) == 0
    out = capsys.readouterr().out
    assert "URDF" in out and "no joint springs" in out
    assert (tmp_path / "a.urdf").read_text() == text
    assert main(["model", "--preset", "paper", "--out", str(tmp_path / "a.xml")]) == 0  # MJCF still the default
    assert (tmp_path / "a.xml").read_text().startswith("<mujoco")


def test_the_mjcf_and_the_urdf_are_one_robot(tmp_path):
    """MuJoCo's mass matrix and bias forces on the MJCF against Pinocchio's on the URDF, no
    closed form in between (armature 0 and no springs: what URDF cannot say)."""
    import mujoco

    from scara_mj.model.mjcf import build_model

    rng = np.random.default_rng(3)
    for p in (preset("realistic"), random_params(rng).replace(armature=(0.0, 0.0, 0.0))):
        p = p.replace(stiffness=(0.0, 0.0, 0.0))
        m = build_model(p)
        d = mujoco.MjData(m)
        model = pin.buildModelFromUrdf(str(write_urdf(p, tmp_path / "arm.urdf")))
        model.gravity.linear = np.asarray(p.gravity)
        data = model.createData()
        for _ in range(10):
            q, qd = rng.uniform(p.lower, p.upper), rng.normal(size=3)
            d.qpos[:3], d.qvel[:3] = q, qd
            mujoco.mj_forward(m, d)
            Mj = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, d, Mj)
            Mp = pin.crba(model, data, q)
            Mp = np.triu(Mp) + np.triu(Mp, 1).T
            np.testing.assert_allclose(Mp, Mj[:3, :3], rtol=0, atol=1e-12 * np.abs(Mj).max())
            bp = pin.rnea(model, data, q, qd, np.zeros(3))
            np.testing.assert_allclose(bp, d.qfrc_bias[:3], rtol=0, atol=1e-12 * max(np.abs(d.qfrc_bias).max(), 1e-300))
