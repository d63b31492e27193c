"""The commands of one run: ``demo``, ``render``, ``simulate``, ``view``, ``check-plugin``,
``compare`` (each parser beside its handler).

A scenario run and what shows or checks it: the demo (a run, its video and figures), a video
of a saved log, one scenario's run, its browser replay, a plug-in's two engines side by side,
the paper's experiments under several controllers.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..._deprecation import renamed
from ...atomic import atomic_write_json, check_output_folder
from ...control.controllers.registry import BUILTIN_NAMES
from ...model.params import load_params
from ...outputs.render import VideoOptions
from ...scenarios import resolve_scenario
from .common import (
    NO_PROGRESS,
    add_video_options,
    add_view_options,
    check_view_args,
    command_inputs,
    controllers_help,
    video_options,
    writable_file,
)


def add_commands(sub) -> None:
    """Register ``demo``, ``render``, ``simulate``, ``view``, ``check-plugin`` and ``compare``,
    in this order (the order ``scara-mj --help`` lists them in).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``scara-mj`` parser's subcommands: each parser added there has its handler,
        defined beside it below, as ``func``.
    """
    _add_demo(sub)
    _add_render(sub)
    _add_simulate(sub)
    _add_view(sub)
    _add_check_plugin(sub)
    _add_compare(sub)


def _add_demo(sub) -> None:
    """The ``demo`` command."""
    sp = sub.add_parser(
        "demo", help="the main job: multi-object pick-and-place (or any scenario), video, figures, metrics"
    )
    sp.add_argument(
        "--out",
        default="renders",
        metavar="DIR",
        help="folder for the video, GIF, figures, metrics.json and the log (default renders)",
    )
    sp.add_argument(
        "--scenario", metavar="SCENARIO", help="any scenario file or shipped name (default: pick_and_place)"
    )
    sp.add_argument("--controller", help=f"{controllers_help()} (default: the scenario's, sdre)")
    sp.add_argument("--no-video", action="store_true", help="skip the video and the GIF")
    sp.add_argument("--no-figures", action="store_true", help="skip the figures and the paper experiments")
    add_video_options(sp)
    sp.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_demo)


def _cmd_demo(args) -> int:
    from ..demo import run_demo

    video_options(args)  # run_demo checks them too, by their Python names: here as typed
    m = run_demo(
        out=args.out,
        scenario=args.scenario,
        controller=args.controller,
        video=not args.no_video,
        size=args.size,
        fps=args.fps,
        seed=args.seed,
        figures=not args.no_figures,
        progress=not args.no_progress,
        camera=args.camera,
        profile=args.profile,
    )
    return 0 if m["passed"] else 1


def _add_render(sub) -> None:
    """The ``render`` command."""
    sp = sub.add_parser("render", help="render a saved log (log.npz) without simulating again")
    sp.add_argument("log", metavar="LOG.npz", help="a log written by simulate or demo")
    sp.add_argument("--out", required=True, metavar="VIDEO.mp4|VIDEO.gif", help="the video to write")
    add_video_options(sp)
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_render)


def _cmd_render(args) -> int:
    from ...outputs.render import describe_written, render_log
    from ...sim.log import SimLog

    opts = video_options(args)
    out = writable_file(args.out, "--out", [args.log])
    if out.suffix not in (".mp4", ".gif"):
        raise ValueError(f"--out {args.out!r}: must end in .mp4 or .gif")
    if out.suffix == ".gif":  # the GIF is the video asked for, not a preview beside one: --size is its size
        import dataclasses

        opts = dataclasses.replace(opts, gif_scale=1)
    log = SimLog.load_npz(args.log)
    info = render_log(
        log,
        out if out.suffix == ".mp4" else None,
        gif=out if out.suffix == ".gif" else None,
        options=opts,
        progress=not args.no_progress,
    )
    print("\n".join(describe_written(info)) + f" ({info['profile']} profile, GL renderer {info['gl_renderer']})")
    return 0


def _add_simulate(sub) -> None:
    """The ``simulate`` command."""
    sp = sub.add_parser(
        "simulate",
        help="run a scenario and write log and metrics",
        description="Run one scenario; exit 1 when the scenario's own acceptance check (the "
        "paper's rule for a fixed point or a path) fails or the run stops.",
    )
    sp.add_argument("scenario", metavar="SCENARIO", help="a scenario TOML file, or a shipped name (scara-mj list)")
    sp.add_argument("--out", required=True, metavar="DIR", help="folder for log.npz, log.csv and metrics.json")
    sp.add_argument("--controller", help=f"override the scenario's ({controllers_help()}; default settings)")
    sp.add_argument(
        "--params",
        metavar="FILE.toml",
        help="run with these parameters instead of the scenario's (e.g. a file from identify)",
    )
    sp.add_argument(
        "--plant-params",
        metavar="FILE.toml",
        help="simulate this robot while the controller and the planner use --params (or the scenario's "
        "[params]) as their model: e.g. the true robot, with the identified model as --params",
    )
    sp.add_argument(
        "--physics",
        choices=["mujoco", "analytic"],
        help="how the motion is computed, instead of the scenario's [sim] physics "
        "(MuJoCo, or the closed form; the robot itself: --plant-params)",
    )
    # the spelling of earlier versions (one release more, with a deprecation line): not in --help
    sp.add_argument("--plant", dest="plant_deprecated", choices=["mujoco", "analytic"], help=argparse.SUPPRESS)
    sp.add_argument(
        "--engine",
        choices=["auto", "python", "compiled"],
        help="override the scenario's loop engine (default: its [sim] engine, auto)",
    )
    sp.add_argument("--video", action="store_true", help="also write video.mp4 and preview.gif of the run")
    add_video_options(sp)
    sp.add_argument("--view", action="store_true", help="then serve the run's browser replay (as scara-mj view)")
    add_view_options(sp)
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_simulate)


def _cmd_simulate(args) -> int:
    from ...outputs.report import format_metrics, format_objects
    from ...sim.scenario import check_scenario, load_scenario, run_scenario

    source = resolve_scenario(args.scenario)
    sc = load_scenario(source)
    if args.params:
        sc = sc.with_params(load_params(args.params))
    if args.plant_params:
        sc = sc.with_plant(load_params(args.plant_params))
    if args.controller:
        sc = sc.with_controller(args.controller)
    if args.engine:
        sc = sc.with_sim(engine=args.engine)
    physics = args.physics
    if args.plant_deprecated is not None:
        if physics is not None:
            raise ValueError("--physics and --plant both given: give --physics only")
        renamed("--plant", "--physics", "the same values; --plant-params is the simulated robot")
        physics = args.plant_deprecated
    world = check_scenario(sc, physics)
    video_opts = video_options(args) if args.video else VideoOptions()
    if args.view:
        check_view_args(args)
    written = ["log.npz", "log.csv", "metrics.json"] + (["video.mp4", "preview.gif"] if args.video else [])
    check_output_folder(args.out, written, inputs=command_inputs(source, args.params, args.plant_params))
    print(f"scara-mj simulate: {sc.name} ({sc.controller}, physics {physics or sc.sim.physics}) -> {args.out}")
    log, m = run_scenario(
        sc,
        Path(args.out),
        physics=physics,
        progress=not args.no_progress,
        also_removes=("video.mp4", "preview.gif"),
        world=world,
    )
    out = Path(args.out)
    print(format_metrics(m))
    print(f"loop engine: {log.meta['engine']}, real-time factor {log.meta['real_time_factor']:.1f}x")
    if m.get("objects"):
        print(format_objects(m["objects"]))
    if "verdict" in m:
        print(m["verdict"]["text"])
    print(f"wrote {out / 'log.npz'}, {out / 'log.csv'}, {out / 'metrics.json'}")
    if args.view:
        try:
            _view(log, args)
        except ValueError as e:  # the run is done and saved: say where
            raise ValueError(f"{e}; the run's log is {out / 'log.npz'} (scara-mj view serves it)") from None
    if args.video:
        from ...outputs.render import describe_written, render_log

        info = render_log(
            log, out / "video.mp4", gif=out / "preview.gif", progress=not args.no_progress, options=video_opts
        )
        print("\n".join(describe_written(info)) + f" ({info['profile']} profile, GL renderer {info['gl_renderer']})")
    return 1 if "verdict" in m and not m["verdict"]["passed"] else 0


def _add_view(sub) -> None:
    """The ``view`` command."""
    sp = sub.add_parser(
        "view",
        help="replay a log in the browser: 3D scene, timeline, plots (needs the viewer extra)",
        description="Serve an interactive replay of LOG on this machine (loopback only unless --host), "
        "or --export it as one self-contained HTML page.",
    )
    sp.add_argument("log", metavar="LOG.npz", help="a log of this package (simulate, demo, a failed run's partial log)")
    sp.add_argument("--export", metavar="PAGE.html", help="write one self-contained page instead of serving")
    add_view_options(sp)
    sp.set_defaults(func=_cmd_view)


def _cmd_view(args) -> int:
    from ...sim.log import SimLog

    check_view_args(args)
    if args.export is not None:
        writable_file(args.export, "--export", [args.log])
    return _view(SimLog.load_npz(args.log), args)


def _view(log, args) -> int:
    """Serve (or export) the browser replay of ``log`` as ``view`` / ``simulate --view`` ask."""
    from ...outputs.viewer import ViewerServer, export_html, nonfinite_note, viewer_html

    kw = {"fps": args.view_fps, "max_frames": args.max_frames}
    note = nonfinite_note(log)
    if note:
        print(f"scara-mj {args.command}: note: {note}", file=sys.stderr)
    if getattr(args, "export", None) is not None:
        path = export_html(log, args.export, **kw)
        size = path.stat().st_size / 1e6
        print(f"wrote {path} ({size:.1f} MB, one self-contained page: open it in a browser, no server, no network)")
        return 0
    server = ViewerServer(viewer_html(log, **kw), host=args.host, port=args.port)
    where = "loopback only" if server.host in ("127.0.0.1", "::1", "localhost") else "ANY HOST THAT CAN REACH IT"
    print(f"scara-mj view: {server.url} ({where}; Ctrl-C stops it)", flush=True)
    serve_until_interrupted(server)
    return 0


def serve_until_interrupted(server) -> None:
    """Keep the viewer's server up until Ctrl-C, then stop it cleanly.

    Parameters
    ----------
    server : ViewerServer
        The running server of the replay; stopped on the way out, whatever ends the wait.
    """
    import time

    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()


def _add_check_plugin(sub) -> None:
    """The ``check-plugin`` command."""
    from ...plugins import CHECK_STEPS as DEFAULT_STEPS
    from ...plugins import CHECK_TOL as DEFAULT_TOL

    sp = sub.add_parser(
        "check-plugin",
        help="run a controller's Python __call__ and its compiled law side by side and compare them step by step",
        description="Run the first --steps control steps of SCENARIO with the Python and the compiled "
        "engine and compare the command, the state and the diagnostics at every step; a plug-in's "
        "kernel also runs with bounds checks on the Python run's states. Exit 1 naming the first "
        "step and joint where they differ (or where the kernel reads past an array).",
    )
    sp.add_argument("scenario", metavar="SCENARIO", help="scenario file or shipped name (e.g. paper_path)")
    sp.add_argument("--controller", help=f"check this one instead of the scenario's ({controllers_help()})")
    sp.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="control steps to compare")
    sp.add_argument(
        "--tol", type=float, default=DEFAULT_TOL, help="tolerance, relative to max(1, |value|), of each number"
    )
    sp.set_defaults(func=_cmd_check_plugin)


def _cmd_check_plugin(args) -> int:
    from ...sim.plugin_check import PluginMismatch, check_plugin

    try:
        report = check_plugin(args.controller, resolve_scenario(args.scenario), steps=args.steps, tol=args.tol)
    except PluginMismatch as e:
        print(f"scara-mj check-plugin: FAIL: {str(e).removeprefix('check_plugin: ')}", file=sys.stderr)
        return 1
    print(f"scara-mj check-plugin: {report}")
    return 0


def _add_compare(sub) -> None:
    """The ``compare`` command."""
    sp = sub.add_parser("compare", help="the paper's experiments under several controllers, one table")
    sp.add_argument(
        "--scenario",
        action="append",
        metavar="SCENARIO",
        help="scenario file or shipped name, repeatable (default: paper_fixed_point and paper_path)",
    )
    sp.add_argument(
        "--controllers",
        default=",".join(BUILTIN_NAMES),
        help=f"comma-separated controller names (default: {','.join(BUILTIN_NAMES)})",
    )
    sp.add_argument("--json", metavar="PATH", help="also write the rows as JSON")
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_compare)


def _cmd_compare(args) -> int:
    from ...outputs.report import format_comparison
    from ...sim.scenario import check_controller, compare_controllers, load_scenario, paper_scenarios

    sources = [resolve_scenario(f) for f in args.scenario or ()]
    scs = [load_scenario(f) for f in sources] if sources else paper_scenarios()
    ctrls = [c.strip() for c in args.controllers.split(",") if c.strip()]
    if not ctrls:
        raise ValueError(f"--controllers = {args.controllers!r}: name at least one, comma-separated")
    for sc in scs:
        for c in ctrls:
            check_controller(sc.with_controller(c))
    json_path = writable_file(args.json, "--json", sources) if args.json is not None else None
    rows = compare_controllers(scs, ctrls, progress=not args.no_progress)
    print(format_comparison(rows))
    if json_path:
        atomic_write_json(json_path, rows)
    return 0
