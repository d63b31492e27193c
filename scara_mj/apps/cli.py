"""The ``scara-mj`` command line: it parses, calls the library and prints.

Nothing that loads MuJoCo is imported before :func:`main` has checked that MuJoCo can start
(a missing GL library is one line naming it, not a traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import contextvars
import os
import sys
import traceback
from pathlib import Path

from .._numba import announce_compiling
from .._version import __version__
from ..atomic import OutputSet, atomic_write_json, atomic_write_text, check_output_folder, check_output_path
from ..control.controllers.registry import BUILTIN_NAMES, available_controllers
from ..model.params import PRESETS, load_params, preset
from ..outputs.render import (
    CAMERAS,
    FPS_RANGE,
    HEIGHT_RANGE,
    PROFILES,
    WIDTH_RANGE,
    RenderError,
    VideoOptions,
    check_video_options,
    diagnose_gl,
    gl_backend_problem,
)
from ..scenarios import (
    SCENARIO_DIR,
    resolve_scenario,
    resolve_sweep,
    scenario_path,
    shipped_scenarios,
    shipped_sweeps,
    sweep_path,
)

NO_PROGRESS = "no progress bar (for logs and CI)"
TRACEBACK_HELP = "on an error, print the full Python traceback (a plug-in's too) before the one-line message"


def _params_from_args(args):
    if getattr(args, "params", None):
        return load_params(args.params)
    return preset(args.preset)


def _inputs(*paths) -> list:
    """The files a command reads: those named (None skipped) and the shipped scenarios and
    sweeps (every command that runs one reads them), which no output may be."""
    shipped = [scenario_path(n) for n in shipped_scenarios()] + [sweep_path(n) for n in shipped_sweeps()]
    return [p for p in paths if p] + shipped


#: The output files of the command running (:func:`main`): no two may be the same file.
_OUTPUTS: contextvars.ContextVar[OutputSet | None] = contextvars.ContextVar("scara_mj_outputs", default=None)


@contextlib.contextmanager
def _command_outputs():
    """A fresh :class:`OutputSet` for one command, which :func:`_writable_file` fills."""
    token = _OUTPUTS.set(OutputSet())
    try:
        yield
    finally:
        _OUTPUTS.reset(token)


def _writable_file(path: str | Path, option: str, inputs=(), label: str | None = None) -> Path:
    """Refuse an output file that cannot be written, that is one of ``inputs`` (or a
    shipped scenario), or that is the same file as another output of the command (``label``:
    how that message names it, default ``option``), before any work."""
    from ..sim.runner import check_out_dir

    path = check_output_path(path, inputs=_inputs(*inputs), option=option, outputs=_OUTPUTS.get(), label=label)
    try:
        check_out_dir(path.parent if str(path.parent) else Path("."))
    except ValueError as e:  # the folder's message, with the option as typed
        raise ValueError(f"{option} {str(path)!r}: {e}") from None
    return path


def _check_view_args(args) -> None:
    """The browser replay's options (--host, --port, --view-fps, --max-frames), before any work."""
    from ..outputs.viewer import check_address, check_frame_options

    check_frame_options(args.view_fps, args.max_frames, names=("--view-fps", "--max-frames"))
    if getattr(args, "export", None) is None:
        check_address(args.host, args.port, port_name="--port", host_name="--host", bind=True)


# ---- commands -------------------------------------------------------------------------------
def _cmd_validate(args) -> int:
    from ..model.validate import check_tolerance, cross_validate, random_sets_for

    if args.samples < 1:
        raise ValueError(f"--samples = {args.samples}: must be >= 1")
    check_tolerance(args.tol, "--tol")
    json_path = _writable_file(args.json, "--json", [args.params]) if args.json is not None else None
    if args.random:
        sets = random_sets_for(args.samples)
        rep = cross_validate(samples=args.samples, seed=args.seed, random_sets=sets, tol=args.tol)
        label = f"{sets} random parameter sets (random gravity and payload)"
    else:
        p = _params_from_args(args)
        rep = cross_validate(p, samples=args.samples, seed=args.seed, tol=args.tol)
        label = f"preset {p.name}" if not args.params else f"parameters {args.params}"
    print(f"scara-mj validate: analytic model vs MuJoCo, {label}, seed {args.seed}")
    print(rep.table())
    if json_path:
        atomic_write_json(json_path, rep.to_dict())
    return 0 if rep.ok else 1


def _cmd_import(args) -> int:
    from ..model.importer import RobotImportError, import_robot
    from ..model.params import params_toml

    if args.format != "mjcf":
        raise ValueError("--format: not with --from (the output is a parameter file, TOML)")
    if Path(args.out).suffix != ".toml":
        raise ValueError(f"--out {args.out!r}: with --from the output is a parameter file; give a .toml name")
    masses: dict[str, float] = {}
    typed: dict[str, str] = {}
    for item in args.mass:
        body, eq, kg = item.partition("=")
        body = body.strip()
        if body in typed:
            raise ValueError(f"--mass {item}: {body} given twice (--mass {typed[body]}); give each body once")
        try:
            masses[body], typed[body] = float(kg), item
        except ValueError:
            eq = ""
        if not eq:
            raise ValueError(f"--mass {item!r}: expected BODY=KG, e.g. link1=2.5 (bodies link1, link2, quill)")
    out = _writable_file(args.out, "--out", [args.from_robot])
    try:
        robot = import_robot(args.from_robot, masses=masses, lock_at=args.lock_at, snap=not args.no_snap)
    except RobotImportError as e:  # named as the options are typed
        if e.cli is None:
            raise
        raise RobotImportError(e.cli) from None
    header = f"Imported by scara-mj model --from {args.from_robot}: q = sign * q_file + offset ([source])."
    atomic_write_text(out, params_toml(robot.params, header, robot.source))
    s = robot.source
    print(f"wrote {out} (parameters of {s['file']}, {s['format'].upper()}, robot {robot.params.name!r})")
    print(f"  joints theta1, theta2, d3 = {', '.join(s['joints'])}; sign {s['sign']}")
    if s["locked"]:
        print(f"  locked: {', '.join(f'{n} at {a:g}' for n, a in zip(s['locked'], s['locked_at']))}")
    for note in robot.notes:
        print(f"  note: {note}")
    return 0


def _cmd_model(args) -> int:
    from ..model.mjcf import write_model
    from ..model.urdf import write_urdf

    if args.from_robot:
        return _cmd_import(args)
    if args.mass or args.lock_at is not None or args.no_snap:
        raise ValueError("--mass, --lock-at, --no-snap: only with --from ROBOT")
    p = _params_from_args(args)
    out = _writable_file(args.out, "--out", [args.params])
    path = write_urdf(p, out) if args.format == "urdf" else write_model(p, out)
    print(f"wrote {path} ({args.format.upper()}, preset {p.name})")
    if args.format == "urdf" and (any(p.stiffness) or any(p.armature)):
        print("  URDF has no joint springs and no armature: left out (the file says so in a comment)")
    return 0


def _cmd_list(args) -> int:
    import shutil

    from ..outputs.report import describe_params, format_table
    from ..sim.scenario import load_scenario

    width = max(60, shutil.get_terminal_size((120, 24)).columns)
    print("scenarios (scara-mj simulate NAME, or a file):")
    rows: list[tuple[str, ...]] = []
    for name in shipped_scenarios():
        sc = load_scenario(SCENARIO_DIR / f"{name}.toml")
        rows.append((name, sc.trajectory["type"] if sc.trajectory is not None else sc.world_type, sc.description))
    name_w = sum(max(len(r[c]) for r in rows) + 2 for c in range(2)) + 2
    print("\n".join(format_table(rows, last_width=max(30, width - name_w))))
    print("controllers (--controller NAME; or package.module:Class):")
    print("\n".join(format_table([(name, where) for name, where in available_controllers().items()])))
    print("presets (--preset NAME):")
    for name in PRESETS:
        first, second = describe_params(preset(name))
        print(f"  {name}: {first}\n    {second}")
    print("sweeps (scara-mj sweep NAME --out DIR, or a file):")
    print("\n".join(f"  {name}" for name in shipped_sweeps()))
    return 0


def _cmd_simulate(args) -> int:
    from ..outputs.report import format_metrics, format_objects
    from ..sim import runner
    from ..sim.scenario import load_scenario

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
    runner.check_scenario(sc, plant=args.plant)
    video_opts = _video_options(args) if args.video else VideoOptions()
    if args.view:
        _check_view_args(args)
    written = ["log.npz", "log.csv", "metrics.json"] + (["video.mp4", "preview.gif"] if args.video else [])
    check_output_folder(args.out, written, inputs=_inputs(source, args.params, args.plant_params))
    print(f"scara-mj simulate: {sc.name} ({sc.controller}, plant {args.plant or sc.sim.plant}) -> {args.out}")
    log, m = runner.run_scenario(
        sc, Path(args.out), plant=args.plant, progress=not args.no_progress, also_removes=("video.mp4", "preview.gif")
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
        from ..outputs.render import describe_written, render_log

        info = render_log(
            log, out / "video.mp4", gif=out / "preview.gif", progress=not args.no_progress, options=video_opts
        )
        print("\n".join(describe_written(info)) + f" ({info['profile']} profile, GL renderer {info['gl_renderer']})")
    return 1 if "verdict" in m and not m["verdict"]["passed"] else 0


def serve_until_interrupted(server) -> None:
    """Keep the viewer's server up until Ctrl-C, then stop it cleanly."""
    import time

    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()


def _view(log, args) -> int:
    """Serve (or export) the browser replay of ``log`` as ``view`` / ``simulate --view`` ask."""
    from ..outputs.viewer import ViewerServer, export_html, nonfinite_note, viewer_html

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


def _cmd_view(args) -> int:
    from ..sim.log import SimLog

    _check_view_args(args)
    if args.export is not None:
        _writable_file(args.export, "--export", [args.log])
    return _view(SimLog.load_npz(args.log), args)


def _cmd_check_plugin(args) -> int:
    from ..sim.plugin_check import PluginMismatch, check_plugin

    try:
        report = check_plugin(args.controller, resolve_scenario(args.scenario), steps=args.steps, tol=args.tol)
    except PluginMismatch as e:
        print(f"scara-mj check-plugin: FAIL: {str(e).removeprefix('check_plugin: ')}", file=sys.stderr)
        return 1
    print(f"scara-mj check-plugin: {report}")
    return 0


def _cmd_compare(args) -> int:
    from ..outputs.report import format_comparison
    from ..sim import runner
    from ..sim.scenario import load_scenario

    sources = [resolve_scenario(f) for f in args.scenario or ()]
    scs = [load_scenario(f) for f in sources] if sources else runner.paper_scenarios()
    ctrls = [c.strip() for c in args.controllers.split(",") if c.strip()]
    if not ctrls:
        raise ValueError(f"--controllers = {args.controllers!r}: name at least one, comma-separated")
    for sc in scs:
        for c in ctrls:
            sc.with_controller(c)
    json_path = _writable_file(args.json, "--json", sources) if args.json is not None else None
    rows = runner.compare_controllers(scs, ctrls, progress=not args.no_progress)
    print(format_comparison(rows))
    if json_path:
        atomic_write_json(json_path, rows)
    return 0


def _cmd_demo(args) -> int:
    from .demo import run_demo

    _video_options(args)  # run_demo checks them too, by their Python names: here as typed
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


def _cmd_render(args) -> int:
    from ..outputs.render import describe_written, render_log
    from ..sim.log import SimLog

    opts = _video_options(args)
    out = _writable_file(args.out, "--out", [args.log])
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


def _cmd_derive(args) -> int:
    try:
        from ..model.derive import code_report, latex_report, require_sympy

        require_sympy()
    except ImportError as e:
        raise ValueError(str(e)) from None
    print(code_report() if args.code else latex_report())
    return 0


def _cmd_errata(args) -> int:
    from ..studies.errata import errata_markdown, gravity_figure

    out = _writable_file(args.write, "--write") if args.write is not None else None
    fig = None
    if out:
        fig = out.parent / "figures" / "paper_gravity.png"
        for f in (fig, fig.with_suffix(".svg")):  # before the measurements, which take a while
            _writable_file(f, "--write", label="--write's figure")
    text = errata_markdown()
    if out and fig:
        gravity_figure(fig)
        atomic_write_text(out, text)
        print(f"wrote {out} and {fig}")
    else:
        print(text, end="")
    return 0


def _cmd_bench(args) -> int:
    from ..outputs.report import format_bench
    from ..studies.bench import run_bench

    out = _writable_file(args.out, "--out")
    parts = [p.strip() for p in args.parts.split(",") if p.strip()] if args.parts is not None else None
    r = run_bench(out, quick=args.quick, progress=not args.no_progress, parts=parts)
    print(format_bench(r))
    print(f"wrote {out}")
    if r["failed_parts"]:
        failed = "; ".join(f"{name} ({why})" for name, why in r["failed_parts"].items())
        print(
            f"scara-mj bench: {len(r['failed_parts'])} of {len(r['parts'])} parts failed: {failed}; "
            f"the others' results are in {out}",
            file=sys.stderr,
        )
        return 1
    return 0


def _cmd_sweep(args) -> int:
    from ..sim.runner import output_folder
    from ..studies.sweep import load_sweep, run_sweep, write_sweep_figures

    if not str(args.sweep).strip():  # Path("") is ".", which would read as "a folder"
        raise ValueError(f"SWEEP: empty; give a sweep file or a shipped sweep's name ({', '.join(shipped_sweeps())})")
    sweep_file = resolve_sweep(args.sweep)
    spec = load_sweep(sweep_file)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers = {args.workers}: must be >= 1")
    figures = [f"sweep_{p}.{ext}" for p in (*spec.parameters, "success") for ext in ("png", "svg")]
    written = ["results.csv", "table.csv", "summary.json", "sweep.json", *figures]
    check_output_folder(args.out, written, inputs=_inputs(sweep_file, spec.scenario))
    with output_folder(args.out) as out:
        summary = run_sweep(
            spec,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            local_cluster=args.local_cluster,
            progress=not args.no_progress,
            batch=args.batch,
            threads=args.threads,
            adopt=args.adopt,
        )
        write_sweep_figures(spec, out)
    print(
        f"sweep {summary['name']}: {summary['samples']} samples ({summary['ran_now']} run now, "
        f"{summary['resumed']} resumed), {summary['ok']} ok, {summary['failed']} failed, "
        f"success rate {100 * summary['success_rate']:.1f} %, {summary['wall_s']:.1f} s on {summary['executor']}"
    )
    print(
        f"wrote {out / 'table.csv'}, {out / 'results.csv'}, {out / 'summary.json'}, {out / 'sweep.json'} "
        "and the figures"
    )
    return 0


def _cmd_motors(args) -> int:
    from ..outputs.report import format_motor_table
    from ..sim.runner import output_folder
    from ..studies.motors import motor_study, motors_within_limits

    check_output_folder(args.out, ["motors.json"], inputs=_inputs())
    with output_folder(args.out) as out:
        rows = motor_study(out, progress=not args.no_progress)
        print(format_motor_table(rows))
        ok = motors_within_limits(rows)
        print(f"voltages and currents within the motors' limits: {'yes' if ok else 'NO'}")
        atomic_write_json(out / "motors.json", rows)
    print(f"wrote {out / 'motors.json'} and the figures motors_*.png/svg")
    return 0 if ok else 1


def _numbers(text: str, name: str, n: int | None = None) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{name} = {text!r}: expected comma-separated numbers") from None
    if n is not None and len(vals) != n:
        raise ValueError(f"{name} = {text!r}: expected {n} comma-separated numbers (theta1, theta2, d3)")
    return vals


def _cmd_identify(args) -> int:
    from ..model.identify import OptionError
    from ..outputs.report import format_identification as format_report
    from ..studies.identification import identify_log

    inputs = [args.log, args.check, args.prior]  # a preset's name is no file: skipped
    out = _writable_file(args.out, "--out", inputs)
    report = _writable_file(args.report, "--report", inputs) if args.report is not None else None
    if args.figure == "":
        raise ValueError("--figure: empty path")
    if args.figure and not args.check:
        raise ValueError("--figure: needs --check LOG (the figure shows the check)")
    if args.figure is not None:
        for ext in ("png", "svg"):  # its folder too, before the work
            _writable_file(f"{args.figure}.{ext}", "--figure", inputs)
    sensors = {"encoder_bits": args.encoder_bits, "force_noise": args.force_noise, "seed": args.seed}
    given = {k: v for k, v in sensors.items() if v is not None}  # the rest: emulate_sensors' defaults
    if given and not args.emulate_sensors:
        raise ValueError(
            f"--{next(iter(given)).replace('_', '-')}: only with --emulate-sensors (it sets the emulation)"
        )
    try:
        r = identify_log(
            args.log,
            out,
            prior=args.prior,
            report=report,
            check=args.check,
            figure=args.figure,
            cutoff_hz=args.cutoff_hz,
            hold=args.hold,
            emulate=given if args.emulate_sensors else None,
            reversals=args.reversals,
        )
    except OptionError as e:  # named as on this command line, not as the Python argument
        raise ValueError(e.named(f"--{e.option.replace('_', '-')}")) from None
    print(format_report(r))
    wrote = [str(out)] + ([str(report)] if report else []) + ([f"{args.figure}.png/svg"] if args.figure else [])
    print(f"wrote {', '.join(wrote)}")
    return 0


def _cmd_cycle(args) -> int:
    from ..studies.cycle import standard_cycle

    payloads = _numbers(args.payloads, "--payloads")
    vlim = _numbers(args.velocity_limits, "--velocity-limits", 3)
    check_output_folder(args.out, ["cycle.json"], inputs=_inputs())
    r = standard_cycle(
        args.out,
        payloads=payloads,
        cycles=args.cycles,
        seed=args.seed,
        margin=args.margin,
        velocity_limits=vlim,
        progress=None if args.no_progress else print,
    )
    print(r["verdict"]["text"])
    print(f"wrote {args.out}/cycle.json, cycle_profiles.png/svg, repeatability.png/svg")
    return 0 if r["verdict"]["passed"] else 1


# ---- the parser -------------------------------------------------------------------------------
def _controllers_help() -> str:
    names = list(available_controllers())
    return f"controller: {', '.join(names)}, or package.module:Class"


def _add_view_command(sub) -> None:
    """The ``view`` command."""
    sp = sub.add_parser(
        "view",
        help="replay a log in the browser: 3D scene, timeline, plots (needs the viewer extra)",
        description="Serve an interactive replay of LOG on this machine (loopback only unless --host), "
        "or --export it as one self-contained HTML page.",
    )
    sp.add_argument("log", metavar="LOG.npz", help="a log of this package (simulate, demo, a failed run's partial log)")
    sp.add_argument("--export", metavar="PAGE.html", help="write one self-contained page instead of serving")
    _add_view_options(sp)
    sp.set_defaults(func=_cmd_view)


def _add_check_plugin_command(sub) -> None:
    """The ``check-plugin`` command."""
    from ..plugins import CHECK_STEPS as DEFAULT_STEPS
    from ..plugins import CHECK_TOL as DEFAULT_TOL

    sp = sub.add_parser(
        "check-plugin",
        help="run a controller's Python __call__ and its compiled law side by side and compare them step by step",
        description="Run the first --steps control steps of SCENARIO with the Python and the compiled "
        "engine and compare the command, the state and the diagnostics at every step; a plug-in's "
        "kernel also runs with bounds checks on the Python run's states. Exit 1 naming the first "
        "step and joint where they differ (or where the kernel reads past an array).",
    )
    sp.add_argument("scenario", metavar="SCENARIO", help="scenario file or shipped name (e.g. paper_path)")
    sp.add_argument("--controller", help=f"check this one instead of the scenario's ({_controllers_help()})")
    sp.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="control steps to compare")
    sp.add_argument(
        "--tol", type=float, default=DEFAULT_TOL, help="tolerance, relative to max(1, |value|), of each number"
    )
    sp.set_defaults(func=_cmd_check_plugin)


def _add_view_options(sp):
    """--host, --port, --view-fps, --max-frames: the browser replay's options."""
    sp.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to serve on: loopback by default; another one lets that network in, with no password",
    )
    sp.add_argument("--port", type=int, default=8765, help="port to serve on (0: any free one)")
    sp.add_argument("--view-fps", type=float, default=25.0, help="replay frames a second of the run")
    sp.add_argument("--max-frames", type=int, default=400, help="at most this many frames (evenly spread)")


def _add_video_options(sp):
    """--size, --fps, --camera, --profile: the same for every command that writes a video."""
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


def _video_options(args):
    """The checked :class:`VideoOptions` of --size/--fps/--camera/--profile."""
    from .demo import parse_size

    w, h = parse_size(args.size, "--size")
    opts = VideoOptions(width=w, height=h, fps=float(args.fps), camera=args.camera, profile=args.profile)
    check_video_options(opts, names={k: f"--{k}" for k in ("size", "fps", "camera", "profile")})
    return opts


def _add_params(sp):
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--preset", default="paper", choices=list(PRESETS), help="parameter preset (default: paper)")
    g.add_argument("--params", metavar="FILE.toml", help="parameters from a TOML file (preset = ... plus fields)")
    return g


def _add_model_commands(sub):
    sp = sub.add_parser(
        "validate",
        help="cross-validate the analytic model against MuJoCo",
        description="M, bias, passive, inverse and forward dynamics, FK, Jacobian and energies "
        "of the analytic model against MuJoCo at random states; exit 1 on FAIL.",
    )
    _add_params(sp)
    sp.add_argument(
        "--random", action="store_true", help="spread the samples over random parameter sets (one per 50 samples)"
    )
    sp.add_argument("--samples", type=int, default=200, help="random states to compare (default 200)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the random states and parameter sets (default 0)")
    sp.add_argument("--tol", type=float, default=1e-9, help="relative tolerance of PASS, finite and > 0 (default 1e-9)")
    sp.add_argument("--json", metavar="PATH", help="also write the report as JSON")
    sp.set_defaults(func=_cmd_validate)

    sp = sub.add_parser(
        "model",
        help="write the MJCF (or URDF) model for a preset or parameter file, or import a robot's URDF/MJCF",
        description="Write the MJCF (default) or URDF of a preset or parameter file; or, with --from, "
        "import a hinge-hinge-slide robot's URDF or MJCF into a parameter file (with a [source] table "
        "mapping its joints to the file's).",
    )
    g = _add_params(sp)
    g.add_argument(
        "--from",
        dest="from_robot",
        metavar="ROBOT.urdf|.xml",
        help="import this URDF or MJCF; --out is then the parameter file (TOML) to write",
    )
    sp.add_argument(
        "--mass",
        action="append",
        default=[],
        metavar="BODY=KG",
        help="with --from: the mass of a body (link1, link2, quill) the file gives no inertial",
    )
    sp.add_argument(
        "--lock-at", type=float, default=None, metavar="RAD", help="with --from: the position of a locked wrist joint"
    )
    sp.add_argument(
        "--no-snap",
        action="store_true",
        help="with --from: the URDF's angles as written (not 1.5708 as pi/2); a tilt of the whole arm "
        "becomes a horizontal part of gravity",
    )
    sp.add_argument("--out", required=True, metavar="PATH", help="the model file to write")
    sp.add_argument(
        "--format",
        choices=["mjcf", "urdf"],
        default="mjcf",
        help="MuJoCo's MJCF, or URDF for ROS (RViz, MoveIt), PyBullet, Pinocchio, Drake",
    )
    sp.set_defaults(func=_cmd_model)

    sp = sub.add_parser("derive", help="print the dynamics derived symbolically from the DH table (needs sympy)")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--latex", action="store_true", help="LaTeX (default)")
    g.add_argument("--code", action="store_true", help="Python expressions")
    sp.set_defaults(func=_cmd_derive)

    sp = sub.add_parser("errata", help="the paper's errata with measured discrepancies (docs/errata.md)")
    sp.add_argument("--write", metavar="PATH", help="write the page (and its figure) instead of printing it")
    sp.set_defaults(func=_cmd_errata)

    sp = sub.add_parser("list", help="the shipped scenarios, the controllers (entry points included), the presets")
    sp.set_defaults(func=_cmd_list)


def _add_sweep_command(sub) -> None:
    """The ``sweep`` command."""
    sp = sub.add_parser("sweep", help="run a robustness sweep (process pool or Dask)")
    sp.add_argument(
        "sweep",
        metavar="SWEEP",
        help=f"a sweep file, or the name of a shipped one ({', '.join(shipped_sweeps())})",
    )
    sp.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="folder for results.csv, table.csv, summary.json, sweep.json, figures; an interrupted sweep "
        "resumes there (a folder of another sweep is refused)",
    )
    sp.add_argument(
        "--adopt",
        action="store_true",
        help="resume rows that have no sweep.json (an earlier version's folder) as this sweep's, once each "
        "row's sample is checked to be one of this sweep's",
    )
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://host:8786")
    g.add_argument("--local-cluster", action="store_true", help="start a Dask LocalCluster for the run")
    sp.add_argument("--workers", type=int, help="processes (default: all cores)")
    sp.add_argument(
        "--batch",
        type=int,
        default=8,
        help="samples a worker runs together, their compiled loops in one parallel call",
    )
    sp.add_argument("--threads", type=int, default=1, help="threads of each worker's batch")
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_sweep)


def _add_sim_commands(sub):
    sp = sub.add_parser(
        "simulate",
        help="run a scenario and write log and metrics",
        description="Run one scenario; exit 1 when the scenario's own acceptance check (the "
        "paper's rule for a fixed point or a path) fails or the run stops.",
    )
    sp.add_argument("scenario", metavar="SCENARIO", help="a scenario TOML file, or a shipped name (scara-mj list)")
    sp.add_argument("--out", required=True, metavar="DIR", help="folder for log.npz, log.csv and metrics.json")
    sp.add_argument("--controller", help=f"override the scenario's ({_controllers_help()}; default settings)")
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
    sp.add_argument("--plant", choices=["mujoco", "analytic"], help="override the scenario's plant")
    sp.add_argument(
        "--engine",
        choices=["auto", "python", "compiled"],
        help="override the scenario's loop engine (default: its [sim] engine, auto)",
    )
    sp.add_argument("--video", action="store_true", help="also write video.mp4 and preview.gif of the run")
    _add_video_options(sp)
    sp.add_argument("--view", action="store_true", help="then serve the run's browser replay (as scara-mj view)")
    _add_view_options(sp)
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_simulate)

    _add_view_command(sub)
    _add_check_plugin_command(sub)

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

    _add_sweep_command(sub)

    sp = sub.add_parser("motors", help="the pi/6 path and pick-and-place with and without DC motors")
    sp.add_argument("--out", default="renders", metavar="DIR", help="folder for motors.json and the figures")
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_motors)

    sp = sub.add_parser("bench", help="benchmark the hot paths side by side (writes renders/bench.json)")
    sp.add_argument("--out", default="renders/bench.json", metavar="PATH", help="the JSON file to write")
    sp.add_argument("--quick", action="store_true", help="fewer samples and repeats")
    sp.add_argument(
        "--parts",
        metavar="PART,PART,...",
        help="run only these parts, comma-separated, e.g. sweep,memory (default: all; a wrong name lists them)",
    )
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_bench)


def _add_study_commands(sub):
    sp = sub.add_parser(
        "identify",
        help="identify the model from a log: a parameter file and a report",
        description="Base parameters of the dynamics from logged positions and forces (zero-phase "
        "filtered derivatives, weighted least squares, a constrained refit when the "
        "plain one is not physically consistent), mapped to a parameter file that "
        "validate, model and scenarios accept. LOG: a log.npz of scara-mj or a CSV "
        "with columns t,q1,q2,q3,tau1,tau2,tau3.",
    )
    sp.add_argument("log", metavar="LOG", help="the log of an exciting motion (e.g. simulate excitation)")
    sp.add_argument("--out", required=True, metavar="PARAMS.toml", help="the parameter file to write")
    sp.add_argument(
        "--prior",
        metavar="PRESET|FILE.toml",
        help="geometry and the splits a log cannot tell (link masses, COM of link 1, quill inertia); "
        "default: the paper preset",
    )
    sp.add_argument("--report", metavar="REPORT.json", help="also write the report as JSON")
    sp.add_argument("--check", metavar="LOG", help="a second log: how well the identified model predicts its forces")
    sp.add_argument("--figure", metavar="STEM", help="with --check: the figure of logged vs predicted forces")
    sp.add_argument(
        "--cutoff-hz",
        type=float,
        default=20.0,
        help="zero-phase low-pass cutoff, Hz: > 0 and below the log's Nyquist frequency (half its sampling rate)",
    )
    sp.add_argument(
        "--reversals",
        choices=["auto", "exclude", "keep"],
        default="auto",
        help="rows near a joint's velocity reversal, where dry friction is not sign(qd): left out when "
        "the residual there shows it (auto), always (exclude), never (keep)",
    )
    sp.add_argument(
        "--hold",
        choices=["zoh", "sample"],
        default="zoh",
        help="zoh: each logged force held until the next row (a controller's output; default); "
        "sample: forces sampled at the row's time",
    )
    sp.add_argument(
        "--emulate-sensors",
        action="store_true",
        help="for a simulated log: quantise the positions and add force noise first",
    )
    sp.add_argument("--encoder-bits", type=int, help="with --emulate-sensors: bits a turn, in [8, 32] (18)")
    sp.add_argument(
        "--force-noise",
        type=float,
        help="with --emulate-sensors: force noise std as a fraction of the limits, in [0, 0.5) (0.002)",
    )
    sp.add_argument("--seed", type=int, help="with --emulate-sensors: noise seed, >= 0 (0)")
    sp.set_defaults(func=_cmd_identify)

    sp = sub.add_parser(
        "cycle",
        help="the industrial standard cycle: time-optimal vs quintic per payload, "
        "tracking in MuJoCo, ISO 9283 repeatability",
        description="25 mm up, 305 mm across, 25 mm down and back on the industrial preset, for "
        "each payload: time-optimal (TOPP-RA) and limit-scaled quintic cycle times on "
        "the same path, SDRE tracking in MuJoCo, and the pose repeatability over "
        "repeated cycles with sensor noise; exit 1 if a tracked force exceeds its limit.",
    )
    sp.add_argument("--out", default="renders/cycle", metavar="DIR", help="folder for cycle.json and the figures")
    sp.add_argument(
        "--payloads",
        default="0,0.25,0.5,0.75,1",
        metavar="KG,KG,...",
        help="payloads in kg, in [0, 3] (default 0,0.25,0.5,0.75,1; rated 1)",
    )
    sp.add_argument(
        "--velocity-limits",
        default="7.5,12,1.1",
        metavar="V1,V2,V3",
        help="joint speed limits rad/s, rad/s, m/s (default 7.5,12,1.1: estimates)",
    )
    sp.add_argument("--margin", type=float, default=0.2, help="fraction of each limit left for feedback, in (0, 1)")
    sp.add_argument("--cycles", type=int, default=30, help="cycles of the repeatability run (default 30, ISO 9283)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_cycle)


def _add_video_commands(sub):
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
    sp.add_argument("--controller", help=f"{_controllers_help()} (default: the scenario's, sdre)")
    sp.add_argument("--no-video", action="store_true", help="skip the video and the GIF")
    sp.add_argument("--no-figures", action="store_true", help="skip the figures and the paper experiments")
    _add_video_options(sp)
    sp.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_demo)

    sp = sub.add_parser("render", help="render a saved log (log.npz) without simulating again")
    sp.add_argument("log", metavar="LOG.npz", help="a log written by simulate or demo")
    sp.add_argument("--out", required=True, metavar="VIDEO.mp4|VIDEO.gif", help="the video to write")
    _add_video_options(sp)
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_render)


class _DefaultsFormatter(argparse.HelpFormatter):
    """Every option that has a default says it in its help (unless the help already does)."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        if action.option_strings and d not in (None, False, argparse.SUPPRESS) and "default" not in text.lower():
            text += f" (default {d})"
        return text


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``scara-mj`` and its commands (the CLI reference is generated from it)."""
    ap = argparse.ArgumentParser(
        prog="scara-mj",
        description="A 3-DOF SCARA (hinge, hinge, slide) simulator on "
        "MuJoCo: pick-and-place, SDRE/LQR/computed-torque/PD control, validated model.",
    )
    ap.add_argument("--version", action="version", version=f"scara-mj {__version__}")
    ap.add_argument("--traceback", action="store_true", help=TRACEBACK_HELP)
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_video_commands(sub)
    _add_sim_commands(sub)
    _add_model_commands(sub)
    _add_study_commands(sub)
    for sp in sub.choices.values():
        sp.formatter_class = _DefaultsFormatter
        # also after the command (scara-mj simulate ... --traceback); SUPPRESS: not unset if given before
        sp.add_argument("--traceback", action="store_true", default=argparse.SUPPRESS, help=TRACEBACK_HELP)
    return ap


def _needs_rendering(args) -> bool:
    """Whether the command draws frames (and so needs the headless GL backend)."""
    return (
        args.command == "render"
        or (args.command == "demo" and not args.no_video)
        or (args.command == "simulate" and args.video)
    )


def _mujoco_starts(rendering: bool) -> str | None:
    """None if MuJoCo imports (and, for a command that renders, its GL backend's libraries are
    there); else why not, in one line (a missing GL library, named).

    A command that does not render runs whatever the GL backend: PyOpenGL 3.1 fails inside
    ``import mujoco`` when the library of ``MUJOCO_GL=osmesa`` is missing (PyOpenGL 4 does not),
    so such a command imports MuJoCo with its GL backend switched off for the import only; the
    user's ``MUJOCO_GL`` is put back at once (child processes see it unchanged)."""
    if rendering:
        missing = gl_backend_problem()
        if missing is not None:
            return missing
    try:
        import mujoco  # noqa: F401
    except Exception as e:  # noqa: BLE001 - any failure of the import: say which library
        why = diagnose_gl(e)
        if rendering:
            return why
        try:
            with _gl_backend_off():
                import mujoco  # noqa: F401,F811
        except Exception:  # noqa: BLE001 - not the GL backend after all: report the first failure
            return why
    return None


@contextlib.contextmanager
def _gl_backend_off():
    saved = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = "disable"
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("MUJOCO_GL", None)
        else:
            os.environ["MUJOCO_GL"] = saved


def main(argv=None) -> int:
    """Run ``scara-mj`` with ``argv`` (default: the process's); returns the exit code (0 ok, 1 a run failed
    its check or stopped, 2 bad input, 130 interrupted)."""
    ap = build_parser()
    args = ap.parse_args(argv)
    rendering = _needs_rendering(args)
    why = _mujoco_starts(rendering)
    if why is not None:
        what = "headless rendering cannot start" if rendering else "MuJoCo cannot start"
        print(f"scara-mj {args.command}: error: {what}: {why}", file=sys.stderr)
        return 2
    from ..plugins import raised_at
    from ..sim.errors import SimulationError, SimulationInterrupted
    from ..sim.mujoco_timer import timers_off

    # MuJoCo's per-step timers (a clock read ~30 times a step, 29 % of it here) are off for
    # the commands: the process is the command's own. Not for bench, whose floors are
    # MuJoCo's as shipped (it measures the difference apart).
    timers = contextlib.nullcontext() if args.command == "bench" else timers_off()
    try:
        with announce_compiling(), timers, _command_outputs():
            return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, PermissionError, IsADirectoryError, RenderError) as e:
        _print_traceback(args, e)
        msg = " ".join(str(e).split())
        where = raised_at(e)  # an exception from inside a plug-in: its file and line
        if where not in msg:
            msg += where
        # a library message may start with the name of the function that raised it, which is
        # often the command's own: "scara-mj identify: error: identify: ..." says it twice
        if msg.startswith(f"{args.command}: "):
            msg = msg[len(args.command) + 2 :]
        print(f"scara-mj {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except SimulationError as e:
        _print_traceback(args, e)
        # saved_to: set by the commands that write a partial log (a path, or None when the run
        # stopped before its first step); absent for the others.
        saved = getattr(e, "saved_to", False)
        where = (
            f"; partial log in {saved}" if saved else "" if saved is False else "; no step completed, nothing written"
        )
        if isinstance(e, SimulationInterrupted):
            print(f"scara-mj {args.command}: {e}{where}", file=sys.stderr)
            return 130
        print(f"scara-mj {args.command}: run stopped: {e}{where}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"scara-mj {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (scara-mj list | head): stop quietly, as command-line tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except Exception as e:
        where = raised_at(e)
        if not where:
            raise  # not from a plug-in: a bug of scara-mj keeps its traceback
        _print_traceback(args, e)
        print(f"scara-mj {args.command}: error: {type(e).__name__}: {' '.join(str(e).split())}{where}", file=sys.stderr)
        return 2


def _print_traceback(args, e: BaseException) -> None:
    """--traceback: the whole traceback (the exception's causes included) before the line."""
    if getattr(args, "traceback", False):
        traceback.print_exception(e, file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
