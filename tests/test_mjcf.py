from pathlib import Path

import mujoco
import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.model.mjcf import build_model, mjcf_text
from scara_mj.model.params import preset

ROOT = Path(__file__).resolve().parents[1]


def test_committed_model_is_generator_output():
    assert (ROOT / "models" / "scara.xml").read_text() == mjcf_text(preset("paper"))


def test_cli_model_writes_the_same_text(tmp_path):
    out = tmp_path / "m.xml"
    assert cli.main(["model", "--preset", "paper", "--out", str(out)]) == 0
    assert out.read_text() == mjcf_text(preset("paper"))


@pytest.mark.parametrize("name", ["paper", "thin_rod", "industrial"])
def test_structure_and_exact_inertials(name):
    p = preset(name)
    m = build_model(p)
    assert m.nq == m.nv == 3 and m.nu == 3
    assert list(m.jnt_type) == [mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE]
    np.testing.assert_array_equal(m.jnt_axis, [[0, 0, 1], [0, 0, 1], [0, 0, -1]])
    b = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in ("link1", "link2", "quill")}
    assert m.body_mass[b["link1"]] == p.link1_mass
    assert m.body_mass[b["quill"]] == p.quill_mass
    assert m.body_ipos[b["link2"]][0] == p.link2_com * p.link2_length
    assert sorted(m.body_inertia[b["link1"]])[-1] == pytest.approx(p.link1_inertia, rel=1e-15)
    np.testing.assert_array_equal(m.jnt_stiffness, p.stiffness)
    np.testing.assert_array_equal(m.dof_damping, p.damping)
    np.testing.assert_array_equal(m.jnt_range, [p.theta1_range, p.theta2_range, p.d3_range])
    np.testing.assert_array_equal(m.actuator_ctrlrange[:, 1], p.force_limits)
    np.testing.assert_array_equal(m.opt.gravity, p.gravity)
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool") >= 0
    assert m.ncam >= 1


def test_arm_geoms_do_not_collide():
    m = build_model(preset("paper"))
    arm_bodies = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in ("link1", "link2", "quill")}
    for g in range(m.ngeom):
        if m.geom_bodyid[g] in arm_bodies:
            assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
    d = mujoco.MjData(m)
    d.qpos[:] = [0.3, 2.0, 0.25]  # quill fully down onto the table
    mujoco.mj_forward(m, d)
    assert d.ncon == 0


def test_bad_model_options():
    with pytest.raises(ValueError, match="integrator"):
        mjcf_text(preset("paper"), integrator="leapfrog")
    with pytest.raises(ValueError, match="timestep"):
        mjcf_text(preset("paper"), timestep=1.0)
