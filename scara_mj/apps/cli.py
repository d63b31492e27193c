"""The ``scara-mj`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


from ..atomic import atomic_write_json, atomic_write_text
from ..model.params import PRESETS, load_params, preset
from ..outputs.render import RenderError
from ..sim.errors import SimulationError, SimulationInterrupted
from ..sim.runner import COMPARED_CONTROLLERS


def _params_from_args(args):
    if getattr(args, "params", None):
        return load_params(args.params)
    return preset(args.preset)


def cmd_validate(args) -> int:
    from ..model.validate import cross_validate, random_sets_for

    if args.samples < 1:
        raise ValueError(f"--samples = {args.samples}: must be >= 1")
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
    if args.json:
        atomic_write_text(Path(args.json), json.dumps(rep.to_dict(), indent=2))
    return 0 if rep.ok else 1


def cmd_model(args) -> int:
    from ..model.mjcf import write_model

    p = _params_from_args(args)
    path = write_model(p, args.out)
    print(f"wrote {path} (preset {p.name})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scara-mj", description="SCARA (RRP) simulator on MuJoCo.")
    sub = ap.add_subparsers(dest="command", required=True)

    def add_params(sp):
        g = sp.add_mutually_exclusive_group()
        g.add_argument("--preset", default="paper", choices=sorted(PRESETS), help="parameter preset")
        g.add_argument("--params", metavar="FILE.toml", help="parameters from a TOML file")

    sp = sub.add_parser("validate", help="cross-validate the analytic model against MuJoCo")
    add_params(sp)
    sp.add_argument("--random", action="store_true",
                    help="spread the samples over random parameter sets (one per 50 samples)")
    sp.add_argument("--samples", type=int, default=200)
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--tol", type=float, default=1e-9, help="relative tolerance (default 1e-9)")
    sp.add_argument("--json", metavar="PATH", help="also write the report as JSON")
    sp.set_defaults(func=cmd_validate)

    sp = sub.add_parser("model", help="write the MJCF model for a preset")
    add_params(sp)
    sp.add_argument("--out", required=True, metavar="PATH")
    sp.set_defaults(func=cmd_model)

    for extra in _EXTRA_COMMANDS:
        extra(sub)
    return ap


def cmd_simulate(args) -> int:
    from ..outputs.report import format_metrics, format_objects
    from ..sim import runner
    from ..sim.scenario import load_scenario

    sc = load_scenario(args.scenario)
    if args.controller:
        sc = sc.with_controller(args.controller)
    if args.engine:
        sc = sc.with_sim(engine=args.engine)
    runner.check_scenario(sc, plant=args.plant)
    out = runner.check_out_dir(args.out)
    print(f"scara-mj simulate: {sc.name} ({sc.controller}, plant {args.plant or sc.sim.plant}) -> {out}")
    try:
        log, m = runner.run_scenario(sc, out, plant=args.plant, progress=not args.no_progress)
    except SimulationError as e:
        print(f"scara-mj simulate: run stopped: {e}; partial log written to {out}", file=sys.stderr)
        return 130 if isinstance(e, SimulationInterrupted) else 1
    print(format_metrics(m))
    print(f"loop engine: {log.meta['engine']}, real-time factor {log.meta['real_time_factor']:.1f}x")
    if m.get("objects"):
        print(format_objects(m["objects"]))
    if "verdict" in m:
        print(m["verdict"]["text"])
    print(f"wrote {out / 'log.npz'}, {out / 'log.csv'}, {out / 'metrics.json'}")
    return 0


def cmd_compare(args) -> int:
    from ..outputs.report import format_comparison
    from ..sim import runner
    from ..sim.scenario import load_scenario

    scs = [load_scenario(f) for f in args.scenario] if args.scenario else runner.paper_scenarios()
    ctrls = [c.strip() for c in args.controllers.split(",") if c.strip()]
    for sc in scs:
        for c in ctrls:
            sc.with_controller(c)
    if args.json:
        runner.check_out_dir(Path(args.json).parent)
    rows = runner.compare_controllers(scs, ctrls, progress=not args.no_progress)
    print(format_comparison(rows))
    if args.json:
        atomic_write_json(args.json, rows)
    return 0


def cmd_demo(args) -> int:
    from .demo import run_demo

    m = run_demo(out=args.out, scenario=args.scenario, controller=args.controller, video=not args.no_video,
                 size=args.size, fps=args.fps, seed=args.seed, figures=not args.no_figures,
                 progress=not args.no_progress, camera=args.camera)
    return 0 if m["all_placed_within_5mm"] else 1


def cmd_render(args) -> int:
    from ..outputs.render import VideoOptions, check_video_options, render_log
    from ..sim.log import SimLog
    from .demo import parse_size

    w, h = parse_size(args.size)
    opts = VideoOptions(width=w, height=h, fps=float(args.fps), camera=args.camera)
    check_video_options(opts)
    out = Path(args.out)
    if out.suffix not in (".mp4", ".gif"):
        raise ValueError(f"--out {args.out!r}: must end in .mp4 or .gif")
    log = SimLog.load_npz(args.log)
    info = render_log(log, out if out.suffix == ".mp4" else None, gif=out if out.suffix == ".gif" else None,
                      options=opts, progress=not args.no_progress)
    print(f"wrote {out}: {info['frames']} frames {w}x{h} at {opts.fps:g} fps")
    return 0


def _add_sim_commands(sub):
    sp = sub.add_parser("simulate", help="run a scenario TOML and write log and metrics")
    sp.add_argument("scenario", metavar="SCENARIO.toml")
    sp.add_argument("--out", required=True, metavar="DIR")
    sp.add_argument("--controller", help="override the scenario's controller (defaults for its settings)")
    sp.add_argument("--plant", choices=["mujoco", "analytic"], help="override the plant")
    sp.add_argument("--engine", choices=["auto", "python", "compiled"],
                    help="override the scenario's loop engine (default: its [sim] engine, auto)")
    sp.add_argument("--no-progress", action="store_true")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("compare", help="the paper's experiments under several controllers, one table")
    sp.add_argument("--scenario", action="append", metavar="FILE.toml",
                    help="scenario(s) to run (default: the paper's fixed point and pi/6 path)")
    sp.add_argument("--controllers", default=",".join(COMPARED_CONTROLLERS))
    sp.add_argument("--json", metavar="PATH", help="also write the rows as JSON")
    sp.add_argument("--no-progress", action="store_true")
    sp.set_defaults(func=cmd_compare)


def _add_demo_commands(sub):
    sp = sub.add_parser("demo", help="the main job: multi-object pick-and-place, video, figures, metrics")
    sp.add_argument("--out", default="renders", metavar="DIR")
    sp.add_argument("--scenario", metavar="FILE.toml", help="a pick_and_place scenario (default: built-in)")
    sp.add_argument("--controller", help="controller name (default: the scenario's, SDRE)")
    sp.add_argument("--no-video", action="store_true")
    sp.add_argument("--no-figures", action="store_true", help="skip the figures and the paper experiments")
    sp.add_argument("--size", default="640x480", help="video size WIDTHxHEIGHT (multiples of 16)")
    sp.add_argument("--fps", type=float, default=30.0)
    sp.add_argument("--camera", default="overview", choices=["overview", "top", "tracking"])
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--no-progress", action="store_true")
    sp.set_defaults(func=cmd_demo)

    sp = sub.add_parser("render", help="render a saved log (log.npz) without simulating again")
    sp.add_argument("log", metavar="LOG.npz")
    sp.add_argument("--out", required=True, metavar="VIDEO.mp4|VIDEO.gif")
    sp.add_argument("--size", default="640x480")
    sp.add_argument("--fps", type=float, default=30.0)
    sp.add_argument("--camera", default="overview", choices=["overview", "top", "tracking"])
    sp.add_argument("--no-progress", action="store_true")
    sp.set_defaults(func=cmd_render)


def cmd_derive(args) -> int:
    try:
        from ..model.derive import code_report, latex_report, require_sympy

        require_sympy()
    except ImportError as e:
        raise ValueError(str(e)) from None
    print(code_report() if args.code else latex_report())
    return 0


def cmd_errata(args) -> int:
    from .errata import errata_markdown, gravity_figure

    text = errata_markdown()
    if args.write:
        out = Path(args.write)
        gravity_figure(out.parent / "figures" / "paper_gravity.png")
        atomic_write_text(out, text)
        print(f"wrote {out} and {out.parent / 'figures' / 'paper_gravity.png'}")
    else:
        print(text, end="")
    return 0


def cmd_bench(args) -> int:
    from ..sim.runner import check_out_dir
    from .bench import format_bench, run_bench

    check_out_dir(Path(args.out).parent)
    r = run_bench(args.out, quick=args.quick)
    print(format_bench(r))
    print(f"wrote {args.out}")
    return 0


def cmd_sweep(args) -> int:
    from .sweep import load_sweep, run_sweep, write_sweep_figures

    spec = load_sweep(args.sweep)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers = {args.workers}: must be >= 1")
    summary = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                        local_cluster=args.local_cluster, progress=not args.no_progress)
    out = Path(args.out)
    write_sweep_figures(spec, out)
    print(f"sweep {summary['name']}: {summary['samples']} samples ({summary['ran_now']} run now, "
          f"{summary['resumed']} resumed), {summary['ok']} ok, {summary['failed']} failed, "
          f"success rate {100 * summary['success_rate']:.1f} %, {summary['wall_s']:.1f} s on {summary['executor']}")
    print(f"wrote {out / 'table.csv'}, {out / 'results.csv'}, {out / 'summary.json'} and the figures")
    return 0


def cmd_motors(args) -> int:
    from ..outputs.report import format_motor_table
    from ..sim.runner import check_out_dir
    from .studies import motor_study, motors_within_limits

    out = check_out_dir(args.out)
    rows = motor_study(out, progress=not args.no_progress)
    print(format_motor_table(rows))
    ok = motors_within_limits(rows)
    print(f"voltages and currents within the motors' limits: {'yes' if ok else 'NO'}")
    atomic_write_json(out / "motors.json", rows)
    print(f"wrote {out / 'motors.json'} and the figures motors_*.png/svg")
    return 0 if ok else 1


def _add_model_commands(sub):
    sp = sub.add_parser("motors", help="the pi/6 path and pick-and-place with and without DC motors")
    sp.add_argument("--out", default="renders", metavar="DIR")
    sp.add_argument("--no-progress", action="store_true")
    sp.set_defaults(func=cmd_motors)

    sp = sub.add_parser("sweep", help="run a robustness sweep (process pool or Dask)")
    sp.add_argument("sweep", metavar="SWEEP.toml")
    sp.add_argument("--out", required=True, metavar="DIR")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://host:8786")
    g.add_argument("--local-cluster", action="store_true", help="start a Dask LocalCluster for the run")
    sp.add_argument("--workers", type=int, help="processes (default: all cores)")
    sp.add_argument("--no-progress", action="store_true")
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("bench", help="benchmark the hot paths side by side (writes renders/bench.json)")
    sp.add_argument("--out", default="renders/bench.json", metavar="PATH")
    sp.add_argument("--quick", action="store_true", help="fewer samples and repeats")
    sp.set_defaults(func=cmd_bench)

    sp = sub.add_parser("derive", help="print the dynamics derived symbolically from the DH table (needs sympy)")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--latex", action="store_true", help="LaTeX (default)")
    g.add_argument("--code", action="store_true", help="Python expressions")
    sp.set_defaults(func=cmd_derive)

    sp = sub.add_parser("errata", help="the paper's errata with measured discrepancies (docs/errata.md)")
    sp.add_argument("--write", metavar="PATH", help="write the page (and its figure) instead of printing it")
    sp.set_defaults(func=cmd_errata)


_EXTRA_COMMANDS: list = [_add_sim_commands, _add_demo_commands, _add_model_commands]


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, PermissionError, RenderError) as e:
        print(f"scara-mj {args.command}: error: {e}", file=sys.stderr)
        return 2
    except SimulationInterrupted as e:
        print(f"scara-mj {args.command}: {e}; the partial log was kept", file=sys.stderr)
        return 130
    except SimulationError as e:
        print(f"scara-mj {args.command}: run stopped: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"scara-mj {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
