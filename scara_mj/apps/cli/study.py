"""The commands of many runs: ``sweep``, ``motors``, ``bench`` (each parser beside its handler).

A robustness sweep over sampled parameters, the study of the runs with and without DC
motors, the benchmark of the hot paths.
"""

from __future__ import annotations

import sys

from ...atomic import atomic_write_json, check_output_folder
from ...scenarios import resolve_sweep, shipped_sweeps
from .common import NO_PROGRESS, command_inputs, writable_file


def add_commands(sub) -> None:
    """Register ``sweep``, ``motors`` and ``bench``, in this order (the order ``scara-mj --help`` lists them in).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``scara-mj`` parser's subcommands: each parser added there has its handler,
        defined beside it below, as ``func``.
    """
    _add_sweep(sub)
    _add_motors(sub)
    _add_bench(sub)


def _add_sweep(sub) -> None:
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


def _cmd_sweep(args) -> int:
    from ...sim.scenario import output_folder
    from ...studies.sweep import load_sweep, run_sweep, write_sweep_figures

    if not str(args.sweep).strip():  # Path("") is ".", which would read as "a folder"
        raise ValueError(f"SWEEP: empty; give a sweep file or a shipped sweep's name ({', '.join(shipped_sweeps())})")
    sweep_file = resolve_sweep(args.sweep)
    spec = load_sweep(sweep_file)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers = {args.workers}: must be >= 1")
    figures = [f"sweep_{p}.{ext}" for p in (*spec.parameters, "success") for ext in ("png", "svg")]
    written = ["results.csv", "table.csv", "summary.json", "sweep.json", *figures]
    check_output_folder(args.out, written, inputs=command_inputs(sweep_file, spec.scenario))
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


def _add_motors(sub) -> None:
    """The ``motors`` command."""
    sp = sub.add_parser("motors", help="the pi/6 path and pick-and-place with and without DC motors")
    sp.add_argument("--out", default="renders", metavar="DIR", help="folder for motors.json and the figures")
    sp.add_argument("--no-progress", action="store_true", help=NO_PROGRESS)
    sp.set_defaults(func=_cmd_motors)


def _cmd_motors(args) -> int:
    from ...outputs.report import format_motor_table
    from ...sim.scenario import output_folder
    from ...studies.motors import motor_study, motors_within_limits

    check_output_folder(args.out, ["motors.json"], inputs=command_inputs())
    with output_folder(args.out) as out:
        rows = motor_study(out, progress=not args.no_progress)
        print(format_motor_table(rows))
        ok = motors_within_limits(rows)
        print(f"voltages and currents within the motors' limits: {'yes' if ok else 'NO'}")
        atomic_write_json(out / "motors.json", rows)
    print(f"wrote {out / 'motors.json'} and the figures motors_*.png/svg")
    return 0 if ok else 1


def _add_bench(sub) -> None:
    """The ``bench`` command."""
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


def _cmd_bench(args) -> int:
    from ...outputs.report import format_bench
    from ...studies.bench import run_bench

    out = writable_file(args.out, "--out")
    parts = None
    if args.parts is not None:
        parts = [p.strip() for p in args.parts.split(",")]
        if parts == [""]:
            parts = []  # (run_bench: none named)
        elif not all(parts):
            raise ValueError(f"--parts {args.parts!r}: an empty name between commas; e.g. --parts sweep,memory")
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
