"""The ``scara-mj`` command line: it parses, calls the library and prints.

Each group of commands is a module, its parsers beside their handlers:

- :mod:`.simulate`: ``demo``, ``render``, ``simulate``, ``view``, ``check-plugin``, ``compare``
- :mod:`.study`: ``sweep``, ``motors``, ``bench``
- :mod:`.model`: ``validate``, ``model`` (and its import, ``--from``), ``derive``, ``errata``, ``list``
- :mod:`.robot`: ``identify``, ``cycle``
- :mod:`.common`: the options and output checks several commands share

Here: :func:`build_parser`, which assembles them, and :func:`main`, which runs one command
and turns its errors into one line and an exit code.

Nothing that loads MuJoCo is imported before :func:`main` has checked that MuJoCo can start
(a missing GL library is one line naming it, not a traceback).

.. the API reference's page of a package lists its modules only: these two are the package's own

.. autofunction:: scara_mj.apps.cli.main
.. autofunction:: scara_mj.apps.cli.build_parser
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import traceback

from ..._deprecation import renamed_said_by
from ..._numba import announce_compiling
from ..._version import __version__
from ...outputs.render import RenderError, diagnose_gl, gl_backend_problem
from . import model, robot, simulate, study
from .common import command_outputs
from .simulate import serve_until_interrupted

__all__ = ["build_parser", "main", "serve_until_interrupted"]

TRACEBACK_HELP = "on an error, print the full Python traceback (a plug-in's too) before the one-line message"


class _DefaultsFormatter(argparse.HelpFormatter):
    """Every option that has a default says it in its help (unless the help already does)."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        if action.option_strings and d not in (None, False, argparse.SUPPRESS) and "default" not in text.lower():
            text += f" (default {d})"
        return text


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``scara-mj`` and its commands (the CLI reference is generated from it).

    Returns
    -------
    argparse.ArgumentParser
        The parser: ``--version``, ``--traceback`` (also after a command) and one subparser a
        command, each carrying its handler as ``func`` (the group modules add them).
    """
    ap = argparse.ArgumentParser(
        prog="scara-mj",
        description="A 3-DOF SCARA (hinge, hinge, slide) simulator on "
        "MuJoCo: pick-and-place, SDRE/LQR/computed-torque/PD control, validated model.",
    )
    ap.add_argument("--version", action="version", version=f"scara-mj {__version__}")
    ap.add_argument("--traceback", action="store_true", help=TRACEBACK_HELP)
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in (simulate, study, model, robot):  # the order --help lists the commands in
        group.add_commands(sub)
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
    """Run ``scara-mj`` with ``argv``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program's name (default: the process's).

    Returns
    -------
    int
        The exit code: 0 ok, 1 a run failed its check or stopped, 2 bad input (one line on
        stderr), 130 interrupted, 141 the reader of the output went away.
    """
    ap = build_parser()
    args = ap.parse_args(argv)
    rendering = _needs_rendering(args)
    why = _mujoco_starts(rendering)
    if why is not None:
        what = "headless rendering cannot start" if rendering else "MuJoCo cannot start"
        print(f"scara-mj {args.command}: error: {what}: {why}", file=sys.stderr)
        return 2
    from ...plugins import raised_at
    from ...sim.errors import SimulationError, SimulationInterrupted
    from ...sim.mujoco_timer import timers_off

    # MuJoCo's per-step timers (a clock read about thirty times a step, a share of the step
    # worth having back: docs/guide/speed.md) are off for the commands: the process is the
    # command's own. Not for bench, whose floors are MuJoCo's as shipped (it measures the
    # difference apart).
    timers = contextlib.nullcontext() if args.command == "bench" else timers_off()
    # a spelling of an earlier version (a scenario key, an option): one line, not a warning's two
    said = renamed_said_by(lambda text: print(f"scara-mj {args.command}: warning: {text}", file=sys.stderr))
    try:
        with announce_compiling(), timers, command_outputs(), said:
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
