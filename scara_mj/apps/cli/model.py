"""The commands of the model: ``validate``, ``model`` (``--from``: the import), ``derive``,
``errata``, ``list`` (each parser beside its handler).

The analytic model against MuJoCo, the model files written (or a robot's file imported), the
dynamics derived symbolically, the paper's errata measured, and what there is to run: the
shipped scenarios, controllers, presets and sweeps.
"""

from __future__ import annotations

from pathlib import Path

from ...atomic import atomic_write_json, atomic_write_text
from ...control.controllers.registry import available_controllers
from ...model.params import PRESETS, preset
from ...scenarios import SCENARIO_DIR, shipped_scenarios, shipped_sweeps
from .common import add_params, params_from_args, writable_file


def add_commands(sub) -> None:
    """Register ``validate``, ``model``, ``derive``, ``errata`` and ``list``, in this order (the order
    ``scara-mj --help`` lists them in).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``scara-mj`` parser's subcommands: each parser added there has its handler,
        defined beside it below, as ``func``.
    """
    _add_validate(sub)
    _add_model(sub)
    _add_derive(sub)
    _add_errata(sub)
    _add_list(sub)


def _add_validate(sub) -> None:
    """The ``validate`` command."""
    sp = sub.add_parser(
        "validate",
        help="cross-validate the analytic model against MuJoCo",
        description="M, bias, passive, inverse and forward dynamics, FK, Jacobian and energies "
        "of the analytic model against MuJoCo at random states; exit 1 on FAIL.",
    )
    add_params(sp)
    sp.add_argument(
        "--random", action="store_true", help="spread the samples over random parameter sets (one per 50 samples)"
    )
    sp.add_argument("--samples", type=int, default=200, help="random states to compare (default 200)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the random states and parameter sets (default 0)")
    sp.add_argument("--tol", type=float, default=1e-9, help="relative tolerance of PASS, finite and > 0 (default 1e-9)")
    sp.add_argument("--json", metavar="PATH", help="also write the report as JSON")
    sp.set_defaults(func=_cmd_validate)


def _cmd_validate(args) -> int:
    from ...model.validate import check_tolerance, cross_validate, random_sets_for

    if args.samples < 1:
        raise ValueError(f"--samples = {args.samples}: must be >= 1")
    check_tolerance(args.tol, "--tol")
    json_path = writable_file(args.json, "--json", [args.params]) if args.json is not None else None
    if args.random:
        sets = random_sets_for(args.samples)
        rep = cross_validate(samples=args.samples, seed=args.seed, random_sets=sets, tol=args.tol)
        label = f"{sets} random parameter sets (random gravity and payload)"
    else:
        p = params_from_args(args)
        rep = cross_validate(p, samples=args.samples, seed=args.seed, tol=args.tol)
        label = f"preset {p.name}" if not args.params else f"parameters {args.params}"
    print(f"scara-mj validate: analytic model vs MuJoCo, {label}, seed {args.seed}")
    print(rep.table())
    if json_path:
        atomic_write_json(json_path, rep.to_dict())
    return 0 if rep.ok else 1


def _add_model(sub) -> None:
    """The ``model`` command."""
    sp = sub.add_parser(
        "model",
        help="write the MJCF (or URDF) model for a preset or parameter file, or import a robot's URDF/MJCF",
        description="Write the MJCF (default) or URDF of a preset or parameter file; or, with --from, "
        "import a hinge-hinge-slide robot's URDF or MJCF into a parameter file (with a [source] table "
        "mapping its joints to the file's).",
    )
    g = add_params(sp)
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


def _cmd_model(args) -> int:
    from ...model.mjcf import write_model
    from ...model.urdf import write_urdf

    if args.from_robot:
        return _cmd_import(args)
    if args.mass or args.lock_at is not None or args.no_snap:
        raise ValueError("--mass, --lock-at, --no-snap: only with --from ROBOT")
    p = params_from_args(args)
    out = writable_file(args.out, "--out", [args.params])
    path = write_urdf(p, out) if args.format == "urdf" else write_model(p, out)
    print(f"wrote {path} ({args.format.upper()}, preset {p.name})")
    if args.format == "urdf" and (any(p.stiffness) or any(p.armature)):
        print("  URDF has no joint springs and no armature: left out (the file says so in a comment)")
    return 0


def _cmd_import(args) -> int:
    from ...model.importer import RobotImportError, import_robot
    from ...model.params import params_toml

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
    out = writable_file(args.out, "--out", [args.from_robot])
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


def _add_derive(sub) -> None:
    """The ``derive`` command."""
    sp = sub.add_parser("derive", help="print the dynamics derived symbolically from the DH table (needs sympy)")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--latex", action="store_true", help="LaTeX (default)")
    g.add_argument("--code", action="store_true", help="Python expressions")
    sp.set_defaults(func=_cmd_derive)


def _cmd_derive(args) -> int:
    try:
        from ...model.derive import code_report, latex_report, require_sympy

        require_sympy()
    except ImportError as e:
        raise ValueError(str(e)) from None
    print(code_report() if args.code else latex_report())
    return 0


def _add_errata(sub) -> None:
    """The ``errata`` command."""
    sp = sub.add_parser("errata", help="the paper's errata with measured discrepancies (docs/errata.md)")
    sp.add_argument("--write", metavar="PATH", help="write the page (and its figure) instead of printing it")
    sp.set_defaults(func=_cmd_errata)


def _cmd_errata(args) -> int:
    from ...studies.errata import errata_markdown, gravity_figure

    out = writable_file(args.write, "--write") if args.write is not None else None
    fig = None
    if out:
        fig = out.parent / "figures" / "paper_gravity.png"
        for f in (fig, fig.with_suffix(".svg")):  # before the measurements, which take a while
            writable_file(f, "--write", label="--write's figure")
    text = errata_markdown()
    if out and fig:
        gravity_figure(fig)
        atomic_write_text(out, text)
        print(f"wrote {out} and {fig}")
    else:
        print(text, end="")
    return 0


def _add_list(sub) -> None:
    """The ``list`` command."""
    sp = sub.add_parser("list", help="the shipped scenarios, the controllers (entry points included), the presets")
    sp.set_defaults(func=_cmd_list)


def _cmd_list(args) -> int:
    import shutil

    from ...outputs.report import describe_params, format_table
    from ...sim.scenario import load_scenario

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
