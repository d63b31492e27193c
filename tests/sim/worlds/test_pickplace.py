import copy

import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.sim.scenario import load_scenario, run, scenario_from_dict

ONE = {
    "name": "one_box",
    "trajectory": {
        "type": "pick_and_place",
        "q0": [0.0, 1.3, 0.0],
        "objects": [{"name": "box", "pick": [0.22, -0.08], "place": [0.0, 0.22], "mass": 0.1}],
    },
}


@pytest.fixture(scope="module")
def demo_log():
    sc = load_scenario("scenarios/pick_and_place.toml")
    return sc, run(sc)


def test_every_object_within_5mm_under_sdre(demo_log):
    sc, log = demo_log
    assert sc.controller == "sdre"
    objs = log.meta["objects"]
    assert len(objs) == 3
    for o in objs:
        assert o["grasped"] and not o["dropped"] and o["upright_on_table"], o
        assert o["placement_error_m"] < 0.005, o
    assert not log.saturated.any()


def test_grasp_holds_object_rigidly_at_the_tool(demo_log):
    sc, log = demo_log
    ev = {(e["kind"], e["object"]): e["t"] for e in log.events}
    assert all(e["ok"] for e in log.events)
    # While "blue" is carried, its top stays at the tool point (stiff weld): compare the
    # object's position from qpos with the tool position in the log.
    names = [o["name"] for o in log.meta["objects_spec"]]
    i = names.index("blue")
    half_z = log.meta["objects_spec"][i]["half_size"][2]
    k0 = int(np.searchsorted(log.t, ev[("grasp", "blue")] + 0.35))
    k1 = int(np.searchsorted(log.t, ev[("release", "blue")] - 0.05))
    adr = 3 + 7 * i
    obj_top = log.qpos_full[k0:k1, adr : adr + 3] + [0, 0, half_z]
    off = np.linalg.norm(obj_top - log.tool[k0:k1], axis=1)
    assert off.max() < 2e-4, off.max()  # measured 8.4e-5 m (the weld is a stiff soft constraint)
    # before the grasp it sits on its pick station
    k = int(np.searchsorted(log.t, ev[("grasp", "blue")] - 0.5))
    np.testing.assert_allclose(log.qpos_full[k, adr : adr + 2], log.meta["objects_spec"][i]["pick"], atol=1e-4)


def test_payload_knowledge_switch_changes_tracking():
    known = run(scenario_from_dict(ONE))
    raw = copy.deepcopy(ONE)
    raw["trajectory"]["payload_known"] = False
    unknown = run(scenario_from_dict(raw))
    ek = np.abs(known.q[:, 2] - known.q_ref[:, 2]).max()
    eu = np.abs(unknown.q[:, 2] - unknown.q_ref[:, 2]).max()
    assert eu > 3 * ek  # the quill sags under the unmodelled 0.1 kg
    assert known.meta["objects"][0]["placement_error_m"] < 0.005


@pytest.mark.parametrize(
    "objects,needle",
    [
        ([{"name": "far", "pick": [0.5, 0.0], "place": [0.0, 0.2]}], "out of reach"),
        (
            [
                {"name": "a", "pick": [0.2, 0.0], "place": [0.0, 0.2]},
                {"name": "b", "pick": [0.21, 0.005], "place": [-0.1, 0.2]},
            ],
            "overlap",
        ),
        ([{"name": "a", "pick": [0.2, 0.0], "place": [0.0, 0.2], "mass": -1}], "mass"),
        ([{"name": "a", "pick": [0.2], "place": [0.0, 0.2]}], "pick"),
        ([{"name": "a", "pick": [0.2, 0.0], "place": [0.0, 0.2], "colour": "red"}], "'colour'"),
    ],
)
def test_bad_pick_and_place_input_is_refused_before_running(objects, needle):
    raw = copy.deepcopy(ONE)
    raw["trajectory"]["objects"] = objects
    sc = scenario_from_dict(raw, source="bad.toml")
    from scara_mj.sim.worlds.pickplace import world_from_scenario

    with pytest.raises(ValueError, match=needle):
        world_from_scenario(sc)


def test_demo_cli_bad_options_fail_fast(tmp_path, capsys):
    assert cli.main(["demo", "--size", "640by480", "--out", str(tmp_path / "o")]) == 2
    assert "size" in capsys.readouterr().err
    assert cli.main(["demo", "--fps", "500", "--out", str(tmp_path / "o")]) == 2
    assert "fps" in capsys.readouterr().err
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    import os

    if os.geteuid() == 0:
        # root writes anywhere: use a path under a regular file instead
        f = tmp_path / "file"
        f.write_text("x")
        target = f / "sub"
    else:
        target = ro / "sub"
    assert cli.main(["demo", "--out", str(target), "--no-progress"]) == 2
    assert "not writable" in capsys.readouterr().err
