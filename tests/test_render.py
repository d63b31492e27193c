"""Headless rendering must run here (EGL, no display, no GPU): these tests never skip."""

import os

import imageio.v3 as iio
import numpy as np
import pytest

from scara_mj.apps import cli
from scara_mj.outputs.render import RenderError, VideoOptions, ensure_gl_backend, render_log
from scara_mj.sim.scenario import scenario_from_dict
from scara_mj.sim import runner

TINY = {"name": "tiny", "trajectory": {"type": "pick_and_place", "q0": [0.0, 1.3, 0.0], "dwell": 0.1,
        "objects": [{"name": "box", "pick": [0.22, -0.05], "place": [0.15, 0.15]}]}}


@pytest.fixture(scope="module")
def short_log():
    sc = scenario_from_dict(TINY)
    return runner.run(sc, duration=1.0)


def test_gl_backend_is_egl_and_consistent():
    assert ensure_gl_backend() == os.environ["MUJOCO_GL"] == "egl"
    assert os.environ["PYOPENGL_PLATFORM"] == "egl"


def test_two_videos_in_a_row_decode_with_expected_frames(short_log, tmp_path):
    opts = VideoOptions(width=160, height=128, fps=12.0)
    infos = []
    for name in ("a.mp4", "b.mp4"):            # the second video must not come out black
        info = render_log(short_log, tmp_path / name, gif=tmp_path / (name + ".gif"), options=opts)
        infos.append(info)
        frames = iio.imread(tmp_path / name)
        assert frames.shape == (12, 128, 160, 3)
        assert frames.mean() > 20                      # not blank
        assert np.abs(frames[-1].astype(float) - frames[0]).mean() > 0.5   # the arm moves
        assert np.std(frames[0]) > 10                  # structure, not a flat colour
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
    assert cli.main(["render", str(tmp_path / "log.npz"), "--out", str(tmp_path / "v.mp4"),
                     "--size", "160x128", "--fps", "10", "--no-progress"]) == 0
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
    assert cli.main(["demo", "--scenario", str(sc), "--out", str(out), "--size", "160x128", "--fps", "8",
                     "--no-figures", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "placement error" in text and "real-time factor" in text
    for f in ("pick_and_place.mp4", "preview.gif", "metrics.json", "log.npz", "log.csv"):
        assert (out / f).stat().st_size > 0, f
    import json
    m = json.loads((out / "metrics.json").read_text())
    assert m["all_placed_within_5mm"] and m["objects"][0]["placement_error_m"] < 0.005
