"""Every failure a clear line, nothing half-done; and a CLI that explains itself."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.atomic import LOCK_NAME
from scara_mj.sim.scenario import run

USER_CTRLS = """
import numpy as np
from scara_mj.control import Controller

class NeedsArg(Controller):
    def __init__(self, drives):
        pass
    def __call__(self, t, q, qd, ref):
        return np.zeros(3)

class BadReset(Controller):
    def reset(self, model, dt):
        raise RuntimeError("no calibration file")
    def __call__(self, t, q, qd, ref):
        return np.zeros(3)

class BadCall(Controller):
    def __call__(self, t, q, qd, ref):
        if t > 0.0105:
            raise KeyError("gain table")
        return self.model.G(q)

class WrongShape(Controller):
    def __call__(self, t, q, qd, ref):
        return np.zeros(2)

class ReturnsNone(Controller):
    def __call__(self, t, q, qd, ref):
        return None

class Quiet(Controller):
    def __call__(self, t, q, qd, ref):
        return self.model.G(q) + 20.0 * (ref.q - q) + 2.0 * (ref.qd - qd)
"""


@pytest.fixture()
def user_ctrl(tmp_path, monkeypatch):
    (tmp_path / "user_ctrls_mod.py").write_text(USER_CTRLS)
    monkeypatch.syspath_prepend(str(tmp_path))
    # each test's module is its own file: forgotten after the test (a module name is imported
    # once per process, and another test's file of that name is refused)
    monkeypatch.delitem(sys.modules, "user_ctrls_mod", raising=False)
    yield tmp_path
    sys.modules.pop("user_ctrls_mod", None)


def _scenario(tmp_path, controller, duration=0.05, kind="hold"):
    traj = (
        'type = "hold"\ntarget = [0.2, 0.4, 0.05]\nduration = 0.04'
        if kind == "hold"
        else 'type = "quintic"\nq0 = [0.0, 0.3, 0.05]\nqf = [0.2, 0.5, 0.08]\nduration = 0.04'
    )
    p = tmp_path / f"s_{controller.split(':')[-1]}.toml"
    p.write_text(f'[controller]\nname = "{controller}"\n[trajectory]\n{traj}\n[sim]\nduration = {duration}\n')
    return p


def _run(argv, capsys):
    rc = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err.strip()
    return rc, err


@pytest.mark.parametrize(
    "cls, rc, text, written",
    [
        (
            "NeedsArg",
            2,
            "controller 'user_ctrls_mod:NeedsArg': NeedsArg.__init__() missing 1 required positional",
            False,
        ),
        ("BadReset", 1, "controller 'BadReset' failed in reset: RuntimeError: no calibration file", False),
        ("BadCall", 1, "controller 'BadCall' failed at t = 0.0110 s: KeyError: 'gain table'", True),
        ("WrongShape", 1, "returned shape (2,) at t = 0.0000 s", False),
        ("ReturnsNone", 1, "returned None at t = 0.0000 s", False),
    ],
)
def test_user_controller_failures_are_one_line(user_ctrl, tmp_path, capsys, cls, rc, text, written):
    out = tmp_path / f"out_{cls}"
    code, err = _run(["simulate", _scenario(tmp_path, f"user_ctrls_mod:{cls}"), "--out", out, "--no-progress"], capsys)
    assert code == rc and text in err and "\n" not in err and "Traceback" not in err, err
    if written:
        assert "partial log in" in err and (out / "log.npz").exists()
        m = json.loads((out / "metrics.json").read_text())
        assert "KeyError" in m["failed"]
    else:
        assert not out.exists(), "a failed start left an output folder behind"
        if rc == 1:
            assert "no step completed, nothing written" in err


def test_a_user_controller_is_named_by_its_class(user_ctrl, tmp_path, capsys):
    out = tmp_path / "quiet"
    code, _ = _run(["simulate", _scenario(tmp_path, "user_ctrls_mod:Quiet"), "--out", out, "--no-progress"], capsys)
    m = json.loads((out / "metrics.json").read_text())
    assert m["controller"] == "Quiet" and code in (0, 1)


@pytest.mark.parametrize("content", [b"", b"not a zip at all\n", b"PK\x03\x04truncated"])
def test_render_refuses_a_broken_log_in_one_line(tmp_path, capsys, content):
    bad = tmp_path / "log.npz"
    bad.write_bytes(content)
    code, err = _run(["render", bad, "--out", tmp_path / "v.mp4", "--no-progress"], capsys)
    assert code == 2 and "is not a scara-mj log" in err and "\n" not in err


def test_render_refuses_non_finite_positions(tmp_path, capsys):
    from scara_mj.scenarios import scenario_path
    from scara_mj.sim.scenario import load_scenario

    log = run(load_scenario(scenario_path("pick_and_place_fast")), duration=0.05)
    log.qpos_full[10:, 0] = np.nan
    log.save_npz(tmp_path / "nan.npz")
    code, err = _run(["render", tmp_path / "nan.npz", "--out", tmp_path / "v.mp4", "--no-progress"], capsys)
    assert code == 2 and "non-finite joint positions from t = 0.0100 s" in err


def test_a_folder_or_a_binary_file_as_the_scenario(tmp_path, capsys):
    code, err = _run(["simulate", tmp_path, "--out", tmp_path / "o"], capsys)
    assert code == 2 and "is a folder, not a TOML file" in err
    b = tmp_path / "b.toml"
    b.write_bytes(b"\xff\xfe\x00binary")
    code, err = _run(["simulate", b, "--out", tmp_path / "o"], capsys)
    assert code == 2 and "is not a text (UTF-8) file" in err and str(b) in err
    code, err = _run(["simulate", "no_such_scenario", "--out", tmp_path / "o"], capsys)
    assert code == 2 and "shipped: " in err and not (tmp_path / "o").exists()


def test_unwritable_outputs_are_refused_before_the_work(tmp_path, capsys, monkeypatch):
    import scara_mj.model.validate as val

    monkeypatch.setattr(val, "cross_validate", lambda *a, **k: pytest.fail("validated before checking --json"))
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, err = _run(["validate", "--samples", "3", "--json", blocker / "r.json"], capsys)
    assert code == 2 and "not writable" in err
    code, err = _run(["errata", "--write", blocker / "e.md"], capsys)
    assert code == 2 and "not writable" in err


def test_a_rejected_demo_scenario_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "demo_out"
    bad = tmp_path / "far.toml"
    bad.write_text(
        '[trajectory]\ntype = "pick_and_place"\n[[trajectory.objects]]\nname = "box"\n'
        "pick = [0.9, 0.0]\nplace = [0.15, 0.15]\n"
    )
    code, err = _run(["demo", "--scenario", bad, "--out", out, "--no-progress"], capsys)
    assert code == 2 and "out of reach" in err and not out.exists()


def test_two_runs_on_one_folder_are_refused(tmp_path, capsys):
    out = tmp_path / "busy"
    out.mkdir()
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / LOCK_NAME).write_text(str(other.pid))
        code, err = _run(["simulate", "paper_fixed_point", "--out", out, "--no-progress"], capsys)
        assert code == 2 and f"in use by another scara-mj run (pid {other.pid})" in err
    finally:
        other.kill()
        other.wait()
    # The run that held the lock is gone: its lock is taken over.
    code, _ = _run(["simulate", "paper_fixed_point", "--out", out, "--no-progress"], capsys)
    assert code == 0 and not (out / LOCK_NAME).exists()


def test_simulate_by_name_and_its_verdict(tmp_path, capsys):
    code, _ = _run(["simulate", "paper_fixed_point", "--out", tmp_path / "a", "--no-progress"], capsys)
    assert code == 0
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert m["verdict"]["passed"] is True
    # Too short to settle: the paper's fixed-point rule fails, and simulate says so by its exit code.
    short = tmp_path / "short.toml"
    short.write_text(
        '[trajectory]\ntype = "hold"\nq0 = [0.0, 0.0, 0.0]\ntarget = [1.0472, 0.5236, 0.15]\n'
        "duration = 0.2\n[sim]\nduration = 0.2\n"
    )
    code, _ = _run(["simulate", short, "--out", tmp_path / "b", "--no-progress"], capsys)
    m = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert code == 1 and m["verdict"]["passed"] is False


def test_version_list_and_help(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("scara-mj ")
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    for word in ("paper_path", "pick_and_place_fast", "sdre", "computed_torque", "industrial"):
        assert word in out
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, sp in sub.choices.items():
        for a in sp._actions:
            if a.dest != "help":
                assert a.help, f"scara-mj {name} {a.option_strings or a.dest} has no help text"


# PyOpenGL 3.1 fails inside ``import OpenGL.GL`` when MUJOCO_GL=osmesa has no libOSMesa (its
# platform object is None); PyOpenGL 4 imports and fails only when a context is made. The first
# is emulated by a stand-in ``OpenGL`` package that fails the way 3.1 does, so both are tested
# whichever release is installed.
_PYOPENGL_31_IMPORT_FAILURE = """raise AttributeError("'NoneType' object has no attribute 'glGetError'")\n"""


@pytest.mark.parametrize("pyopengl", ["installed", "3.1 import failure"])
def test_mujoco_gl_osmesa_without_the_library_refuses_only_rendering(tmp_path, pyopengl):
    import ctypes.util

    if ctypes.util.find_library("OSMesa") is not None:
        pytest.skip("libOSMesa is installed here: MuJoCo can start with it")
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
    if pyopengl != "installed":
        fake = tmp_path / "fake" / "OpenGL"
        (fake / "GL").mkdir(parents=True)
        (fake / "__init__.py").write_text("")
        (fake / "GL" / "__init__.py").write_text(_PYOPENGL_31_IMPORT_FAILURE)
        env["PYTHONPATH"] = str(tmp_path / "fake")

    def cli_run(*argv):
        return subprocess.run(
            [sys.executable, "-m", "scara_mj.apps.cli", *argv],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
            cwd=tmp_path,
        )

    # what does not render runs: the physics needs no GL
    r = cli_run("list")
    assert r.returncode == 0 and "paper_path" in r.stdout and r.stderr == ""
    r = cli_run("simulate", "paper_fixed_point", "--out", str(tmp_path / "sim"), "--no-progress")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "sim" / "log.npz").is_file() and "Traceback" not in r.stderr
    # what renders is refused in one line naming the library, before any work
    for argv, out in (
        (["render", str(tmp_path / "sim" / "log.npz"), "--out", str(tmp_path / "v.mp4")], "v.mp4"),
        (["simulate", "paper_fixed_point", "--out", str(tmp_path / "sv"), "--video"], "sv"),
        (["demo", "--out", str(tmp_path / "demo")], "demo"),
    ):
        r = cli_run(*argv)
        assert r.returncode == 2, (argv, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "headless rendering cannot start" in lines[0] and "libOSMesa" in lines[0], lines
        assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr
        assert not (tmp_path / out).exists()
    # the user's setting is theirs: nothing in the process switched it
    assert env["MUJOCO_GL"] == "osmesa"


def test_a_failed_gl_context_prints_no_clean_up_traceback(monkeypatch):
    """A GL context whose constructor fails raises from ``__del__`` (MuJoCo's osmesa context under
    PyOpenGL 4); the refusal is one error, nothing is printed behind it."""
    import mujoco

    from scara_mj.outputs import render

    class HalfBuilt:
        def __init__(self, *a, **k):
            raise RuntimeError("no context")

        def __del__(self):
            self._context.free()  # the attribute was never set, as in MuJoCo's

    class FailingRenderer:
        def __init__(self, *a, **k):
            self.ctx = HalfBuilt.__new__(HalfBuilt)
            HalfBuilt.__init__(self.ctx)

    import gc

    monkeypatch.setattr(mujoco, "Renderer", FailingRenderer)
    monkeypatch.setattr(render, "gl_backend_problem", lambda: None)
    printed = []  # what Python would print as "Exception ignored in ..."
    monkeypatch.setattr(sys, "unraisablehook", printed.append)
    with pytest.raises(render.RenderError, match="cannot start headless rendering: .*no context"):
        render._open_renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), render.VideoOptions())
    gc.collect()
    assert printed == [] and sys.unraisablehook == printed.append


def test_a_run_that_writes_nothing_leaves_no_earlier_runs_outputs(user_ctrl, tmp_path, capsys):
    """Issue 33 trial, item 5: a run that stopped before its first step ("no step completed,
    nothing written") left the previous run's metrics.json and log (of another controller)
    in its folder. A run removes the previous run's outputs of the folder when it starts:
    afterwards the folder holds this run's files, or none of them."""
    out = tmp_path / "so"
    good = _scenario(tmp_path, "pd")
    code, err = _run(["simulate", good, "--out", out, "--no-progress"], capsys)
    assert code in (0, 1), err  # 1: the hold's verdict
    assert json.loads((out / "metrics.json").read_text())["scenario"]
    (out / "video.mp4").write_bytes(b"an earlier run's video")
    (out / "notes.txt").write_text("mine")
    code, err = _run(
        ["simulate", _scenario(tmp_path, "user_ctrls_mod:WrongShape"), "--out", out, "--no-progress"], capsys
    )
    assert code == 1 and "no step completed, nothing written" in err, err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]  # what no run writes stays

    # a run that fails later replaces them all with its partial log
    _run(["simulate", good, "--out", out, "--no-progress"], capsys)
    code, err = _run(["simulate", _scenario(tmp_path, "user_ctrls_mod:BadCall"), "--out", out, "--no-progress"], capsys)
    assert code == 1 and "partial log in" in err, err
    assert "KeyError" in json.loads((out / "metrics.json").read_text())["failed"]
    assert sorted(p.name for p in out.iterdir()) == ["log.csv", "log.npz", "metrics.json", "notes.txt"]
