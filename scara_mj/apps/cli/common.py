"""What the command groups share: the options several commands take (parameters, the video,
the browser replay) and the checks of a command's output files, made before any work.

Light at import, as the whole command line is: nothing here loads MuJoCo (the checks that
need the library below import it inside the function).
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from pathlib import Path

from ...atomic import OutputSet, check_output_path
from ...control.controllers.registry import available_controllers
from ...model.params import PRESETS, load_params, preset
from ...outputs.render import (
    CAMERAS,
    FPS_RANGE,
    HEIGHT_RANGE,
    PROFILES,
    WIDTH_RANGE,
    VideoOptions,
    check_video_options,
)
from ...scenarios import scenario_path, shipped_scenarios, shipped_sweeps, sweep_path

#: The help of every command's --no-progress.
NO_PROGRESS = "no progress bar (for logs and CI)"

#: The output files of the command running (:func:`command_outputs`): no two may be the same file.
_OUTPUTS: contextvars.ContextVar[OutputSet | None] = contextvars.ContextVar("scara_mj_outputs", default=None)


def params_from_args(args):
    """The robot parameters that --preset or --params (see :func:`add_params`) name.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line; ``args.params`` (a TOML file) wins over ``args.preset``.

    Returns
    -------
    ScaraParams
        The file's parameters, or the preset's.
    """
    if getattr(args, "params", None):
        return load_params(args.params)
    return preset(args.preset)


def add_params(sp):
    """Add --preset and --params, one or the other, to a command's parser.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser.

    Returns
    -------
    argparse._MutuallyExclusiveGroup
        The group of the two, for a command that adds a third way to name the robot
        (``model --from``).
    """
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--preset", default="paper", choices=list(PRESETS), help="parameter preset (default: paper)")
    g.add_argument("--params", metavar="FILE.toml", help="parameters from a TOML file (preset = ... plus fields)")
    return g


def controllers_help() -> str:
    """The help of a --controller option: the controllers there are (entry points included).

    Returns
    -------
    str
        ``"controller: NAME, NAME, ..., or package.module:Class"``.
    """
    names = list(available_controllers())
    return f"controller: {', '.join(names)}, or package.module:Class"


def command_inputs(*paths) -> list:
    """The files a command reads, which no output of it may be.

    Parameters
    ----------
    *paths : str, Path or None
        The files the command line names (None: an option not given, skipped).

    Returns
    -------
    list
        ``paths`` and the shipped scenarios and sweeps (every command that runs one reads them).
    """
    shipped = [scenario_path(n) for n in shipped_scenarios()] + [sweep_path(n) for n in shipped_sweeps()]
    return [p for p in paths if p] + shipped


@contextlib.contextmanager
def command_outputs():
    """Collect one command's output files, so that no two of them are the same file.

    Yields
    ------
    None
        While the command runs, :func:`writable_file` claims each output in a fresh
        :class:`~scara_mj.atomic.OutputSet`; the previous set is put back after.
    """
    token = _OUTPUTS.set(OutputSet())
    try:
        yield
    finally:
        _OUTPUTS.reset(token)


def writable_file(path: str | Path, option: str, inputs=(), label: str | None = None) -> Path:
    """Refuse, before any work, an output file the command must not write.

    Parameters
    ----------
    path : str or Path
        The output file, as typed.
    option : str
        The option that named it (e.g. ``"--out"``), for the message.
    inputs : iterable of str, Path or None
        The files the command reads (:func:`command_inputs` adds the shipped ones).
    label : str, optional
        How the message names ``path`` when it is another output of the command (default
        ``option``).

    Returns
    -------
    Path
        ``path``, claimed among the command's outputs (:func:`command_outputs`).

    Raises
    ------
    ValueError
        One line naming ``option`` and ``path``: it is a folder (or ends with a separator), it
        cannot be written (its folder included), it is one of ``inputs``, or another output of
        the command.
    """
    from ...sim.scenario import check_out_dir

    typed = str(path)
    if typed.strip() and (typed.endswith(("/", os.sep)) or Path(typed).is_dir()):
        raise ValueError(
            f"{option} {typed!r}: a file to write, not a folder (name the file, e.g. {Path(typed) / 'NAME'})"
        )
    path = check_output_path(path, inputs=command_inputs(*inputs), option=option, outputs=_OUTPUTS.get(), label=label)
    try:
        check_out_dir(path.parent if str(path.parent) else Path("."))
    except ValueError as e:  # the folder's message, with the option as typed
        raise ValueError(f"{option} {str(path)!r}: {e}") from None
    return path


def add_view_options(sp):
    """Add the browser replay's options to a command's parser.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The parser of ``view`` or ``simulate``: it gets --host, --port, --view-fps and
        --max-frames (checked by :func:`check_view_args`).
    """
    sp.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to serve on: loopback by default; another one lets that network in, with no password",
    )
    sp.add_argument("--port", type=int, default=8765, help="port to serve on (0: any free one)")
    sp.add_argument("--view-fps", type=float, default=25.0, help="replay frames a second of the run")
    sp.add_argument("--max-frames", type=int, default=400, help="at most this many frames (evenly spread)")


def check_view_args(args) -> None:
    """Check the browser replay's options before any work.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: --view-fps and --max-frames; --host and --port unless
        ``args.export`` is set (a page written, nothing served), and then bound once, so that a
        port in use is refused now, not after a run.

    Raises
    ------
    ValueError
        One line naming the option: a value out of its range, or an address that cannot be bound.
    """
    from ...outputs.viewer import check_address, check_frame_options

    check_frame_options(args.view_fps, args.max_frames, names=("--view-fps", "--max-frames"))
    if getattr(args, "export", None) is None:
        check_address(args.host, args.port, port_name="--port", host_name="--host", bind=True)


def add_video_options(sp):
    """Add the video's options, the same for every command that writes a video.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The command's parser: it gets --size, --fps, --camera and --profile (checked by
        :func:`video_options`).
    """
    d = VideoOptions()
    sp.add_argument(
        "--size",
        default=f"{d.width}x{d.height}",
        help=f"video size WIDTHxHEIGHT, multiples of 16, width in [{WIDTH_RANGE[0]}, {WIDTH_RANGE[1]}], "
        f"height in [{HEIGHT_RANGE[0]}, {HEIGHT_RANGE[1]}] px (default {d.width}x{d.height}; a "
        f"GIF beside a video (demo, simulate --video) has one frame in {d.gif_stride} at 1/{d.gif_scale} of "
        f"the size; render --out X.gif writes one frame in {d.gif_stride} at this size)",
    )
    sp.add_argument(
        "--fps",
        type=float,
        default=d.fps,
        help=f"video frames per second, in [{FPS_RANGE[0]:g}, {FPS_RANGE[1]:g}] (default {d.fps:g})",
    )
    sp.add_argument("--camera", default=d.camera, choices=list(CAMERAS), help=f"camera (default {d.camera})")
    sp.add_argument(
        "--profile",
        default=d.profile,
        choices=["auto", *PROFILES],
        help="render profile: fast (no shadows, no multisampling), quality (shadows, 4x "
        "multisampling); auto (default): fast on a software GL renderer, else quality",
    )


def video_options(args):
    """The video's options from the command line, checked.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: --size, --fps, --camera, --profile.

    Returns
    -------
    VideoOptions
        The options, as :func:`~scara_mj.outputs.render.render_log` takes them.

    Raises
    ------
    ValueError
        One line naming the option as typed and its allowed range.
    """
    from ..demo import parse_size

    w, h = parse_size(args.size, "--size")
    opts = VideoOptions(width=w, height=h, fps=float(args.fps), camera=args.camera, profile=args.profile)
    check_video_options(opts, names={k: f"--{k}" for k in ("size", "fps", "camera", "profile")})
    return opts
