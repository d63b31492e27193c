from pathlib import Path

import mujoco
import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.model.mjcf import build_model, mjcf_text
from scara_mj.model.params import preset

ROOT = Path(__file__).resolve().parents[2]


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


def _model_fields(m) -> dict:
    """Every array of an MjModel and every number of its opt / stat / vis structs."""
    out = {k: v for k in dir(m) if not k.startswith("_") and isinstance(v := getattr(m, k), np.ndarray)}

    def numbers(prefix, obj, depth):
        for k in dir(obj):
            if k.startswith("_"):
                continue
            try:
                v = getattr(obj, k)
            except Exception:  # noqa: BLE001 - a property that needs more than the struct
                continue
            if isinstance(v, (np.ndarray, float, int)):
                out[f"{prefix}.{k}"] = np.asarray(v)
            elif depth and not callable(v):
                numbers(f"{prefix}.{k}", v, depth - 1)

    for sub in ("opt", "stat", "vis"):
        numbers(sub, getattr(m, sub), 1)
    return out


def _scene_kwargs():
    from scara_mj.scenarios import scenario_path
    from scara_mj.sim.scenario import load_scenario, scenario_world

    w = scenario_world(load_scenario(scenario_path("pick_and_place")))
    return {"objects": w.scene_objects(), "pads": w.scene_pads(), "timestep": 0.0005}


@pytest.mark.parametrize("scene", [False, True], ids=["arm", "pick_and_place_scene"])
def test_models_written_in_place_equal_the_compiled_ones_field_for_field(scene):
    """build_model compiles once per structure and writes damping, Coulomb friction, armature
    and payload mass into a copy: every field (about 600 arrays and numbers) must equal
    MuJoCo's compiler on the MJCF of the same parameters, bit for bit."""
    kw = _scene_kwargs() if scene else {"timestep": 0.0005}
    rng = np.random.default_rng(3)
    for i in range(12):
        p = preset(("paper", "industrial", "thin_rod")[i % 3])
        p = p.replace(
            damping=tuple(rng.uniform(0.0, 0.5, 3)),
            frictionloss=tuple(rng.uniform(0.0, 0.2, 3)) if i % 3 else (0.0, 0.0, 0.0),
            armature=tuple(rng.uniform(0.0, 0.01, 3)) if i % 4 else (0.0, 0.0, 0.0),
        )
        if i % 5:
            p = p.with_payload(float(rng.uniform(0.01, 1.0)))
        got = _model_fields(build_model(p, **kw))
        want = _model_fields(mujoco.MjModel.from_xml_string(mjcf_text(p, **kw)))
        assert got.keys() == want.keys() and len(want) > 500
        differ = [
            k for k in want if got[k].shape != want[k].shape or not np.array_equal(got[k], want[k], equal_nan=True)
        ]
        assert differ == [], f"sample {i}: {differ}"


def test_models_written_in_place_are_copies():
    """A caller that changes its model does not change the next one built."""
    p = preset("paper").replace(damping=(0.1, 0.1, 0.1))
    a = build_model(p)
    a.opt.timestep = 0.01
    a.dof_damping[:] = 7.0
    b = build_model(p)
    assert b.opt.timestep == 0.0005 and list(b.dof_damping) == [0.1, 0.1, 0.1]
