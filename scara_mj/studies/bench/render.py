"""The bench's ``render`` part: the whole video path against MuJoCo's renderer alone."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ...outputs.render import VideoOptions, render_log
from ...scenarios import scenario_path
from ...sim.scenario import load_scenario, run

__all__ = ["bench_render"]


def bench_render(frames: int | None = None) -> dict:
    """The whole video path (render, overlay, caption, H.264, GIF) at 640x480 on the
    three-box pick-and-place (the demo's video: its whole plan, 452 frames at 30 fps, or
    the first ``frames``), in both profiles, against MuJoCo's Renderer alone drawing the
    same frames as the scene ships (the baseline, measured in the same run)."""
    import mujoco

    from ...outputs.render import model_for_log, open_renderer

    sc = load_scenario(scenario_path("pick_and_place_fast"))
    log = run(sc, duration=frames / 30.0) if frames else run(sc)
    assert log.qpos_full is not None  # a pick-and-place scene records every qpos
    frames = int(np.floor((log.t[-1] + 1e-3) * 30.0))
    model, _ = model_for_log(log)
    data = mujoco.MjData(model)
    r = open_renderer(model, 640, 480)  # MuJoCo's Renderer, on the headless backend
    idx = np.minimum(np.round(np.arange(frames) / 30.0 / 1e-3).astype(int), len(log.t) - 1)
    t0 = time.perf_counter()
    for k in idx:
        data.qpos[:] = log.qpos_full[k]
        mujoco.mj_forward(model, data)
        r.update_scene(data, camera="overview")
        r.render()
    base = frames / (time.perf_counter() - t0)
    r.close()
    out: dict[str, Any] = {"size": "640x480", "frames": frames, "mujoco_renderer_alone_fps": base}
    with tempfile.TemporaryDirectory() as tmp:
        for prof in ("fast", "quality"):
            t0 = time.perf_counter()
            info = render_log(
                log, Path(tmp) / f"{prof}.mp4", gif=Path(tmp) / f"{prof}.gif", options=VideoOptions(profile=prof)
            )
            fps = info["frames"] / (time.perf_counter() - t0)
            out[prof] = {"whole_video_path_fps": fps, "over_renderer_alone": fps / base}
        out["gl_renderer"] = info["gl_renderer"]
    return out
