"""Checking a plug-in's compiled law against its Python ``__call__``: both engines, step by step.

A :class:`~scara_mj.control.plugin_law.PluginLaw` kernel is a second copy of the controller's
law, and numba does not check array bounds: a kernel that reads ``params[3]`` of a 3-entry
array reads whatever memory follows it and runs, silently, away from ``__call__``.
:func:`check_plugin` runs a scenario's first steps with each engine and compares the command
and the state at every step; before that, it runs a bounds-checked copy of the kernel (numba's
``boundscheck=True``, compiled for the check only) on the Python run's states, so a read past
an array is named as such.
"""

from __future__ import annotations

import copy
import inspect
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._numba import compiling_unannounced
from ..control.plugin_law import PLUGIN_SIGNATURE, PluginLaw
from ..model.params import JOINT_NAMES
from ..plugins import CHECK_STEPS, CHECK_TOL, plugin_home, raised_at
from ..scenarios import resolve_scenario
from .errors import SimulationError
from .scenario.build import build_simulation, scenario_controller
from .scenario.data import Scenario
from .scenario.load import load_scenario
from .stepping import describe_exception

__all__ = ["check_plugin", "PluginCheck", "PluginMismatch", "DEFAULT_STEPS", "DEFAULT_TOL"]

#: Steps :func:`check_plugin` runs unless told otherwise, and its tolerance (declared in
#: :mod:`scara_mj.plugins`, which the command line reads without importing MuJoCo).
DEFAULT_STEPS = CHECK_STEPS
DEFAULT_TOL = CHECK_TOL
_Q_UNITS = ("rad", "rad", "m")


@dataclass
class PluginCheck:
    """What :func:`check_plugin` compared (the two engines agreed within ``tol``).

    controller, scenario : the names checked
    steps : control steps compared; dt : the control period, s
    tol : the tolerance (relative to ``max(1, |value|)``)
    max_q : the largest ``|q difference|`` over the steps, rad or m
    max_command : the largest ``|command difference|``, N m or N
    max_diagnostic : the largest ``|difference|`` of a diagnostic (0 without diagnostics)
    diagnostics : the diagnostics compared
    bounds_checked : whether a bounds-checked copy of the kernel ran (a PluginLaw)
    """

    controller: str
    scenario: str
    steps: int
    dt: float
    tol: float
    max_q: float
    max_command: float
    max_diagnostic: float
    diagnostics: tuple
    bounds_checked: bool

    def __str__(self) -> str:
        bounds = "; no read past an array (bounds-checked kernel)" if self.bounds_checked else ""
        diag = f", diagnostics {', '.join(self.diagnostics)} <= {self.max_diagnostic:.1e}" if self.diagnostics else ""
        return (
            f"controller {self.controller!r} on {self.scenario}: the Python and the compiled engine agree over "
            f"{self.steps} steps ({self.steps * self.dt:g} s): |q| <= {self.max_q:.1e} rad/m, command "
            f"<= {self.max_command:.1e} N m/N{diag} (tolerance {self.tol:g}){bounds}"
        )


class PluginMismatch(ValueError):
    """The two engines (or the bounds-checked kernel) disagree; the message names the first
    step and what differs there. ``step`` (int) and ``t`` (s): where; ``report``: the
    :class:`PluginCheck` of the steps before it, or None."""

    def __init__(self, msg: str, step: int, t: float, report: PluginCheck | None = None):
        super().__init__(msg)
        self.step, self.t, self.report = step, t, report


def _controllers(controller, sc: Scenario):
    """A factory of fresh controllers (one per engine) from what ``check_plugin`` was given."""
    if controller is None:
        return lambda: scenario_controller(sc)
    if isinstance(controller, str):
        sc2 = sc.with_controller(controller)
        return lambda: scenario_controller(sc2)
    if inspect.isclass(controller):
        return controller
    return lambda: copy.deepcopy(controller)


def _first_bad(a: np.ndarray, b: np.ndarray, tol: float) -> tuple[int, int] | None:
    """(step, column) of the first entry where ``a`` and ``b`` differ beyond ``tol``."""
    bad = ~(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(a)))  # NaN counts as different
    if not bad.any():
        return None
    k, i = np.argwhere(bad.reshape(len(a), -1))[0]
    return int(k), int(i)


def _bounds_checking(law: PluginLaw):
    """The law's kernel compiled with bounds checks (a read or a write past an array raises)."""
    import numba

    # not cached: numba keys its cache by the function's code and signature, not by options, so
    # a cached bounds-checked copy would share the kernel's own cache entry
    with compiling_unannounced():
        return numba.njit(PLUGIN_SIGNATURE, boundscheck=True)(law.kernel.py_func)


def _bounds_checked(kernel, law: PluginLaw, log, dt: float, label: str, n: int, reads_only: bool = False) -> None:
    """``kernel`` (:func:`_bounds_checking`'s) on the first ``n`` of the Python run's states and
    references (on copies of the law's arrays): a read or a write past an array raises there.
    ``reads_only``: only that is said (another exception is left to the runs' comparison)."""
    constants, params, state = law.constants.copy(), law.params.copy(), law.state.copy()
    u = np.zeros(3)
    q, qd = np.ascontiguousarray(log.q), np.ascontiguousarray(log.qd)
    rq, rqd, rqdd = (np.ascontiguousarray(x) for x in (log.q_ref, log.qd_ref, log.qdd_ref))
    for k in range(n):
        try:
            kernel(k * dt, dt, q[k], qd[k], rq[k], rqd[k], rqdd[k], constants, params, state, u)
        except IndexError:
            raise PluginMismatch(
                f"check_plugin: {label}: its kernel indexes past the end of an array at step {k} "
                f"(t = {k * dt:.4f} s): params has {len(params)} entries, state {len(state)}, constants "
                f"{len(constants)}, q, qd, rq, rqd, rqdd and u 3 each (the compiled engine does not check "
                "bounds: it reads whatever memory follows)",
                k,
                k * dt,
            ) from None
        except Exception as e:  # noqa: BLE001 - the plug-in's kernel: one line, with its file and line
            if reads_only:
                return
            raise PluginMismatch(
                f"check_plugin: {label}: its kernel raised at step {k} (t = {k * dt:.4f} s): "
                f"{describe_exception(e)}{raised_at(e, [plugin_home(law.kernel.py_func)])}",
                k,
                k * dt,
            ) from e


def check_plugin(
    controller=None,
    scenario="paper_path",
    *,
    steps: int = DEFAULT_STEPS,
    tol: float = DEFAULT_TOL,
) -> PluginCheck:
    """Run a scenario's first ``steps`` control steps with the Python and the compiled engine
    and compare them step by step: the controller's ``__call__`` against its compiled law.

    Parameters
    ----------
    controller : Controller, class, str or None
        The controller to check: an instance (deep-copied for each engine), a class
        (instantiated without arguments for each), a name or ``module:Class`` (with default
        settings), or None: the scenario's own (with its settings).
    scenario : Scenario, str or path
        A scenario, a scenario file or the name of a shipped one (default ``paper_path``, a
        moving reference: q, qd and qdd all change).
    steps : int
        Control steps to compare, >= 1 (default 500: 0.5 s at 1 kHz).
    tol : float
        Tolerance: each number compared (the command, N m or N; q, rad or m; each diagnostic)
        must satisfy ``|python - compiled| <= tol * max(1, |python|)``. Default 1e-9.

    Returns
    -------
    PluginCheck
        The largest differences seen (``str()`` of it: one line).

    Raises
    ------
    PluginMismatch
        (a ValueError) naming the first step, the quantity and joint, and both values where
        the engines differ; or the step where the bounds-checked kernel read past an array or
        raised.
    ValueError
        Bad arguments; a controller the compiled engine cannot run (the reasons named); a
        plug-in whose ``diagnostics()`` names differ from its ``PluginLaw.diag_names``.
    ControllerError
        The controller failed in the Python run (the reference itself).
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"check_plugin: steps = {steps!r}: an integer >= 1")
    if not isinstance(tol, (int, float)) or isinstance(tol, bool) or not (math.isfinite(tol) and tol >= 0):
        raise ValueError(f"check_plugin: tol = {tol!r}: a number >= 0")
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(resolve_scenario(scenario))
    make = _controllers(controller, sc)
    dt = 1.0 / sc.sim.control_rate
    duration = int(steps) * dt
    sims = {e: build_simulation(sc, controller=make(), engine=e, duration=duration)[0] for e in ("python", "compiled")}
    sims["python"].reset()
    label = sims["python"].info["controller"]
    ctrl = sims["python"].controller
    law = ctrl.compiled_law() if ctrl is not None else None
    if isinstance(law, PluginLaw):  # its arrays as the run starts, for the bounds check
        law = PluginLaw(law.kernel, law.constants.copy(), law.params.copy(), law.state.copy())
    a = sims["python"].run()
    name = sc.name if not sc.folder else str(Path(sc.source))
    where = f"controller {label!r} on {name}"
    checking = _bounds_checking(law) if isinstance(law, PluginLaw) else None  # once, for both checks
    if isinstance(law, PluginLaw):
        # before the compiled engine first calls the kernel (its reset does, on the first
        # reference): a read past an array there gives whatever memory follows, which may be
        # NaN one run and finite the next; the bounds-checked copy says what it is
        _bounds_checked(checking, law, a, dt, where, 1, reads_only=True)
    sims["compiled"].reset()  # the compiled engine refuses here, with its reasons, if it cannot run the law
    stopped = ""
    try:
        b = sims["compiled"].run()
    except SimulationError as e:  # e.g. a non-finite command: compared up to there
        b, stopped = e.log, str(e)
    n = min(len(a.t), len(b.t))
    if isinstance(law, PluginLaw):
        _bounds_checked(checking, law, a, dt, where, n)
    diags = tuple(d for d in a.diagnostics if d in b.diagnostics)
    compared: list[tuple[str, np.ndarray, np.ndarray, tuple[str, ...]]] = [
        ("command", a.tau_cmd[:n], b.tau_cmd[:n], ("N m", "N m", "N")),
        ("q", a.q[:n], b.q[:n], _Q_UNITS),
    ]
    compared += [(f"diagnostic {d!r}", a.diagnostics[d][:n, None], b.diagnostics[d][:n, None], ("",)) for d in diags]
    first = None
    for what, x, y, unit in compared:
        hit = _first_bad(x, y, tol)
        if hit is not None and (first is None or hit[0] < first[0]):
            first = (hit[0], hit[1], what, x, y, unit)
    report = PluginCheck(
        label,
        name,
        n,
        dt,
        float(tol),
        # (initial: a compiled run that stopped at step 0 has nothing to compare)
        float(np.abs(a.q[:n] - b.q[:n]).max(initial=0.0)),
        float(np.abs(a.tau_cmd[:n] - b.tau_cmd[:n]).max(initial=0.0)),
        max((float(np.abs(a.diagnostics[d][:n] - b.diagnostics[d][:n]).max(initial=0.0)) for d in diags), default=0.0),
        diags,
        isinstance(law, PluginLaw),
    )
    if first is not None:
        k, i, what, x, y, unit = first
        joint = f" of {JOINT_NAMES[i]}" if x.shape[1] == 3 else ""
        px, cy = float(x[k, i]), float(y[k, i])
        raise PluginMismatch(
            f"check_plugin: controller {label!r} on {name}: the engines differ first at step {k} "
            f"(t = {k * dt:.4f} s), {what}{joint}: Python __call__ {px:.9g}, compiled law {cy:.9g} "
            f"(difference {abs(px - cy):.3g}{' ' + unit[i] if unit[i] else ''}, tolerance {tol:g} x max(1, |value|))",
            k,
            k * dt,
            report,
        )
    if stopped or len(a.t) != len(b.t):
        raise PluginMismatch(
            f"check_plugin: controller {label!r} on {name}: the compiled run stopped at step {n} "
            f"(t = {n * dt:.4f} s), the Python run did not: {stopped or f'{len(b.t)} steps of {len(a.t)}'}",
            n,
            n * dt,
            report,
        )
    return report
