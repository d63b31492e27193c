"""The ``scara-mj`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .params import PRESETS, load_params, preset


def _params_from_args(args):
    if getattr(args, "params", None):
        return load_params(args.params)
    return preset(args.preset)


def _atomic_write_text(path: Path, text: str) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def cmd_validate(args) -> int:
    from .validate import cross_validate

    if args.samples < 1:
        raise ValueError(f"--samples = {args.samples}: must be >= 1")
    if args.random:
        sets = max(1, -(-args.samples // 50))
        rep = cross_validate(samples=args.samples, seed=args.seed, random_sets=sets, tol=args.tol)
        label = f"{sets} random parameter sets (random gravity and payload)"
    else:
        p = _params_from_args(args)
        rep = cross_validate(p, samples=args.samples, seed=args.seed, tol=args.tol)
        label = f"preset {p.name}" if not args.params else f"parameters {args.params}"
    print(f"scara-mj validate: analytic model vs MuJoCo, {label}, seed {args.seed}")
    print(rep.table())
    if args.json:
        _atomic_write_text(Path(args.json), json.dumps(rep.to_dict(), indent=2))
    return 0 if rep.ok else 1


def cmd_model(args) -> int:
    from .mjcf import write_model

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


_EXTRA_COMMANDS: list = []


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, PermissionError) as e:
        print(f"scara-mj {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"scara-mj {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
