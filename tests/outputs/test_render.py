"""Headless rendering must run here (EGL, no display, no GPU): these tests never skip."""

import os
import subprocess
import sys
import textwrap

import imageio.v3 as iio
import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.outputs.render import RenderError, VideoOptions, ensure_gl_backend, render_log
from scara_mj.sim.scenario import run, scenario_from_dict

TINY = {
    "name": "tiny",
    "trajectory": {
        "type": "pick_and_place",
        "q0": [0.0, 1.3, 0.0],
        "dwell": 0.1,
        "objects": [{"name": "box", "pick": [0.22, -0.05], "place": [0.15, 0.15]}],
    },
}


@pytest.fixture(scope="module")
def short_log():
    sc = scenario_from_dict(TINY)
    return run(sc, duration=1.0)


def test_gl_backend_is_egl_unless_the_user_chose_and_the_environment_is_left_alone(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    assert ensure_gl_backend() == "egl" and "MUJOCO_GL" not in os.environ and "PYOPENGL_PLATFORM" not in os.environ
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert ensure_gl_backend() == "osmesa"


def test_a_video_without_MUJOCO_GL_renders_headless_and_changes_no_variable(tmp_path):
    """MuJoCo imported with no MUJOCO_GL picks GLFW (a display); a render then makes its own
    EGL context, and the process environment stays as it was."""
    code = textwrap.dedent(f"""
        import os
        from scara_mj.sim.scenario import run, scenario_from_dict
        from scara_mj.outputs.render import render_log, VideoOptions
        before = dict(os.environ)
        log = run(scenario_from_dict({{"trajectory": {{"type": "hold", "target": [0.3, 0.5, 0.05],
                                                               "duration": 0.3}}}}), duration=0.3)
        info = render_log(log, {str(tmp_path / "v.mp4")!r}, options=VideoOptions(width=160, height=128, fps=10))
        print(info["mean_intensity"] > 20, dict(os.environ) == before)
    """)
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "True"]
    assert iio.imread(tmp_path / "v.mp4").shape == (3, 128, 160, 3)


def test_two_videos_in_a_row_decode_with_expected_frames(short_log, tmp_path):
    opts = VideoOptions(width=160, height=128, fps=12.0)
    infos = []
    for name in ("a.mp4", "b.mp4"):  # the second video must not come out black
        info = render_log(short_log, tmp_path / name, gif=tmp_path / (name + ".gif"), options=opts)
        infos.append(info)
        frames = iio.imread(tmp_path / name)
        assert frames.shape == (12, 128, 160, 3)
        assert frames.mean() > 20  # not blank
        assert np.abs(frames[-1].astype(float) - frames[0]).mean() > 0.5  # the arm moves
        assert np.std(frames[0]) > 10  # structure, not a flat colour
        g = iio.imread(tmp_path / (name + ".gif"))
        assert g.shape[0] == 6 and g.shape[1:3] == (64, 80)
    assert abs(infos[0]["mean_intensity"] - infos[1]["mean_intensity"]) < 1.0
    assert not list(tmp_path.glob(".*tmp*"))


def test_bad_video_options(short_log, tmp_path):
    with pytest.raises(ValueError, match="fps"):
        render_log(short_log, tmp_path / "x.mp4", options=VideoOptions(fps=0.5))
    with pytest.raises(ValueError, match="multiples of 16"):
        render_log(short_log, tmp_path / "x.mp4", options=VideoOptions(width=650))
    assert not (tmp_path / "x.mp4").exists()


def test_mismatched_gl_variables_are_refused(monkeypatch):
    monkeypatch.setenv("PYOPENGL_PLATFORM", "osmesa")
    with pytest.raises(RenderError, match="same"):
        ensure_gl_backend()


def test_render_command_replays_a_saved_log(short_log, tmp_path, capsys):
    short_log.save_npz(tmp_path / "log.npz")
    assert (
        cli.main(
            [
                "render",
                str(tmp_path / "log.npz"),
                "--out",
                str(tmp_path / "v.mp4"),
                "--size",
                "160x128",
                "--fps",
                "10",
                "--no-progress",
            ]
        )
        == 0
    )
    assert iio.imread(tmp_path / "v.mp4").shape == (10, 128, 160, 3)
    assert cli.main(["render", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "w.mp4")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_demo_end_to_end_small(tmp_path, capsys):
    sc = tmp_path / "one.toml"
    sc.write_text("""
name = "one"
[trajectory]
type = "pick_and_place"
q0 = [0.0, 1.3, 0.0]
dwell = 0.1
[[trajectory.objects]]
name = "box"
pick = [0.22, -0.05]
place = [0.15, 0.15]
""")
    out = tmp_path / "renders"
    assert (
        cli.main(
            [
                "demo",
                "--scenario",
                str(sc),
                "--out",
                str(out),
                "--size",
                "160x128",
                "--fps",
                "8",
                "--no-figures",
                "--no-progress",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "placement error" in text and "real-time factor" in text
    for f in ("one.mp4", "preview.gif", "metrics.json", "log.npz", "log.csv"):
        assert (out / f).stat().st_size > 0, f
    import json

    m = json.loads((out / "metrics.json").read_text())
    assert m["passed"] and m["all_placed_within_5mm"] and m["objects"][0]["placement_error_m"] < 0.005


# ---- in the style of MuJoCo's renderer tests -------------------------------------------------
def _scene_frame(profile="fast", camera="overview", width=320, height=240):
    """One frame of the tiny pick-and-place scene at rest, and the renderer's scene."""
    import mujoco

    from scara_mj.outputs.render import PROFILES, _apply_profile, model_for_log

    log = run(scenario_from_dict(TINY), duration=0.01)
    model, _ = model_for_log(log)
    _apply_profile(model, PROFILES[profile], camera)
    data = mujoco.MjData(model)
    data.qpos[:] = log.qpos_full[-1]
    mujoco.mj_forward(model, data)
    r = mujoco.Renderer(model, height, width)
    r.update_scene(data, camera=camera)
    r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = PROFILES[profile].shadows
    frame = r.render()
    return model, data, r, frame


@pytest.mark.parametrize("camera", ["overview", "top"])
def test_a_box_of_known_colour_appears_where_the_projection_puts_it(camera):
    import mujoco

    from scara_mj.outputs.render import project
    from scara_mj.sim.worlds.pickplace import PALETTE

    model, data, r, frame = _scene_frame(camera=camera)
    try:
        box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "box")
        uv, front = project(r.scene, data.xpos[box][None], 320, 240)
        assert front[0]
        u, v = int(round(uv[0, 0])), int(round(uv[0, 1]))
        patch = frame[max(0, v - 2) : v + 3, max(0, u - 2) : u + 3].reshape(-1, 3).astype(float)
        rgb = np.array(PALETTE[0][:3]) * 255  # the first object's colour (red-orange)
        # Lit and shaded, but that colour's hue: red channel dominant, far from the floor's grey.
        best = patch[np.argmax(patch[:, 0] - patch[:, 2])]
        assert best[0] > best[2] + 40 and best[0] > best[1] + 25, (camera, u, v, patch)
        assert np.dot(best / np.linalg.norm(best), rgb / np.linalg.norm(rgb)) > 0.9
        # Far from the box the image is not that colour.
        far = frame[5:15, 5:15].reshape(-1, 3).astype(float)
        assert not np.any((far[:, 0] > far[:, 2] + 40) & (far[:, 0] > far[:, 1] + 25))
    finally:
        r.close()


def test_frames_are_not_blank_and_change_in_both_profiles(short_log, tmp_path):
    for prof in ("fast", "quality"):
        info = render_log(
            short_log, tmp_path / f"{prof}.mp4", options=VideoOptions(width=160, height=128, fps=10, profile=prof)
        )
        frames = iio.imread(tmp_path / f"{prof}.mp4").astype(float)
        assert info["profile"] == prof and frames.shape[0] == 10
        assert all(f.std() > 10 for f in frames)  # structure in every frame
        assert np.abs(np.diff(frames, axis=0)).mean(axis=(1, 2, 3)).max() > 0.2  # the arm moves


def test_the_gif_plays_as_long_as_the_motion(short_log, tmp_path):
    from PIL import Image

    from scara_mj.outputs.render import gif_durations_ms

    render_log(short_log, None, gif=tmp_path / "p.gif", options=VideoOptions(width=160, height=128, fps=30))
    im = Image.open(tmp_path / "p.gif")
    total, n = 0, 0
    for i in range(im.n_frames):
        im.seek(i)
        total += im.info["duration"]
        n += 1
    # 1.0 s of motion at 30 fps, every 2nd frame: 15 GIF frames whose delays sum to 1.0 s
    # (a constant 2/30 s delay would be cut to 60 ms: 0.9 s).
    assert n == 15 and abs(total - 1000) <= 5, (n, total)
    assert sum(gif_durations_ms(np.arange(226) * 2 / 30, 15.08)) == 15080
    assert set(gif_durations_ms(np.arange(10) * 2 / 30, 20 / 30)) == {60, 70}


def test_any_run_renders_from_its_log_alone(tmp_path):
    from scara_mj.scenarios import scenario_path
    from scara_mj.sim.log import SimLog
    from scara_mj.sim.scenario import load_scenario

    sc = load_scenario(scenario_path("paper_path"))
    for physics in ("mujoco", "analytic"):
        log = run(sc, physics=physics, duration=0.5)
        assert log.qpos_full is None
        log.save_npz(tmp_path / f"{physics}.npz")
        info = render_log(
            SimLog.load_npz(tmp_path / f"{physics}.npz"),
            tmp_path / f"{physics}.mp4",
            options=VideoOptions(width=160, height=128, fps=10, profile="fast"),
        )
        frames = iio.imread(tmp_path / f"{physics}.mp4")
        assert info["frames"] == 5 and frames.std() > 10


def test_simulate_writes_a_video_when_asked(tmp_path):
    out = tmp_path / "o"
    assert cli.main(["simulate", "paper_path", "--out", str(out), "--video", "--profile", "fast", "--no-progress"]) == 0
    assert iio.imread(out / "video.mp4").shape[1:] == (480, 640, 3) and (out / "preview.gif").stat().st_size > 0
