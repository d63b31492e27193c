"""A world can make the arm touch things (issue 33, item 14): ``World.contacts`` names the arm's
bodies that collide, ``World.scene_model`` builds the scene with them, and a free box
(``SceneObject``) is moved by them. The example world ``examples/push_box`` pushes a box across
the table; the shipped scenarios, which declare no contacts, are unchanged to the bit."""

from __future__ import annotations

import hashlib
import importlib.util
import platform
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from scara_mj import load_scenario, run, scenario_path
from scara_mj.control.trajectory import Hold, Trajectory
from scara_mj.model import mjcf
from scara_mj.model.mjcf import ARM_GEOMS, mjcf_text
from scara_mj.model.params import preset
from scara_mj.sim.log import LOG_ARRAYS
from scara_mj.sim.scenario import build_simulation, finish_run
from scara_mj.sim.worlds import BareArm, World, register_world

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = ROOT / "examples" / "push_box"
GRIPPER_HALF = 0.014  # m: the gripper's half width (mjcf_text's gripper_geom)
SLIDING_MU = 1.0  # the larger of the box's and the table's friction coefficients


def _push_box_module():
    spec = importlib.util.spec_from_file_location("push_box_under_test", EXAMPLE / "push_box.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


PB = _push_box_module()


class PassThrough(PB.PushBoxWorld):
    """The same push with no contacts declared: the quill passes through the box."""

    contacts = ()

    def with_params(self, params):
        return type(self)(params, **self._table())


class StandStill(PassThrough):
    """No contacts, and the arm holds its first position for the whole run."""

    def plan(self):
        return Trajectory([Hold(self.q0, super().plan().duration)])


def _scenario():
    return load_scenario(EXAMPLE / "push_box.toml")


def _world(cls, sc):
    return cls(sc.params, **{k: v for k, v in sc.world.items() if k not in ("type", "spec")})


def _run(cls):
    sc = _scenario()
    sim, world = build_simulation(sc, world=_world(cls, sc))
    log = sim.run()
    finish_run(sim, world, log)  # what run() adds: the world's results
    return log, world


@pytest.fixture(scope="module")
def pushed():
    return _run(PB.PushBoxWorld)


@pytest.fixture(scope="module")
def through():
    return _run(PassThrough)


# ---- the model ---------------------------------------------------------------------------------
def _contact_attrs(text: str) -> dict[str, tuple[int, int]]:
    m = mujoco.MjModel.from_xml_string(text)
    out = {}
    for geoms in ARM_GEOMS.values():
        for g in geoms:
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g)
            out[g] = (int(m.geom_contype[i]), int(m.geom_conaffinity[i]))
    return out


def test_colliding_switches_on_the_named_bodies_geoms_only():
    p = preset("paper")
    assert set(_contact_attrs(mjcf_text(p)).values()) == {(0, 0)}  # the arm touches nothing by default
    got = _contact_attrs(mjcf_text(p, colliding=("quill",)))
    assert got == {g: ((2, 1) if g in ("quill_geom", "gripper_geom") else (0, 0)) for g in got}
    got = _contact_attrs(mjcf_text(p, colliding=("link1", "link2", "quill")))
    assert set(got.values()) == {(2, 1)}
    # 2 & 1 == 0: colliding arm geoms never touch each other (a folded arm would otherwise jam)
    m = mujoco.MjModel.from_xml_string(mjcf_text(p, colliding=("link1", "link2", "quill")))
    table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")
    assert (m.geom_contype[table], m.geom_conaffinity[table]) == (1, 1)


@pytest.mark.parametrize(
    "colliding,message",
    [
        (("hand",), "colliding = ('hand',): 'hand' is not an arm body; choose from link1, link2, quill"),
        ("quill", "colliding = 'quill': expected a tuple of arm body names (link1, link2, quill)"),
    ],
)
def test_colliding_names_are_checked(colliding, message):
    with pytest.raises(ValueError) as e:
        mjcf_text(preset("paper"), colliding=colliding)
    assert str(e.value) == message


def test_a_world_declaring_an_unknown_body_is_refused_at_registration():
    class Clumsy(BareArm):
        name = "clumsy_contacts_test"
        contacts = ("elbow",)

    with pytest.raises(ValueError) as e:
        register_world(Clumsy)
    assert str(e.value) == (
        "world 'clumsy_contacts_test': contacts = ('elbow',): 'elbow' is not an arm body; "
        "choose from link1, link2, quill"
    )


def test_a_world_with_contacts_and_no_scene_of_its_own_gets_the_colliding_arm():
    class Touching(BareArm):
        contacts = ("link2",)

    plain = BareArm(preset("paper"), {"type": "hold", "target": [0, 0, 0], "duration": 0.1})
    assert plain.scene(2000.0, "RK4") is None  # the plant builds the arm alone, as before
    w = Touching(preset("paper"), {"type": "hold", "target": [0, 0, 0], "duration": 0.1})
    m = w.scene(2000.0, "RK4")
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "link2_geom")
    assert (m.geom_contype[i], m.geom_conaffinity[i], m.opt.timestep) == (2, 1, 1.0 / 2000.0)
    assert World.contacts == ()


# ---- the push ----------------------------------------------------------------------------------
def test_the_tool_pushes_the_free_box_ahead_of_it(pushed, through):
    log, world = pushed
    half = world.half_size[1]  # the box's half extent along the push (+y)
    u = np.array([*world.direction, 0.0])
    assert np.allclose(u, [0.0, 1.0, 0.0])
    box, box_off = log.qpos_full[:, 3:6], through[0].qpos_full[:, 3:6]
    # Until the gripper reaches the box's face, declaring contacts changes nothing, to the bit;
    # the first step that differs is the touch: the tool's centre one gripper half width and
    # one box half size short of the box's centre (1 mm: the contact's margin and softness).
    differ = np.flatnonzero(np.any(log.qpos_full != through[0].qpos_full, axis=1))
    assert len(differ), "the box never moved"
    k = differ[0]
    assert np.array_equal(log.q[:k], through[0].q[:k])
    touch = world.box[1] - half - GRIPPER_HALF
    assert abs(log.tool[k, 1] - touch) < 1e-3, (log.t[k], log.tool[k], touch)
    # At the end the box stands ahead of the tool's furthest point, face to face with the
    # gripper: its centre half a box and half a gripper further along the push (1 mm).
    reach = log.tool[:, 1].max()
    ahead = box[-1] @ u - reach
    assert abs(ahead - (half + GRIPPER_HALF)) < 1e-3, ahead
    moved = box[-1] - box[0]
    assert moved @ u > 0.06  # pushed 6 cm and more
    assert abs(moved[0]) < 3e-3 and abs(moved[2]) < 2e-4  # straight, and still on the table
    assert abs(log.meta["box_final_yaw"]) < 0.02  # rad: square on, it hardly turns
    assert np.allclose(log.meta["box_final"], box[-1], rtol=0, atol=1e-6)  # the plant ends a step after the last row
    # and without contacts the box stays where it stood (its settling on the table aside)
    assert np.abs(box_off[:, :2] - world.box).max() < 1e-9


def test_without_contacts_the_box_is_bit_for_bit_the_box_of_an_arm_standing_still(through):
    still, _ = _run(StandStill)
    assert np.abs(through[0].q - still.q).max() > 0.5  # the arm did move through the box
    assert np.array_equal(through[0].qpos_full[:, 3:], still.qpos_full[:, 3:])


def test_the_contact_forces_push_and_balance_the_tables_friction():
    sc = _scenario()
    sim, world = build_simulation(sc)
    sim.reset()
    m, d = sim.plant.m, sim.plant.d
    gid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
    box, table, arm = gid("box_geom"), gid("table"), {gid(g) for g in ARM_GEOMS["quill"]}
    u = np.array([*world.direction, 0.0])
    dt = 1.0 / sc.sim.control_rate
    f6 = np.zeros(6)
    push, friction, normal, touched = [], [], [], set()
    while not sim.done:
        sim.step(1)
        on_box = {"arm": np.zeros(3), "table": np.zeros(3)}
        for i in range(d.ncon):
            c = d.contact[i]
            if box not in (c.geom1, c.geom2):
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            # the force geom1 exerts on geom2, in world axes (the frame's rows are its axes)
            f = c.frame.reshape(3, 3).T @ f6[:3]
            other, f = (c.geom1, f) if c.geom2 == box else (c.geom2, -f)
            if other in arm:
                on_box["arm"] += f
                touched.add(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, other))
            elif other == table:
                on_box["table"] += f
        push.append(on_box["arm"])
        friction.append(on_box["table"][:2])
        normal.append(on_box["table"][2])
    push, friction, normal = np.array(push), np.array(friction), np.array(normal)
    assert touched == {"gripper_geom"}  # the gripper's face pushes (the shaft stays above the box)
    along = push @ u
    assert along.min() >= 0.0  # a contact only pushes
    # the box at rest on the table: its weight
    assert abs(normal[100:800].mean() - world.mass * 9.81) < 1e-6
    # sliding friction never exceeds mu N (MuJoCo's pyramidal cone)
    sliding = normal > 1e-9
    assert (np.hypot(*friction[sliding].T) <= SLIDING_MU * normal[sliding] * (1 + 1e-9) + 1e-12).all()
    # Momentum: the box starts and ends at rest, so the arm's impulse along the push is the
    # table's friction impulse (2 %: the forces are read once per control step of 2 physics steps).
    j_push, j_table = along.sum() * dt, (friction @ u[:2]).sum() * dt
    assert j_push > 0.3, j_push  # N s: at least mu m g for the ~0.9 s the box slides, about 0.44
    assert abs(j_push + j_table) < 0.02 * j_push, (j_push, j_table)


def test_a_push_box_log_is_rendered_with_its_box(pushed):
    from scara_mj.outputs.render import _log_qpos, model_for_log

    log, _ = pushed
    model, _ = model_for_log(log)  # rebuilt from the log's meta (from_meta), as scara-mj render does
    assert model.nq == 10 and _log_qpos(log, model.nq) is log.qpos_full
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "gripper_geom")
    assert (model.geom_contype[i], model.geom_conaffinity[i]) == (2, 1)


def test_the_example_scenario_runs_as_a_scenario_file():
    log = run(_scenario())
    assert log.meta["world"] == "push_box" and log.meta["world_spec"] == "push_box:PushBoxWorld"
    assert log.meta["box_final"][1] > 0.2


# ---- nothing else changed ----------------------------------------------------------------------
#: sha256 of the MJCF text each shipped scenario's scene is built from, on main before contacts
#: existed (9fd7052): the text is the same byte for byte, so the models are.
MAIN_MJCF = {
    "pick_and_place": "5da787beb57691746ebcfb02c747d1b47c6033f3bc5821b2bb7054d356da9fde",
    "pick_and_place_fast": "f7db324253259562244319653326bad14b57f7d407fb0207754b4e1ad9b84981",
    "inspection": "0c1da9904075b1009a6a14750aba56b8ae56a45443e1b2e964e8e05b960d88b0",
    "paper_path": "83b799983369376a8c513ebe13c8815227ea0a02bbdf6970a178faa8de7ae3b7",
}


@pytest.mark.parametrize("name", sorted(MAIN_MJCF))
def test_shipped_scenes_are_byte_for_byte_those_of_main(name, monkeypatch):
    texts = []
    original = mjcf.mjcf_text

    def recording(*a, **k):
        texts.append(original(*a, **k))
        return texts[-1]

    monkeypatch.setattr(mjcf, "mjcf_text", recording)
    build_simulation(load_scenario(scenario_path(name)))
    assert [hashlib.sha256(t.encode()).hexdigest() for t in texts] == [MAIN_MJCF[name]]


#: sha256 of every array of a 0.2 s run of the paper's pick-and-place scenario on main (9fd7052),
#: with the versions it was recorded with (another MuJoCo or NumPy may round differently).
MAIN_PICK_AND_PLACE = "9db99c92487f6a0a1e984b9bc099800b36d102aacede27d50067362c740592f6"
RECORDED_WITH = {"mujoco": "4.1.0", "numpy": "2.4.6", "machine": "x86_64"}


def test_the_pick_and_place_log_is_bit_for_bit_that_of_main():
    here = {"mujoco": mujoco.__version__, "numpy": np.__version__, "machine": platform.machine()}
    if here != RECORDED_WITH:
        pytest.skip(f"the digest was recorded with {RECORDED_WITH}; this is {here}")
    log = run(load_scenario(scenario_path("pick_and_place")), duration=0.2)
    h = hashlib.sha256()
    for k in LOG_ARRAYS:
        h.update(k.encode())
        h.update(np.ascontiguousarray(getattr(log, k)).tobytes())
    for k in sorted(log.diagnostics):
        h.update(k.encode())
        h.update(np.ascontiguousarray(log.diagnostics[k]).tobytes())
    h.update(np.ascontiguousarray(log.qpos_full).tobytes())
    assert h.hexdigest() == MAIN_PICK_AND_PLACE
