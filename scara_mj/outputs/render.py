"""Headless rendering: MuJoCo offscreen (EGL) frames of any logged run, written as MP4
(H.264 through imageio-ffmpeg) and GIF.

Two render profiles (:data:`PROFILES`): ``fast`` (no shadows, no multisampling: what a
software rasteriser such as Mesa's llvmpipe draws cheaply) and ``quality`` (shadows from a
2048 px shadow map, 4x multisampling). ``auto`` picks ``fast`` on a software GL renderer
and ``quality`` on a GPU. The overlay (planned tool path in green, the tool's trace in red,
a caption) is drawn into the image, not into the 3D scene: hundreds of line geoms cost more
than the whole scene in software GL. Points are projected with the camera MuJoCo rendered
with (:func:`project`), so the overlay lies on the scene. The H.264 encoder runs in its own
process (ffmpeg), overlapping the rendering.

The GL backend is the user's ``MUJOCO_GL``, or EGL when none is set (:func:`gl_backend`):
importing the package changes nothing in the process; a render makes MuJoCo's EGL context
itself when the user chose none (MuJoCo picked GLFW at its import then, which needs a
display), and ``PYOPENGL_PLATFORM`` must agree with the backend when it is set. Frames are
taken from the log at the video rate (not
every physics step) by replaying the recorded ``qpos``; one ``mujoco.Renderer`` per video,
closed at the end (a reused renderer is a known cause of black videos after the first).
"""

from __future__ import annotations

import contextlib
import ctypes.util
import gc
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._progress import progress_bar
from ..atomic import atomic_path, output_target, replace_onto, temporary_name

__all__ = [
    "gl_backend",
    "open_renderer",
    "ensure_gl_backend",
    "gl_backend_problem",
    "diagnose_gl",
    "RenderError",
    "VideoOptions",
    "RenderProfile",
    "PROFILES",
    "choose_profile",
    "gl_renderer_name",
    "project",
    "render_log",
    "framing_camera",
    "task_points",
    "describe_written",
    "model_for_log",
    "check_video_options",
    "gif_durations_ms",
    "LiveRenderer",
]


class RenderError(RuntimeError):
    """Rendering could not start or a video could not be written."""


def gl_backend() -> str:
    """The headless GL backend a render uses: the user's ``MUJOCO_GL`` if set, else ``egl``
    (Mesa's software EGL: no display, no GPU). Nothing in the process environment is changed.
    ``PYOPENGL_PLATFORM``, when set, must agree with it (a known cause of failing contexts)."""
    user = os.environ.get("MUJOCO_GL", "").strip().lower()
    gl = user or "egl"
    pyo = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if gl in ("egl", "osmesa") and pyo and pyo != gl:
        raise RenderError(
            f"MUJOCO_GL={user or '(unset: egl)'} but PYOPENGL_PLATFORM={pyo!r}: set both to the same "
            f"value (e.g. both 'egl') or unset PYOPENGL_PLATFORM"
        )
    return gl


def ensure_gl_backend() -> str:
    """:func:`gl_backend` (kept for callers of earlier versions; it no longer changes the
    environment)."""
    return gl_backend()


def _context_class():
    """The GL context class of a render: MuJoCo's own choice when the user set ``MUJOCO_GL``;
    otherwise MuJoCo's EGL context, imported now. PyOpenGL reads ``PYOPENGL_PLATFORM`` once,
    at its first import: it is set to egl for that import only (when unset) and removed
    again, so the host process keeps its environment."""
    import mujoco

    if os.environ.get("MUJOCO_GL", "").strip():
        return getattr(mujoco, "GLContext", None)
    set_here = "PYOPENGL_PLATFORM" not in os.environ
    if set_here:
        os.environ["PYOPENGL_PLATFORM"] = "egl"
    try:
        from mujoco.egl import GLContext
    except Exception as e:  # noqa: BLE001 - any failure to load EGL: say which library
        raise RenderError(f"cannot start headless rendering: {diagnose_gl(e)}") from None
    finally:
        if set_here:
            os.environ.pop("PYOPENGL_PLATFORM", None)
    return GLContext


@contextlib.contextmanager
def _renderer_context(cls):
    """MuJoCo's Renderer makes its context from ``mujoco.rendering.classic.gl_context.GLContext``,
    the class MuJoCo chose when it was imported (from ``MUJOCO_GL``, unset then: GLFW, which
    needs a display). For the Renderer made in this block, the headless class ``cls``."""
    try:
        from mujoco.rendering.classic import gl_context as holder
    except ImportError:  # pragma: no cover - another layout of the bindings: MuJoCo's own choice
        yield
        return
    before = getattr(holder, "GLContext", None)
    holder.GLContext = cls
    try:
        yield
    finally:
        if before is None:
            del holder.GLContext
        else:
            holder.GLContext = before


def gl_backend_problem() -> str | None:
    """Why the chosen headless GL backend cannot start, found without starting it.

    Looks up the system libraries that ``MUJOCO_GL=egl`` or ``osmesa`` loads (no GL context is
    created). Returns one line naming the missing library, or None when they are present (or
    the backend is another one, which only starting it can tell).

    Asking first matters: PyOpenGL 4 imports without the library and only fails inside
    ``mujoco.Renderer``, whose half-built context then prints a traceback from its ``__del__``;
    PyOpenGL 3.1 fails at import. Refusing here gives the same one line with either.
    """
    gl = os.environ.get("MUJOCO_GL", "").strip().lower() or "egl"
    if gl == "egl":
        if ctypes.util.find_library("EGL") is None:
            return (
                "the EGL library libEGL.so.1 was not found; install Mesa's software EGL: "
                "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri"
            )
        if ctypes.util.find_library("OpenGL") is None and ctypes.util.find_library("GL") is None:
            return "libOpenGL.so.0 was not found; install it: apt-get install libopengl0 libgl1"
    if gl == "osmesa" and ctypes.util.find_library("OSMesa") is None:
        return "libOSMesa.so was not found: apt-get install libosmesa6 (or use MUJOCO_GL=egl)"
    return None


def diagnose_gl(exc: BaseException) -> str:
    """Why MuJoCo's GL backend failed, in one line naming the missing system library."""
    missing = gl_backend_problem()
    if missing is not None:
        return missing
    gl = os.environ.get("MUJOCO_GL", "") or "egl"
    msg = " ".join(str(exc).split()) or type(exc).__name__
    if gl == "egl":
        return (
            f"EGL found but no context could be created ({msg}); Mesa's drivers are needed "
            f"for software rendering: apt-get install libegl-mesa0 libgl1-mesa-dri"
        )
    return f"MUJOCO_GL={gl!r}: {type(exc).__name__}: {msg} (MUJOCO_GL=egl works with Mesa's software EGL)"


@dataclass(frozen=True)
class RenderProfile:
    """How frames are drawn and encoded.

    shadows : shadow mapping on (the key light casts shadows)
    msaa : offscreen multisampling (0: none)
    shadowsize : shadow map size, px (a small map gives acne on a large floor)
    x264_preset : the H.264 encoder's speed/size trade-off
    """

    name: str
    shadows: bool
    msaa: int
    shadowsize: int
    x264_preset: str


PROFILES = {
    "fast": RenderProfile("fast", shadows=False, msaa=0, shadowsize=1024, x264_preset="veryfast"),
    "quality": RenderProfile("quality", shadows=True, msaa=4, shadowsize=2048, x264_preset="medium"),
}
SOFTWARE_GL = ("llvmpipe", "softpipe", "swrast", "software", "lavapipe")


@dataclass(frozen=True)
class VideoOptions:
    """How a video is made: size (px), frame rate, camera, overlays, render profile, and the GIF's stride
    and scale."""

    width: int = 640
    height: int = 480
    fps: float = 30.0
    camera: str = "overview"  # "overview", "top" or "tracking"
    draw_path: bool = True
    draw_trace: bool = True
    caption: bool = True
    profile: str = "auto"  # "auto", "fast" or "quality"
    gif_stride: int = 2  # GIF: every n-th video frame, downscaled by gif_scale
    gif_scale: int = 2


WIDTH_RANGE = (64, 1280)  # px; MuJoCo's offscreen buffer of the scene is 1280 x 960
HEIGHT_RANGE = (48, 960)
FPS_RANGE = (1.0, 120.0)
CAMERAS = ("overview", "top", "tracking")


def check_video_options(o: VideoOptions, *, names: Mapping[str, str] | None = None) -> None:
    """Refuse options no video can be made with, naming the field and its range.

    Parameters
    ----------
    o : VideoOptions
        The options.
    names : mapping of str to str, optional
        What the messages call ``size`` (width and height), ``fps``, ``camera`` and
        ``profile`` (a command's options, e.g. ``{"fps": "--fps"}``); default their names.

    Raises
    ------
    ValueError
        One line naming the option, its value and its range.
    """
    name = {k: k for k in ("size", "fps", "camera", "profile")} | dict(names or {})
    if not (isinstance(o.width, int) and WIDTH_RANGE[0] <= o.width <= WIDTH_RANGE[1]):
        raise ValueError(
            f"{name['size']}: width = {o.width!r} must be an integer in [{WIDTH_RANGE[0]}, {WIDTH_RANGE[1]}] px"
        )
    if not (isinstance(o.height, int) and HEIGHT_RANGE[0] <= o.height <= HEIGHT_RANGE[1]):
        raise ValueError(
            f"{name['size']}: height = {o.height!r} must be an integer in [{HEIGHT_RANGE[0]}, {HEIGHT_RANGE[1]}] px"
        )
    if o.width % 16 or o.height % 16:
        raise ValueError(
            f"{name['size']} = {o.width}x{o.height}: width and height must be multiples of 16 (H.264 blocks)"
        )
    if isinstance(o.fps, bool) or not isinstance(o.fps, (int, float)) or not (FPS_RANGE[0] <= o.fps <= FPS_RANGE[1]):
        raise ValueError(f"{name['fps']} = {o.fps!r} must lie in [{FPS_RANGE[0]:g}, {FPS_RANGE[1]:g}]")
    if o.camera not in CAMERAS:
        raise ValueError(f"{name['camera']} = {o.camera!r}: choose {', '.join(CAMERAS)}")
    if o.profile not in ("auto", *PROFILES):
        raise ValueError(f"{name['profile']} = {o.profile!r}: choose auto, {', '.join(PROFILES)}")
    for k in ("gif_stride", "gif_scale"):
        v = getattr(o, k)
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 8:
            raise ValueError(f"{k} = {v!r}: must be an integer in [1, 8]")


_GL_RENDERER: list[str] = []


def gl_renderer_name() -> str:
    """The GL renderer MuJoCo's offscreen contexts get here (e.g. 'llvmpipe (LLVM 15.0.6,
    256 bits)'), read once per process from a 16 x 16 context; 'unknown' if it cannot be
    read (then ``auto`` takes the quality profile)."""
    if not _GL_RENDERER:
        name = "unknown"
        try:
            cls = _context_class()
            from OpenGL import GL

            ctx = cls(16, 16)
            ctx.make_current()
            try:
                raw = GL.glGetString(GL.GL_RENDERER)
                name = raw.decode() if isinstance(raw, bytes) else str(raw or "unknown")
            finally:
                ctx.free()
        except Exception:  # noqa: BLE001 - no PyOpenGL or no context: unknown renderer
            pass
        _GL_RENDERER.append(name)
    return _GL_RENDERER[0]


def choose_profile(name: str, renderer: str) -> RenderProfile:
    """``name`` ("auto", "fast", "quality"); auto: fast on a software renderer, else quality."""
    if name == "auto":
        name = "fast" if any(w in renderer.lower() for w in SOFTWARE_GL) else "quality"
    return PROFILES[name]


def model_for_log(log):
    """Rebuild the MuJoCo model a log was recorded on: its world's scene (the world named in
    the log's meta, rebuilt from what it recorded), or the arm alone."""
    from ..model.mjcf import build_model
    from ..model.params import ScaraParams
    from ..sim.worlds import world_for_meta

    pv = log.meta.get("params_values")
    if pv is None:
        raise ValueError("log has no 'params_values' in its metadata: it cannot be rendered")
    params = ScaraParams.from_dict(pv)
    try:
        world = world_for_meta(log.meta, params)
    except (ValueError, KeyError, NotImplementedError) as e:
        raise ValueError(f"log: its world {log.meta.get('world')!r} cannot be rebuilt to render it ({e})") from None
    integrator = log.meta.get("integrator")
    integrator = integrator if integrator in ("RK4", "Euler", "implicit", "implicitfast") else "RK4"
    scene = world.scene(float(log.meta.get("physics_rate", 2000.0)), integrator)
    return (scene if scene is not None else build_model(params)), params


def _log_qpos(log, nq: int) -> np.ndarray:
    """The full qpos per logged step: recorded (pick-and-place), or the arm's q for a model
    with the arm alone (every other run, any plant)."""
    if log.qpos_full is not None and len(log.qpos_full):
        if log.qpos_full.shape[1] != nq:
            raise ValueError(f"log: recorded qpos has {log.qpos_full.shape[1]} entries, its scene has {nq}")
        return log.qpos_full
    if nq != 3:
        raise ValueError(f"log has no recorded qpos and its scene has {nq} coordinates, not the arm's 3")
    return log.q


# ---- projection and the image-space overlay ----------------------------------------------------
def project(scene, points, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (n, 2) (column, row; row 0 at the top) of world ``points`` (n, 3)
    as MuJoCo rendered ``scene``, and a mask of the points in front of the camera.

    The scene holds two GL cameras, the eyes of a stereo pair ``ipd`` apart; a mono image
    is rendered from their average (mjv_averageCamera), so that is the one used here (the
    left eye alone is off by ipd / 2, 11 px at 640 px). The frustum is MuJoCo's: its
    vertical extent from the camera, the horizontal one from the image's aspect ratio."""
    c0, c1 = scene.camera[0], scene.camera[1]
    pos = 0.5 * (np.asarray(c0.pos, float) + np.asarray(c1.pos, float))
    fwd = 0.5 * (np.asarray(c0.forward, float) + np.asarray(c1.forward, float))
    up = 0.5 * (np.asarray(c0.up, float) + np.asarray(c1.up, float))
    cam = c0
    right = np.cross(fwd, up)
    d = np.asarray(points, float).reshape(-1, 3) - pos
    xc, yc, zc = d @ right, d @ up, d @ fwd
    front = zc > cam.frustum_near
    z = np.where(front, zc, np.nan)
    near, bottom, top = cam.frustum_near, cam.frustum_bottom, cam.frustum_top
    half_w = 0.5 * (top - bottom) * width / height
    center = 0.5 * (c0.frustum_center + c1.frustum_center)
    u = ((xc * near / z) - (center - half_w)) / (2.0 * half_w) * width
    v = (top - yc * near / z) / (top - bottom) * height
    return np.column_stack([u, v]), front


def _draw_polyline(frame: np.ndarray, uv: np.ndarray, rgb, width: int = 2) -> None:
    """Draw the polyline through pixel points ``uv`` into ``frame`` in place (every pixel
    the segments cross; ``width`` pixels thick). Vectorised: one pass over all segments."""
    uv = uv[np.all(np.isfinite(uv), axis=1)]
    if len(uv) < 2:
        return
    a, b = uv[:-1], uv[1:]
    n = np.maximum(np.ceil(np.abs(b - a).max(axis=1)).astype(int), 1) + 1
    seg = np.repeat(np.arange(len(a)), n)
    frac = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n - 1, n)
    pts = a[seg] + (b[seg] - a[seg]) * frac[:, None]
    h, w = frame.shape[:2]
    color = np.asarray(rgb, np.uint8)
    for dx in range(width):
        for dy in range(width):
            cols = np.round(pts[:, 0]).astype(int) + dx - width // 2
            rows = np.round(pts[:, 1]).astype(int) + dy - width // 2
            ok = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
            frame[rows[ok], cols[ok]] = color


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # older Pillow: a fixed bitmap font
        return ImageFont.load_default()


def _caption(frame: np.ndarray, text: str, size: int | None = None) -> np.ndarray:
    """The caption in a dark box at the top left, drawn on that strip only (cheap)."""
    from PIL import Image, ImageDraw

    size = size or max(12, frame.shape[0] // 24)
    strip_h = min(frame.shape[0], size + 12)
    img = Image.fromarray(np.ascontiguousarray(frame[:strip_h]))
    draw = ImageDraw.Draw(img)
    font = _font(size)
    box = draw.textbbox((6, 4), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, min(box[2] + 4, frame.shape[1] - 1), box[3] + 3), fill=(20, 20, 24))
    draw.text((6, 4), text, fill=(240, 240, 240), font=font)
    frame[:strip_h] = np.asarray(img)
    return frame


def gif_durations_ms(starts_s, end_s: float) -> list[int]:
    """Per-frame GIF delays (ms, whole centiseconds: the GIF unit) for frames shown from
    ``starts_s`` (increasing, s) until ``end_s``: each frame's start is rounded, not each
    delay, so the delays sum to ``end_s - starts_s[0]`` within 5 ms (a constant delay of
    2/30 s would be cut to 60 ms and the GIF would run 10 % fast)."""
    edges = np.append(np.asarray(starts_s, float), float(end_s))
    cs = np.round(edges * 100.0).astype(int)
    return [int(10 * max(x, 1)) for x in np.diff(cs)]


def framing_camera(model, points, aspect: float, fill: float = 0.9, elevation: float = -38.0):
    """A free camera looking from the side the model's ``overview`` camera looks from (its
    azimuth), ``elevation`` degrees down, placed so that ``points`` (n, 3; world, m) fill the
    image: their projection centred, ``fill`` of the binding half-width used.

    A few fixed-point steps of the pinhole projection: with f the view direction and r, u the
    image's right and up axes, a point p seen from the camera at c is at (p - c).r / (p - c).f
    horizontally, and likewise for u. Each step moves the look-at point so that the projected
    bounding rectangle is centred, and the distance so that it just fits."""
    import mujoco

    P = np.asarray(points, float).reshape(-1, 3)
    P = P[np.all(np.isfinite(P), axis=1)]
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "overview")
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, model.cam_quat[cam_id])
    f0 = -R.reshape(3, 3)[:, 2]  # a camera looks along its -z
    az, el = math.atan2(f0[1], f0[0]), math.radians(elevation)
    f = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    ty = math.tan(math.radians(0.5 * float(model.vis.global_.fovy)))  # free cameras use this fovy
    tx = ty * aspect
    look = 0.5 * (P.min(axis=0) + P.max(axis=0))
    D = P - look
    dist = float(np.max(np.maximum(np.abs(D @ up) / ty, np.abs(D @ right) / tx) - D @ f)) / fill
    for _ in range(8):
        c = look - dist * f
        depth = np.maximum((P - c) @ f, 1e-6)
        x, y = ((P - c) @ right) / depth / tx, ((P - c) @ up) / depth / ty  # in [-1, 1] when in view
        xm, ym = 0.5 * (x.max() + x.min()), 0.5 * (y.max() + y.min())
        half = max(0.5 * (x.max() - x.min()), 0.5 * (y.max() - y.min()))
        look = look + dist * (xm * tx * right + ym * ty * up)
        dist *= half / fill
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = look
    cam.distance = max(dist, 1e-3)
    cam.azimuth = math.degrees(az)
    cam.elevation = elevation
    return cam


def task_points(log, params) -> np.ndarray:
    """The points a video of ``log`` should show, (n, 3): the base column (foot and top), the
    elbow and the quill's top along the run, the tool's trace and the planned tool path."""
    from ..model.kinematics import forward_kinematics, layout

    lay = layout(params)
    top = lay.link1_z + 0.03  # the joint housings stand a little above link 1
    q = np.asarray(log.q)[:: max(1, len(log.t) // 400)]
    q_ref = np.asarray(log.q_ref)[:: max(1, len(log.t) // 400)]
    elbow = np.column_stack(
        [params.link1_length * np.cos(q[:, 0]), params.link1_length * np.sin(q[:, 0]), np.full(len(q), top)]
    )
    tool = np.array([forward_kinematics(params, x)[:3, 3] for x in q])
    wrist = np.column_stack([tool[:, :2], np.full(len(q), lay.link2_z + 0.03)])
    ref = np.array([forward_kinematics(params, x)[:3, 3] for x in q_ref])
    column = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, top]])
    return np.vstack([column, elbow, wrist, tool, ref])


def _camera(model, name: str, frame=None, aspect: float = 4 / 3):
    """The camera ``name`` of the scene, or a tracking camera on the quill; ``overview`` with
    ``frame`` (points, (n, 3)) is the overview's direction framed on them."""
    import mujoco

    if name == "overview" and frame is not None and len(frame):
        return framing_camera(model, frame, aspect)
    if name != "tracking":
        return name
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "quill")
    cam.distance, cam.azimuth, cam.elevation = 0.6, 135.0, -30.0
    return cam


def _mp4_writer(path: Path, fps: float, preset: str):
    import imageio.v2 as iio2

    return iio2.get_writer(
        path,
        fps=fps,
        codec="libx264",
        quality=7,
        macro_block_size=16,
        pixelformat="yuv420p",
        ffmpeg_log_level="error",
        output_params=["-preset", preset],
    )


def _gif_frame(rgb: np.ndarray):
    """A GIF frame as a palette image, made as it comes (a third of the RGB frame's memory).
    Fast-octree palettes: imageio's default median-cut quantisation takes many times as long
    (docs/guide/speed.md)."""
    from PIL import Image

    return Image.fromarray(rgb).quantize(colors=255, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)


def _write_gif(gif: Path, ims, durations_ms) -> Path:
    """The palette frames of :func:`_gif_frame` as one GIF, written atomically."""
    with atomic_path(gif, keep_suffix=True) as tmp:
        ims[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=ims[1:],
            duration=durations_ms,
            loop=0,
            optimize=False,
            disposal=1,
        )
    return gif


def _apply_profile(model, prof: RenderProfile, camera: str, size: tuple[int, int] | None = None) -> None:
    """Multisampling, shadow map, the offscreen buffer at the video's ``size`` (width,
    height; MuJoCo allocates the model's offwidth x offheight, 1280 x 960, whatever the
    image) and, for the top view, a dimmer headlight (straight down onto the table it
    washed the floor out to white)."""
    model.vis.quality.offsamples = prof.msaa
    model.vis.quality.shadowsize = prof.shadowsize
    if size is not None:
        model.vis.global_.offwidth, model.vis.global_.offheight = size
    if camera == "top":
        model.vis.headlight.diffuse[:] = 0.25
        model.vis.headlight.ambient[:] = 0.2
        model.vis.headlight.specular[:] = 0.0


def open_renderer(model, width: int = 640, height: int = 480):
    """MuJoCo's own ``mujoco.Renderer`` (width x height pixels) on the headless backend of
    :func:`gl_backend` (EGL unless the user set ``MUJOCO_GL``), with the errors of a render
    (:class:`RenderError` naming a missing library) instead of MuJoCo's."""
    opts = VideoOptions(width=width, height=height)
    check_video_options(opts)
    return _open_renderer(model, opts)


def _open_renderer(model, options: VideoOptions):
    import mujoco

    gl_backend()
    missing = gl_backend_problem()
    if missing is not None:
        raise RenderError(f"cannot start headless rendering: {missing}")
    cls = _context_class()
    with _unraisable_swallowed() as swallowed:
        try:
            with _renderer_context(cls):
                return mujoco.Renderer(model, options.height, options.width, max_geom=1000)
        except Exception as e:  # noqa: BLE001 - any GL failure: say which library is missing
            why = diagnose_gl(e)
            e.__traceback__ = None  # free the half-built GL context now, inside the guard
            del e
            gc.collect()
    raise RenderError(
        f"cannot start headless rendering: {why}"
        + (f" ({len(swallowed)} clean-up error(s) of the half-built GL context suppressed)" if swallowed else "")
    )


@contextlib.contextmanager
def _unraisable_swallowed():
    """Collect, instead of printing, the errors raised in ``__del__`` while the block runs.

    A GL context whose constructor failed (MuJoCo's ``osmesa`` and ``egl`` contexts) raises
    AttributeError from its ``__del__``; Python prints that as an "Exception ignored" traceback
    on stderr. Only the block's own clean-up is swallowed: the hook is restored on exit."""
    seen: list = []
    previous = sys.unraisablehook
    sys.unraisablehook = seen.append
    try:
        yield seen
    finally:
        sys.unraisablehook = previous


class _Frames:
    """Draws frame k of a log: scene, overlay, caption (video size) and the GIF frame."""

    def __init__(self, log, model, params, options: VideoOptions, live: LiveRenderer):
        import mujoco

        from ..model.kinematics import forward_kinematics

        self.mj, self.log, self.model, self.options, self.live = mujoco, log, model, options, live
        self.data = mujoco.MjData(model)
        self.qpos = _log_qpos(log, model.nq)
        n = len(log.t)
        self.ref_tool = np.array([forward_kinematics(params, q)[:3, 3] for q in log.q_ref[:: max(1, n // 400)]])
        self.tool = np.asarray(log.tool)
        self.err = np.abs(log.q - log.q_ref)
        self.label = str(log.meta.get("controller", "?")).upper()

    def raw(self, k: int) -> np.ndarray:
        """The rendered scene with the path overlay, no caption."""
        o = self.options
        self.data.qpos[:] = self.qpos[k]
        self.mj.mj_forward(self.model, self.data)
        frame = self.live.render(self.data)
        if o.draw_path:
            uv, _ = project(self.live.scene, self.ref_tool, o.width, o.height)
            _draw_polyline(frame, uv, (40, 190, 60), width=2)
        if o.draw_trace and k > 0:
            pts = np.vstack([self.tool[: k + 1 : max(1, k // 300)], self.tool[k]])
            uv, _ = project(self.live.scene, pts, o.width, o.height)
            _draw_polyline(frame, uv, (235, 40, 40), width=2)
        return frame

    def caption(self, k: int) -> str:
        e = self.err[k]
        return f"{self.label}  t = {self.log.t[k]:5.2f} s  |e| = {e[:2].max():.1e} rad, {e[2]:.1e} m"


class LiveRenderer:
    """One Renderer kept open on a scene with its profile (chosen from the GL renderer, or
    given): the frames of a video (:func:`render_log`) and of a live simulation (an
    environment's ``render()``, with an optional marker drawn from the camera's projection)."""

    def __init__(
        self, model, width: int = 320, height: int = 240, camera: str = "overview", profile: str = "auto", frame=None
    ):
        """``frame``: points (n, 3) the ``overview`` camera frames (:func:`task_points`);
        None: the model's own overview camera."""
        import mujoco

        self.mj = mujoco
        opts = VideoOptions(width=width, height=height, camera=camera, profile=profile)
        check_video_options(opts)
        self.gl_renderer = gl_renderer_name()
        self.prof = choose_profile(profile, self.gl_renderer)
        _apply_profile(model, self.prof, camera, (width, height))
        self.r = _open_renderer(model, opts)
        self.cam = _camera(model, camera, frame, width / height)
        self.width, self.height = width, height

    @property
    def scene(self):
        """The scene last drawn (its camera is what :func:`project` needs)."""
        return self.r.scene

    def render(self, data) -> np.ndarray:
        """The scene of ``data`` as it stands (kinematics computed), (height, width, 3) uint8."""
        mj = self.mj
        self.r.update_scene(data, camera=self.cam)
        self.r.scene.flags[mj.mjtRndFlag.mjRND_SHADOW] = self.prof.shadows
        self.r.scene.flags[mj.mjtRndFlag.mjRND_REFLECTION] = False
        return self.r.render()

    def frame(self, data, marker=None) -> np.ndarray:
        """:meth:`render`, with ``marker`` (a world point) drawn as a green cross."""
        img = self.render(data)
        if marker is not None:
            uv, front = project(self.r.scene, np.asarray(marker, float)[None], self.width, self.height)
            if front[0] and np.all(np.isfinite(uv)):
                u, v = uv[0]
                _draw_polyline(img, np.array([[u - 5, v], [u + 5, v]]), (40, 190, 60), 2)
                _draw_polyline(img, np.array([[u, v - 5], [u, v + 5]]), (40, 190, 60), 2)
        return img

    def close(self) -> None:
        """Free the GL context."""
        self.r.close()


def _open_mp4(mp4: Path, fps: float, preset: str):
    """The temporary file the video is written to, and its writer (renamed onto
    ``output_target(mp4)`` when complete: a link written through, a fifo refused)."""
    target = output_target(mp4)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(target, keep_suffix=True)
    return tmp, _mp4_writer(tmp, fps, preset)


def _check_outputs(*paths) -> None:
    """Refuse, before GL starts, an output that is no regular file (a fifo, a device)."""
    for path in paths:
        if path is not None:
            output_target(path)


def _refuse_non_finite(log) -> None:
    from ..sim.log import describe_rows

    bad, which = log.nonfinite_rows(("q", "qpos_full"))
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(
            f"log has non-finite joint positions from t = {float(log.t[k]):.4f} s (row {k}; {', '.join(which)} "
            f"in {describe_rows(log.t, bad)}); a video of them would show nothing true (scara-mj view shows "
            "the run with gaps there)"
        )


def _frame_rows(log, fps: float) -> tuple[np.ndarray, float]:
    """The log row of each video frame (frames at ``fps`` over the run), and the run's duration, s."""
    t = np.asarray(log.t)
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    duration = float(t[-1] + dt)
    n_frames = max(1, int(math.floor(duration * fps)))
    return np.minimum(np.round(np.arange(n_frames) / fps / dt).astype(int), len(t) - 1), duration


def _written(paths: dict, n_video: int, gif_frames: list, options: VideoOptions) -> dict:
    """Per file written, its own path, frame count, size and rate."""
    out = {}
    if "mp4" in paths:
        out["mp4"] = {
            "path": str(paths["mp4"]),
            "frames": n_video,
            "width": options.width,
            "height": options.height,
            "fps": float(options.fps),
        }
    if "gif" in paths:
        gw, gh = gif_frames[0].size  # PIL images: (width, height)
        out["gif"] = {
            "path": str(paths["gif"]),
            "frames": len(gif_frames),
            "width": int(gw),
            "height": int(gh),
            "fps": float(options.fps) / options.gif_stride,
        }
    return out


def _check_render(log, mp4, gif, options: VideoOptions) -> None:
    """Refuse what :func:`render_log` cannot do (options, outputs, no GL, a log that is not
    one or holds non-finite rows) before it starts the renderer."""
    check_video_options(options)
    _check_outputs(mp4, gif)
    gl_backend()
    log.check()
    _refuse_non_finite(log)


def render_log(
    log,
    mp4: str | Path | None,
    *,
    gif: str | Path | None = None,
    options: VideoOptions = VideoOptions(),
    progress: bool = False,
    model=None,
    params=None,
) -> dict:
    """Render ``log`` (a :class:`~scara_mj.sim.log.SimLog` of any run: the recorded qpos of a
    pick-and-place scene, else the arm's q) to MP4 and/or GIF.

    Returns a dict with the frame count, size, fps, the profile and GL renderer used, the
    paths written, and ``written``: for each file ("mp4", "gif") its own path, frame count,
    size and frame rate (:func:`describe_written` prints them). Outputs are written under
    temporary names and renamed when complete:
    an interrupted render leaves no half-written video. The GIF's frame delays sum to the
    motion's duration (whole centiseconds, :func:`gif_durations_ms`) and its caption is
    drawn at the GIF's own size.
    """
    _check_render(log, mp4, gif, options)
    if model is None:
        model, params = model_for_log(log)
    idx, duration = _frame_rows(log, options.fps)
    n_frames = len(idx)
    _log_qpos(log, model.nq)  # refuse a log that cannot be replayed, before GL starts
    live = LiveRenderer(
        model,
        options.width,
        options.height,
        options.camera,
        options.profile,
        frame=task_points(log, params) if params is not None else None,
    )
    gl, prof = live.gl_renderer, live.prof
    frames = _Frames(log, model, params, options, live)
    paths: dict[str, Path] = {}
    writer = tmp_mp4 = None
    if mp4 is not None:
        mp4 = Path(mp4)
        tmp_mp4, writer = _open_mp4(mp4, options.fps, prof.x264_preset)
    gif_frames, intensity = [], []
    s = options.gif_scale
    gif_font = max(12, options.height // s // 20)
    bar = progress_bar(n_frames, unit="frame", desc="render") if progress else None
    try:
        for f, k in enumerate(idx):
            raw = frames.raw(k)
            if gif is not None and f % options.gif_stride == 0:
                small = np.ascontiguousarray(raw[::s, ::s])
                gif_frames.append(
                    _gif_frame(_caption(small, frames.caption(k), gif_font) if options.caption else small)
                )
            frame = _caption(raw, frames.caption(k)) if options.caption else raw
            intensity.append(float(frame[::8, ::8].mean()))
            if writer is not None:
                writer.append_data(frame)
            if bar is not None:
                bar.update(1)
        if writer is not None and tmp_mp4 is not None and mp4 is not None:
            writer.close()
            writer = None
            replace_onto(tmp_mp4, mp4)
            paths["mp4"] = Path(mp4)
        if gif is not None:
            starts = np.arange(len(gif_frames)) * options.gif_stride / options.fps
            paths["gif"] = _write_gif(Path(gif), gif_frames, gif_durations_ms(starts, n_frames / options.fps))
    finally:
        live.close()
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
        if tmp_mp4 is not None and tmp_mp4.exists():
            tmp_mp4.unlink()
    written = _written(paths, len(idx), gif_frames, options)
    return {
        "frames": len(idx),
        "width": options.width,
        "height": options.height,
        "fps": options.fps,
        "duration_s": duration,
        "profile": prof.name,
        "gl_renderer": gl,
        "paths": {k: str(v) for k, v in paths.items()},
        "written": written,
        "mean_intensity": float(np.mean(intensity)),
    }


def describe_written(info: dict) -> list[str]:
    """One line per file :func:`render_log` wrote, with that file's own frames, size and rate
    (a GIF has every ``gif_stride``-th frame at 1/``gif_scale`` of the video's size)."""
    return [
        f"wrote {w['path']}: {w['frames']} frames {w['width']}x{w['height']} at {w['fps']:g} fps"
        for w in info["written"].values()
    ]
