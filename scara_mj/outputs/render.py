"""Headless rendering: MuJoCo offscreen (EGL) frames of a logged run, written as MP4
(H.264 through imageio-ffmpeg) and GIF.

``MUJOCO_GL=egl`` must be chosen before mujoco is imported; :func:`ensure_gl_backend`
does it (``import scara_mj`` calls it), keeping a value the user set, and keeps
``PYOPENGL_PLATFORM`` equal to it. Frames are taken from the log at the video rate (not
every physics step) by replaying the recorded ``qpos``; one ``mujoco.Renderer`` per video,
closed at the end (a reused renderer is a known cause of black videos after the first).
"""

from __future__ import annotations

import ctypes.util
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["ensure_gl_backend", "diagnose_gl", "RenderError", "VideoOptions", "render_log", "model_for_log",
           "check_video_options"]


class RenderError(RuntimeError):
    """Rendering could not start or a video could not be written."""


def ensure_gl_backend() -> str:
    """Choose EGL unless the user chose a backend; keep PYOPENGL_PLATFORM consistent."""
    gl = os.environ.setdefault("MUJOCO_GL", "egl")
    if gl in ("egl", "osmesa"):
        pyo = os.environ.setdefault("PYOPENGL_PLATFORM", gl)
        if pyo != gl:
            raise RenderError(f"MUJOCO_GL={gl!r} but PYOPENGL_PLATFORM={pyo!r}: set both to the same "
                              f"value (e.g. both 'egl') or unset PYOPENGL_PLATFORM")
    return gl


def diagnose_gl(exc: BaseException) -> str:
    """Why MuJoCo's GL backend failed, in one line naming the missing system library."""
    gl = os.environ.get("MUJOCO_GL", "")
    if gl == "egl":
        if ctypes.util.find_library("EGL") is None:
            return ("the EGL library libEGL.so.1 was not found; install Mesa's software EGL: "
                    "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri")
        if ctypes.util.find_library("OpenGL") is None and ctypes.util.find_library("GL") is None:
            return "libOpenGL.so.0 was not found; install it: apt-get install libopengl0 libgl1"
        return (f"EGL found but no context could be created ({exc}); Mesa's drivers are needed "
                f"for software rendering: apt-get install libegl-mesa0 libgl1-mesa-dri")
    if gl == "osmesa" and ctypes.util.find_library("OSMesa") is None:
        return "libOSMesa.so was not found: apt-get install libosmesa6 (or use MUJOCO_GL=egl)"
    msg = " ".join(str(exc).split()) or type(exc).__name__
    return f"MUJOCO_GL={gl!r}: {type(exc).__name__}: {msg} (MUJOCO_GL=egl works with Mesa's software EGL)"


@dataclass(frozen=True)
class VideoOptions:
    width: int = 640
    height: int = 480
    fps: float = 30.0
    camera: str = "overview"        # "overview", "top" or "tracking"
    draw_path: bool = True
    draw_trace: bool = True
    caption: bool = True
    gif_stride: int = 2             # GIF: every n-th video frame, downscaled by n
    gif_scale: int = 2


def check_video_options(o: VideoOptions) -> None:
    if not (isinstance(o.width, int) and 64 <= o.width <= 1280):
        raise ValueError(f"size: width = {o.width!r} must be an integer in [64, 1280] px")
    if not (isinstance(o.height, int) and 48 <= o.height <= 960):
        raise ValueError(f"size: height = {o.height!r} must be an integer in [48, 960] px")
    if o.width % 16 or o.height % 16:
        raise ValueError(f"size = {o.width}x{o.height}: width and height must be multiples of 16 (H.264 blocks)")
    if not (1.0 <= o.fps <= 120.0):
        raise ValueError(f"fps = {o.fps!r} must lie in [1, 120]")
    if o.camera not in ("overview", "top", "tracking"):
        raise ValueError(f"camera = {o.camera!r}: choose overview, top or tracking")


def model_for_log(log):
    """Rebuild the MuJoCo model a log was recorded on (arm alone or pick-and-place scene)."""
    from ..model.mjcf import build_model
    from ..model.params import ScaraParams

    pv = log.meta.get("params_values")
    if pv is None:
        raise ValueError("log has no 'params_values' in its metadata: it cannot be rendered")
    params = ScaraParams.from_dict(pv)
    specs = log.meta.get("objects_spec")
    if specs:
        from ..sim.pickplace import PickPlaceObject, PickPlaceWorld

        objs = [PickPlaceObject(s["name"], tuple(s["pick"]), tuple(s["place"]), s["mass"], tuple(s["half_size"]))
                for s in specs]
        world = PickPlaceWorld(params, objs, np.zeros(3))
        return world.build_model(), params
    return build_model(params), params


def _add_segment(scn, a, b, rgba, width):
    import mujoco

    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    # Lines (width in pixels) cost almost nothing in software GL; capsules cost a mesh each.
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.asarray(rgba, np.float32))
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, np.asarray(a, float), np.asarray(b, float))
    scn.ngeom += 1


def _polyline(scn, pts, rgba, width):
    for a, b in zip(pts[:-1], pts[1:]):
        if np.linalg.norm(b - a) > 1e-6:
            _add_segment(scn, a, b, rgba, width)


def _caption(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    h = max(12, frame.shape[0] // 24)
    try:
        from PIL import ImageFont
        font = ImageFont.load_default(size=h)
    except TypeError:  # older Pillow
        font = None
    box = draw.textbbox((8, 6), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(20, 20, 24))
    draw.text((8, 6), text, fill=(240, 240, 240), font=font)
    return np.asarray(img)


def _tmp_name(path: Path) -> Path:
    # Keep the extension last: imageio picks the format from it.
    return path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")


def _camera(model, name: str):
    """The camera ``name`` of the scene, or a tracking camera on the quill."""
    import mujoco

    if name != "tracking":
        return name
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "quill")
    cam.distance, cam.azimuth, cam.elevation = 0.6, 135.0, -30.0
    return cam


def _mp4_writer(path: Path, fps: float):
    import imageio.v2 as iio2

    return iio2.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=16, pixelformat="yuv420p",
                           ffmpeg_log_level="error")


def _draw_paths(scn, options: VideoOptions, ref_tool: np.ndarray, tool: np.ndarray, k: int) -> None:
    """The planned tool path (green) and the tool's trace up to row k (red) into the scene."""
    if options.draw_path:
        _polyline(scn, ref_tool, (0.1, 0.75, 0.2, 1.0), 2.0)
    if options.draw_trace and k > 0:
        step = max(1, k // 300)
        _polyline(scn, np.vstack([tool[:k + 1:step], tool[k]]), (0.95, 0.15, 0.15, 1.0), 3.0)


def _write_gif(gif: Path, frames, frame_ms: float) -> Path:
    import imageio.v3 as iio

    tmp = _tmp_name(gif)
    iio.imwrite(tmp, np.stack(frames), duration=frame_ms, loop=0)
    os.replace(tmp, gif)
    return gif


def _progress_bar(n: int):
    from tqdm import tqdm

    return tqdm(total=n, unit="frame", desc="render", leave=False)


def render_log(log, mp4: str | Path | None, *, gif: str | Path | None = None,
               options: VideoOptions = VideoOptions(), progress: bool = False, model=None,
               params=None) -> dict:
    """Render ``log`` (a :class:`~scara_mj.sim.SimLog` with ``qpos_full``) to MP4 and/or GIF.

    Returns a dict with the frame count, size, fps and the paths written. Outputs are
    written under temporary names and renamed when complete: an interrupted render leaves
    no half-written video.
    """
    check_video_options(options)
    ensure_gl_backend()
    import mujoco

    from ..model.kinematics import forward_kinematics

    if log.qpos_full is None or not len(log.qpos_full):
        raise ValueError("log has no recorded qpos (run with keep_qpos=True) and cannot be rendered")
    bad = ~np.all(np.isfinite(log.qpos_full), axis=1) | ~np.all(np.isfinite(log.q), axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"log has non-finite joint positions from t = {float(log.t[k]):.4f} s (row {k}); "
                         "a video of them would show nothing true")
    if model is None:
        model, params = model_for_log(log)
    data = mujoco.MjData(model)
    t = np.asarray(log.t)
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    duration = float(t[-1] + dt)
    n_frames = max(1, int(math.floor(duration * options.fps)))
    idx = np.minimum(np.round(np.arange(n_frames) / options.fps / dt).astype(int), len(t) - 1)
    ref_tool = np.array([forward_kinematics(params, q)[:3, 3] for q in log.q_ref[:: max(1, len(t) // 400)]])
    tool = np.asarray(log.tool)
    err = np.abs(log.q - log.q_ref)
    ctrl_name = str(log.meta.get("controller", "?")).upper()

    try:
        renderer = mujoco.Renderer(model, options.height, options.width, max_geom=4000)
    except Exception as e:  # noqa: BLE001 - any GL failure: say which library is missing
        raise RenderError(f"cannot start headless rendering: {diagnose_gl(e)}") from e
    cam = _camera(model, options.camera)

    paths: dict[str, Path] = {}
    writer = None
    tmp_mp4 = None
    if mp4 is not None:
        mp4 = Path(mp4)
        mp4.parent.mkdir(parents=True, exist_ok=True)
        tmp_mp4 = _tmp_name(mp4)
        writer = _mp4_writer(tmp_mp4, options.fps)
    gif_frames = []
    bar = _progress_bar(n_frames) if progress else None
    stats = {"frames": 0, "mean_intensity": []}
    try:
        for f, k in enumerate(idx):
            data.qpos[:] = log.qpos_full[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            _draw_paths(renderer.scene, options, ref_tool, tool, k)
            frame = renderer.render()
            if options.caption:
                frame = _caption(frame, f"{ctrl_name}  t = {t[k]:5.2f} s  |e| = {err[k, :2].max():.1e} rad, "
                                        f"{err[k, 2]:.1e} m")
            stats["mean_intensity"].append(float(frame.mean()))
            if writer is not None:
                writer.append_data(frame)
            if gif is not None and f % options.gif_stride == 0:
                s = options.gif_scale
                gif_frames.append(frame[::s, ::s].copy())
            stats["frames"] += 1
            if bar is not None:
                bar.update(1)
        if writer is not None:
            writer.close()
            writer = None
            os.replace(tmp_mp4, mp4)
            paths["mp4"] = mp4
        if gif is not None:
            paths["gif"] = _write_gif(Path(gif), gif_frames, 1000.0 * options.gif_stride / options.fps)
    finally:
        renderer.close()
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
        if tmp_mp4 is not None and tmp_mp4.exists():
            tmp_mp4.unlink()
    return {"frames": stats["frames"], "width": options.width, "height": options.height, "fps": options.fps,
            "duration_s": duration, "paths": {k: str(v) for k, v in paths.items()},
            "mean_intensity": float(np.mean(stats["mean_intensity"]))}
