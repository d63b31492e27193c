"""Importing a URDF or MJCF of a hinge-hinge-slide arm (issue 35).

Truths: Pinocchio on the ORIGINAL URDF (``buildModelFromUrdf``; a wrist locked by
``buildReducedModel``) and MuJoCo on the original MJCF, at random states, 1e-12 relative for
M, C, G, the passive forces and C qd + G; the generating design (signs, joint names,
lengths); the parameters a file was exported from (the round trip, 1e-15); the exact message
of each refusal. The files are made by ``tests/robot_files.py`` (random robots with the quirks
of CAD exports), none is copied from elsewhere.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import robot_files as rf

from scara_mj.model.importer import RobotImportError, import_robot
from scara_mj.model.params import PRESETS, load_params, load_source, preset
from scara_mj.model.validate import compare_with_source

pin = pytest.importorskip("pinocchio")

TOL = 1e-12
KEYS = ("M", "C", "Cqd", "G", "passive", "bias")


def _write(tmp_path, text: str, name: str = "robot.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _check(errors: dict, keys=KEYS, tol=TOL):
    for k in keys:
        if k in errors:
            assert errors[k] <= tol, (k, errors)


@pytest.mark.parametrize("seed", range(9))
def test_cad_like_urdf_equals_pinocchio_on_the_original_file(tmp_path, seed):
    rng = np.random.default_rng(100 + seed)
    wrist = (None, "before", "after")[seed % 3]
    r = rf.design(rng, wrist=wrist)
    path = _write(tmp_path, rf.urdf(r, rng))
    imp = import_robot(path)
    assert imp.source["joints"] == ["j1", "j2", "j3"] and tuple(imp.source["sign"]) == r.signs
    assert imp.source["locked"] == ([] if wrist is None else ["jw"])
    if wrist:
        lumped = "link2" if wrist == "before" else "quill"
        assert f"wrist joint 'jw' locked at 0 rad, its links lumped into {lumped}" in imp.notes
    L1 = np.hypot(*(r.links["link2"].o - r.links["link1"].o)[:2])
    assert imp.params.link1_length == pytest.approx(L1, rel=1e-14)
    # off-axis COMs and rotated inertia frames: the lateral offsets are not 0
    assert abs(imp.params.link1_com_lateral) > 1e-6 and abs(imp.params.link2_com_lateral) > 1e-6
    errors = compare_with_source(imp, samples=30, seed=seed)
    assert set(errors) == set(KEYS)
    _check(errors)
    assert errors["passive"] <= TOL  # damping 0.3, 0.2, 2.0 in the file


@pytest.mark.parametrize("seed", range(4))
def test_rounded_angles_are_snapped_and_said(tmp_path, seed):
    """CAD writes 1.5708 for pi/2: taken as pi/2 (said in the notes); the parameters equal
    Pinocchio on the file with those angles snapped, and differ from the file as written by
    no more than the rounding (7e-6 rad) makes."""
    rng = np.random.default_rng(200 + seed)
    r = rf.design(rng, wrist=(None, "before", "after", None)[seed], rounded=True)
    text = rf.urdf(r, rng, rounded=True)
    assert re.search(r'rpy="[^"]*(1\.5708|3\.1416)', text)
    imp = import_robot(_write(tmp_path, text))
    assert any(re.search(r"taken as -?(pi/2|pi|3\*pi/2) \(\d", n) for n in imp.notes), imp.notes
    _check(compare_with_source(imp, samples=20, seed=seed, snapped=True))
    as_written = compare_with_source(imp, samples=20, seed=seed)
    assert max(as_written.values()) <= 1e-3


@pytest.mark.parametrize("seed", range(4))
def test_mjcf_equals_mujoco_on_the_original_file(tmp_path, seed):
    rng = np.random.default_rng(300 + seed)
    r = rf.design(rng, wrist=(None, "before", "after", "after")[seed])
    imp = import_robot(_write(tmp_path, rf.mjcf(r), "robot.xml"))
    assert imp.source["format"] == "mjcf" and tuple(imp.source["sign"]) == r.signs
    _check(compare_with_source(imp, samples=30, seed=seed))
    # the same robot as URDF gives the same parameters
    other = import_robot(_write(tmp_path, rf.urdf(r, rng)))
    a, b = imp.params.to_dict(), other.params.to_dict()
    for k in ("link1_length", "link2_length", "link1_mass", "link2_mass", "quill_mass", "link1_inertia"):
        assert a[k] == pytest.approx(b[k], rel=1e-12), k
    assert imp.params.force_limits == other.params.force_limits


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_round_trip_through_urdf_to_1e15(tmp_path, name):
    """export URDF -> import -> the same parameters, field by field (1e-15 relative), but for
    what URDF cannot say (joint springs, armature)."""
    from scara_mj.model.urdf import write_urdf

    p = preset(name)
    imp = import_robot(write_urdf(p, tmp_path / "arm.urdf"))
    want = p.replace(stiffness=(0.0, 0.0, 0.0), spring_ref=(0.0, 0.0, 0.0), armature=(0.0, 0.0, 0.0))
    got = imp.params.to_dict()
    for k, v in want.to_dict().items():
        if k == "name":
            continue
        np.testing.assert_allclose(got[k], v, rtol=1e-15, atol=1e-17, err_msg=k)
    assert imp.source["sign"] == [1, 1, 1] and np.allclose(imp.source["offset"], 0.0, atol=1e-17)
    assert imp.source["joints"] == ["theta1", "theta2", "d3"] and imp.source["velocity_limits"] == [100.0] * 3


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_round_trip_through_mjcf(tmp_path, name):
    """The package's own MJCF (springs and armature included) imports back to the preset."""
    from scara_mj.model.mjcf import write_model

    p = preset(name).replace(armature=(0.01, 0.02, 0.03))
    imp = import_robot(write_model(p, tmp_path / "arm.xml"))
    got = imp.params.to_dict()
    for k, v in p.to_dict().items():
        if k != "name":
            np.testing.assert_allclose(got[k], v, rtol=1e-14, atol=1e-16, err_msg=k)
    _check(compare_with_source(imp, samples=20))


def test_export_import_export_gives_the_same_file(tmp_path):
    from scara_mj.model.urdf import urdf_text, write_urdf

    p = preset("realistic").replace(link2_com_lateral=0.01, quill_com_x=0.002, frictionloss=(0.1, 0.2, 0.3))
    first = urdf_text(p)
    again = urdf_text(import_robot(write_urdf(p, tmp_path / "a.urdf")).params.replace(name=p.name))
    num = lambda t: [float(x) for x in re.findall(r"-?\d+\.\d+(?:e-?\d+)?", t)]  # noqa: E731
    assert re.sub(r"-?\d+\.\d+(?:e-?\d+)?", "#", first) == re.sub(r"-?\d+\.\d+(?:e-?\d+)?", "#", again)
    np.testing.assert_allclose(num(again), num(first), rtol=1e-14, atol=1e-17)


def test_the_parameter_file_says_how_the_joints_map(tmp_path, capsys):
    from scara_mj.apps.cli import main

    rng = np.random.default_rng(7)
    r = rf.design(rng, wrist="after")
    src = _write(tmp_path, rf.urdf(r, rng))
    out = tmp_path / "robot.toml"
    assert main(["model", "--from", str(src), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "locked" in text and "jw" in text and str(out) in text
    p, source = load_params(out), load_source(out)
    imp = import_robot(src)
    assert p == imp.params
    assert source["joints"] == ["j1", "j2", "j3"] and source["locked"] == ["jw"] and source["locked_at"] == [0.0]
    assert source["sign"] == list(r.signs) and source["file"] == str(src)
    # q = sign * q_file + offset: the file's zero pose is the package's offset
    q_file = rng.uniform(-0.5, 0.5, 3)
    np.testing.assert_allclose(imp.to_package(q_file), np.array(r.signs) * q_file + source["offset"])
    # validate runs on the imported file
    assert main(["validate", "--params", str(out), "--samples", "20", "--tol", "1e-12"]) == 0
    assert "PASS" in capsys.readouterr().out


def test_a_kinematics_only_file_needs_masses(tmp_path, capsys):
    from scara_mj.apps.cli import main

    rng = np.random.default_rng(8)
    r = rf.design(rng, extra_links=False)
    for lk in ("link1", "link2", "quill"):
        r.links[lk].mass = 0.0
    path = _write(tmp_path, rf.urdf(r, rng))
    with pytest.raises(RobotImportError) as e:
        import_robot(path)
    assert str(e.value) == (
        f"{path}: no mass moves as link1 (link(s) 'link1', carried by joint 'j1'): a link without <inertial>; "
        "add one or give the mass (masses={'link1': KG}, scara-mj model --from ... --mass link1=KG)"
    )
    imp = import_robot(path, masses={"link1": 2.0, "link2": 1.0, "quill": 0.3})
    assert (imp.params.link1_mass, imp.params.link2_mass, imp.params.quill_mass) == (2.0, 1.0, 0.3)
    L1 = imp.params.link1_length
    assert imp.params.link1_inertia == pytest.approx(2.0 * L1 * L1 / 12.0, rel=1e-14)
    assert imp.params.link1_com == pytest.approx(0.5, rel=1e-12) and abs(imp.params.link1_com_lateral) < 1e-12
    assert any("uniform rod" in n for n in imp.notes)
    out = tmp_path / "p.toml"
    argv = [
        "model",
        "--from",
        str(path),
        "--out",
        str(out),
        "--mass",
        "link1=2",
        "--mass",
        "link2=1",
        "--mass",
        "quill=0.3",
    ]
    assert main(argv) == 0
    assert load_params(out).link1_mass == 2.0
    assert main(["model", "--from", str(path), "--out", str(out), "--mass", "link1"]) == 2
    assert "--mass 'link1': expected BODY=KG" in capsys.readouterr().err


# ---- refusals: one line each, naming the joint or link ----------------------------------------
def _base(tmp_path, seed=0, **kw):
    rng = np.random.default_rng(seed)
    return rf.design(rng, **kw), rng


def _refusal(path) -> str:
    with pytest.raises(RobotImportError) as e:
        import_robot(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(path))
    return msg[len(str(path)) + 2 :]


def test_refuses_a_tilted_axis(tmp_path):
    import xml.etree.ElementTree as ET

    r, rng = _base(tmp_path)
    root = ET.fromstring(rf.urdf(r, rng))
    axis = next(j for j in root.iter("joint") if j.get("name") == "j2").find("axis")
    a = np.array([float(x) for x in axis.get("xyz").split()])
    b = np.roll(a, 1)  # a unit vector at right angles to it (a is a signed basis vector)
    axis.set("xyz", " ".join(repr(float(x)) for x in math.cos(0.1) * a + math.sin(0.1) * b))
    msg = _refusal(_write(tmp_path, ET.tostring(root, encoding="unicode")))
    assert msg.startswith("joint 'j2': its axis (") and msg.endswith(
        "in the root frame) is 5.73 deg off the vertical (gravity); expected every joint axis parallel to gravity "
        "within 0.0001 rad"
    )


def test_refuses_a_tilted_robot(tmp_path):
    r, rng = _base(tmp_path, 1)
    tilt = np.array([[math.cos(0.01), 0, math.sin(0.01)], [0, 1, 0], [-math.sin(0.01), 0, math.cos(0.01)]])
    for lk in r.links.values():
        if lk.name != "world":
            lk.R, lk.o = tilt @ lk.R, tilt @ lk.o
            if lk.inertia is not None and lk.mass > 0:
                lk.com, lk.inertia, lk.inertial_R = tilt @ lk.com, tilt @ lk.inertia @ tilt.T, tilt @ lk.inertial_R
    for j in r.joints:
        j.axis_world = tilt @ j.axis()
    msg = _refusal(_write(tmp_path, rf.urdf(r, rng)))
    assert msg.startswith("joint 'j1': its axis (") and "0.573 deg off the vertical" in msg


def test_refuses_a_floating_base(tmp_path):
    r, rng = _base(tmp_path)
    r.joints[0].kind = "floating"
    assert _refusal(_write(tmp_path, rf.urdf(r, rng))) == (
        "joint 'world_fixed' is 'floating': a floating base; expected the arm fixed to its base"
    )


def test_refuses_a_closed_chain(tmp_path):
    r, rng = _base(tmp_path)
    r.joints.append(rf.Joint("loop", "fixed", "base_link", "link2"))
    msg = _refusal(_write(tmp_path, rf.urdf(r)))
    assert msg == (
        "link 'link2' is the child of joints 'j2' and 'loop': a closed chain; expected a tree (an open chain of joints)"
    )


def test_refuses_a_mimic_joint(tmp_path):
    r, rng = _base(tmp_path)
    r.joints[-2].extra = '    <mimic joint="j1" multiplier="1"/>\n'
    name = r.joints[-2].name
    assert _refusal(_write(tmp_path, rf.urdf(r, rng))) == (
        f"joint {name!r} has <mimic>: a mimic joint (coupled to another); expected independent joints"
    )


def test_refuses_a_joint_type_outside_the_pattern(tmp_path):
    r, rng = _base(tmp_path)
    next(j for j in r.joints if j.name == "j2").kind = "prismatic"
    assert _refusal(_write(tmp_path, rf.urdf(r, rng))) == (
        "joint 'j2' is prismatic where the pattern has a revolute joint; expected revolute, revolute, prismatic "
        "(and at most one wrist revolute about the quill, before or after it); the file's moving joints: "
        "'j1' (revolute), 'j2' (prismatic), 'j3' (prismatic)"
    )


def test_refuses_a_second_branch_of_joints(tmp_path):
    r, rng = _base(tmp_path)
    r.links["finger"] = rf.Link("finger", r.links["quill"].R, r.links["quill"].o)
    r.joints.append(rf.Joint("finger_joint", "prismatic", "link2", "finger", 1.0, 0.0, 0.01))
    assert _refusal(_write(tmp_path, rf.urdf(r, rng))) == (
        "joints 'j3', 'finger_joint' branch from the same link; expected one chain of joints (hinge, hinge, slide)"
    )


def test_refuses_millimetres(tmp_path):
    r, rng = _base(tmp_path, scale=1000.0)
    msg = _refusal(_write(tmp_path, rf.urdf(r, rng)))
    assert msg.startswith("link lengths L1 = ") and msg.endswith(
        "longer than 20 m, they look like millimetres; URDF and MJCF lengths are metres (scale by 0.001)"
    )


def test_refuses_a_free_joint_and_an_equality_in_mjcf(tmp_path):
    r, rng = _base(tmp_path)
    text = rf.mjcf(r)
    free = text.replace(
        '<body name="base_link"', '<body name="base_link">\n<freejoint name="float"/>\n<body name="b2"', 1
    )
    free = free.replace("  </worldbody>", "  </body>\n  </worldbody>")
    assert _refusal(_write(tmp_path, free, "free.xml")) == (
        "joint 'float' of body 'base_link' is a free joint: a floating base; expected the arm fixed to the world"
    )
    eq = text.replace("</mujoco>", '  <equality><joint name="couple" joint1="j1" joint2="j2"/></equality>\n</mujoco>')
    assert _refusal(_write(tmp_path, eq, "eq.xml")) == (
        "equality 'couple' (joint): a closed chain or coupled (mimic) joints; expected an open chain of "
        "independent joints"
    )


def test_refuses_what_is_not_a_robot(tmp_path):
    path = _write(tmp_path, "<sdf/>", "x.sdf")
    assert _refusal(path) == "the root element is <sdf>: neither a URDF (<robot>) nor an MJCF (<mujoco>)"
    assert _refusal(_write(tmp_path, "<robot>", "bad.urdf")).startswith("not valid XML (")
    with pytest.raises(RobotImportError, match="no such file"):
        import_robot(tmp_path / "missing.urdf")
    with pytest.raises(RobotImportError, match=r"masses: unknown body 'link3'; choose among link1, link2, quill"):
        import_robot(path, masses={"link3": 1.0})


def test_the_source_table_is_checked(tmp_path):
    from scara_mj.model.params import params_toml

    text = params_toml(preset("paper"))
    good = (
        '\n[source]\nfile = "a.urdf"\nformat = "urdf"\njoints = ["a", "b", "c"]\nsign = [1, -1, 1]\n'
        "offset = [0.0, 0.1, 0.2]\n"
    )
    path = tmp_path / "p.toml"
    path.write_text(text + good)
    assert load_params(path) == preset("paper")
    assert load_source(path)["sign"] == [1, -1, 1] and load_source(path)["locked"] == []
    for bad, msg in (
        (good.replace("[1, -1, 1]", "[1, 2, 1]"), "sign = [1, 2, 1]: expected 3 signs, each 1 or -1"),
        (good.replace('["a", "b", "c"]', '["a", "b"]'), "joints = ['a', 'b']: expected a list of 3 strings"),
        (good + "lock = 1\n", "[source] unknown key(s) 'lock'"),
        (good + 'locked = ["w"]\n', "locked_at = []: expected one finite number per locked joint"),
    ):
        path.write_text(text + bad)
        with pytest.raises(ValueError, match=re.escape(msg)):
            load_params(path)


def test_import_options_are_refused_without_from(tmp_path, capsys):
    from scara_mj.apps.cli import main

    out = str(tmp_path / "a.xml")
    assert main(["model", "--preset", "paper", "--out", out, "--mass", "link1=1"]) == 2
    assert "--mass, --lock-at, --no-snap: only with --from ROBOT" in capsys.readouterr().err
    src = tmp_path / "arm.urdf"
    from scara_mj.model.urdf import write_urdf

    write_urdf(preset("paper"), src)
    assert main(["model", "--from", str(src), "--format", "urdf", "--out", str(tmp_path / "p.toml")]) == 2
    assert "--format: not with --from" in capsys.readouterr().err
    assert main(["model", "--from", str(src), "--out", out]) == 2
    assert "--out '" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: --from and --preset exclude each other
        main(["model", "--from", str(src), "--preset", "thin_rod", "--out", str(tmp_path / "p.toml")])


def test_a_slightly_tilted_arm_is_exact_with_snap_false(tmp_path):
    """The whole arm tilted by 2e-5 rad (every axis parallel, none vertical): by default the
    tilt is neglected (said), and the model differs from the file by about the tilt; with
    snap=False the base frame follows joint 1's axis and gravity gets the horizontal part,
    and the model equals Pinocchio's on the file to 1e-12."""
    r, rng = _base(tmp_path, 3)
    a = 2e-5
    tilt = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    for lk in r.links.values():
        if lk.name != "world":
            lk.R, lk.o = tilt @ lk.R, tilt @ lk.o
            if lk.inertia is not None and lk.mass > 0:
                lk.com, lk.inertia, lk.inertial_R = tilt @ lk.com, tilt @ lk.inertia @ tilt.T, tilt @ lk.inertial_R
    for j in r.joints:
        j.axis_world = tilt @ j.axis()
    path = _write(tmp_path, rf.urdf(r, rng))
    neglected = import_robot(path)  # the tilt taken as rounding (2e-5 < tol) or neglected
    assert any("(2e-05 rad off)" in n or "rad off the vertical, neglected" in n for n in neglected.notes)
    assert 1e-7 < max(compare_with_source(neglected, samples=20).values()) < 1e-3
    exact = import_robot(path, snap=False)
    assert any("gravity [" in n and "in the base frame" in n for n in exact.notes)
    g = exact.params.gravity
    assert math.hypot(g[0], g[1]) == pytest.approx(9.81 * math.sin(a), rel=1e-6)
    _check(compare_with_source(exact, samples=20))


# ---- a new user's trial: compare_with_source and the messages of model --from -----------------------
def _kinematics_only(tmp_path):
    r = rf.design(np.random.default_rng(8), extra_links=False)
    for lk in ("link1", "link2", "quill"):
        r.links[lk].mass = 0.0
    return _write(tmp_path, rf.urdf(r, np.random.default_rng(8)))


def test_compare_with_source_refuses_masses_the_file_does_not_have(tmp_path):
    imp = import_robot(_kinematics_only(tmp_path), masses={"link1": 2.0, "link2": 1.0, "quill": 0.3})
    assert imp.given_masses == ("link1", "link2", "quill")
    with pytest.raises(ValueError) as e:  # main: inf for every term (Pinocchio sees no mass)
        compare_with_source(imp, samples=5)
    assert str(e.value) == (
        "compare_with_source: the original file has no inertials for link1, link2, quill (their masses given "
        "by masses=): there is nothing to compare the given masses with"
    )
    assert import_robot(_write(tmp_path, rf.urdf(rf.design(np.random.default_rng(8))), "b.urdf")).given_masses == ()


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_model_from_names_its_options_as_typed(tmp_path, capsys):
    from scara_mj.apps.cli import main

    kin = _kinematics_only(tmp_path)
    full = _write(tmp_path, rf.urdf(rf.design(np.random.default_rng(8), extra_links=False)), "full.urdf")
    out = tmp_path / "p.toml"
    rest = ["--mass", "link2=1", "--mass", "quill=0.3"]
    cases = [  # main: "masses: link1 = nan: ...", "lock_at = nan: ...", --lock-at ignored, the last --mass taken
        ([kin, "--mass", "link1=nan", *rest], "--mass link1=nan: must be a number > 0 (kg)"),
        (
            [kin, "--mass", "link1=2", "--mass", "link1=3", *rest],
            "--mass link1=3: link1 given twice (--mass link1=2); give each body once",
        ),
        ([kin, "--mass", "link3=1", *rest], "--mass link3=1.0: unknown body 'link3'; choose among link1, link2, quill"),
        ([full, "--mass", "link1=2"], "--mass link1=2.0: the file gives link1 an inertial"),
        ([full, "--lock-at", "nan"], "--lock-at = nan: expected a finite number (rad)"),
        ([full, "--lock-at", "1.0"], f"--lock-at: the file {full} has no wrist joint to lock"),
    ]
    for argv, msg in cases:
        assert main(["model", "--out", str(out), "--from", *map(str, argv)]) == 2
        assert _err_line(capsys).startswith(f"scara-mj model: error: {msg}"), msg
    assert not out.exists()
    with pytest.raises(RobotImportError) as e:
        import_robot(full, lock_at=1.0)
    assert str(e.value) == f"{full}: lock_at = 1.0: the file has no wrist joint to lock"
    assert main(["model", "--preset", "paper", "--out", str(tmp_path / "a.xml"), "--lock-at", "0"]) == 2
    assert "--mass, --lock-at, --no-snap: only with --from ROBOT" in _err_line(capsys)


def test_a_mass_0_a_folder_and_a_negative_moment_are_named(tmp_path):
    text = rf.urdf(rf.design(np.random.default_rng(8), extra_links=False))
    link2 = r'(<link name="link2">\s*<inertial>.*?<{}=")[^"]*'
    zero = _write(tmp_path, re.sub(link2.format("mass value"), r"\g<1>0.0", text, count=1, flags=re.S), "m0.urdf")
    assert _refusal(zero) == (  # main: "a link without <inertial>"
        "no mass moves as link2 (link(s) 'link2', carried by joint 'j2'): <inertial> of mass 0 ('link2'); give it "
        "a mass or give the mass (masses={'link2': KG}, scara-mj model --from ... --mass link2=KG)"
    )
    neg = _write(tmp_path, re.sub(link2.format("inertia .*?izz"), r"\g<1>-0.008", text, count=1, flags=re.S), "n.urdf")
    # main: "the imported parameters are not valid: link2_inertia = ...: must be > 0" (or nothing)
    assert _refusal(neg) == "link 'link2': inertia izz = -0.008 about its COM must be >= 0"
    (tmp_path / "dd").mkdir()
    assert _refusal(tmp_path / "dd") == "a folder, not a file (expected a URDF or an MJCF)"  # main: "no such file"


def test_the_source_table_refuses_a_joint_named_twice(tmp_path):
    from scara_mj.model.params import params_toml

    head = params_toml(preset("paper")) + '\n[source]\nfile = "a.urdf"\nformat = "urdf"\nsign = [1, 1, 1]\n'
    path = tmp_path / "p.toml"
    for tail, msg in (
        ('joints = ["a", "a", "c"]\n', "[source] joints name 'a' more than once"),
        ('joints = ["a", "b", "c"]\nlocked = ["c"]\nlocked_at = [0.0]\n', "[source] joints and locked name 'c' more"),
    ):
        path.write_text(head + tail + "offset = [0.0, 0.0, 0.0]\n")
        with pytest.raises(ValueError, match=re.escape(msg)):  # main: loaded
            load_params(path)
