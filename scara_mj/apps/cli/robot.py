"""The commands of a robot in service: ``identify``, ``cycle`` (each parser beside its handler).

A model identified from a log of the robot's motion (a parameter file the other commands
take), and the industrial standard cycle: cycle times per payload, tracking, repeatability.
"""

from __future__ import annotations

from ...atomic import check_output_folder
from .common import NO_PROGRESS, command_inputs, writable_file


def add_commands(sub) -> None:
    """Register ``identify`` and ``cycle``, in this order (the order ``scara-mj --help`` lists them in).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``scara-mj`` parser's subcommands: each parser added there has its handler,
        defined beside it below, as ``func``.
    """
    _add_identify(sub)
    _add_cycle(sub)


def _add_identify(sub) -> None:
    """The ``identify`` command."""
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


def _cmd_identify(args) -> int:
    from ...model.identify import OptionError
    from ...outputs.report import format_identification as format_report
    from ...studies.identification import identify_log

    inputs = [args.log, args.check, args.prior]  # a preset's name is no file: skipped
    out = writable_file(args.out, "--out", inputs)
    report = writable_file(args.report, "--report", inputs) if args.report is not None else None
    if args.figure == "":
        raise ValueError("--figure: empty path")
    if args.figure and not args.check:
        raise ValueError("--figure: needs --check LOG (the figure shows the check)")
    if args.figure is not None:
        for ext in ("png", "svg"):  # its folder too, before the work
            writable_file(f"{args.figure}.{ext}", "--figure", inputs)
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


def _add_cycle(sub) -> None:
    """The ``cycle`` command."""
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


def _cmd_cycle(args) -> int:
    from ...studies.cycle import standard_cycle

    payloads = _numbers(args.payloads, "--payloads")
    vlim = _numbers(args.velocity_limits, "--velocity-limits", 3)
    check_output_folder(args.out, ["cycle.json"], inputs=command_inputs())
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


def _numbers(text: str, name: str, n: int | None = None) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{name} = {text!r}: expected comma-separated numbers") from None
    if n is not None and len(vals) != n:
        raise ValueError(f"{name} = {text!r}: expected {n} comma-separated numbers (theta1, theta2, d3)")
    return vals
