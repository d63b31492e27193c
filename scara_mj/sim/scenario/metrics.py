"""What a scenario's run measured and how it is judged: the metrics a run writes
(:func:`scenario_metrics`: :func:`~scara_mj.sim.log.compute_metrics`, the world's own fields,
the plan's use of its limits) and the verdict (:func:`scenario_verdict`).

Verdicts: a run is judged by its world (:meth:`~scara_mj.sim.worlds.base.World.verdict`; the
bare arm asks its trajectory type: the paper's rules for a fixed point and a path), so the
command line and the Python API judge a run the same way.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np

from ...control.time_optimal import ACTIVE_TOL, LIMIT_NAMES
from ..log import SimLog, compute_metrics
from ..worlds import World
from .build import scenario_world
from .data import Scenario

__all__ = ["scenario_metrics", "scenario_verdict", "plan_limit_metrics", "record_limit_activity"]


def scenario_metrics(sc: Scenario, log: SimLog, *, world: World | None = None) -> dict:
    """:func:`~scara_mj.sim.log.compute_metrics` plus the scenario's name, its objects (pick-and-place) and
    its world's verdict where one applies. ``world``: the scenario's world when the caller
    has it (the one the run used), else it is built."""
    metrics = compute_metrics(log, sc.plant_params or sc.params)
    metrics["scenario"] = sc.name
    if world is None:
        world = scenario_world(sc)
    metrics.update(world.metrics(log))
    if "active_limit" in log.diagnostics:
        metrics["plan_limits"] = plan_limit_metrics(log)
    verdict = world.verdict(metrics)
    if verdict is not None:
        metrics["verdict"] = verdict
    return metrics


def plan_limit_metrics(log: SimLog) -> dict:
    """How the limit-timed plan used its limits: the share of the moving time (the steps
    inside a limit-timed segment) with a planned limit active (within ``ACTIVE_TOL``), the
    share per limit, and the plan's peak ratio to its planned limits."""
    code, ratio = log.diagnostics["active_limit"], log.diagnostics["limit_ratio"]
    moving = code > 0
    n = max(int(moving.sum()), 1)
    active = moving & (ratio >= 1.0 - ACTIVE_TOL)
    share = {name: float(np.sum(active & (code == k + 1)) / n) for k, name in enumerate(LIMIT_NAMES)}
    return {
        "active_fraction": float(active.sum() / n),
        "active_share": {k: v for k, v in share.items() if v > 0},
        "peak_plan_ratio": float(ratio.max()) if len(ratio) else 0.0,
        "active_tol": ACTIVE_TOL,
    }


def scenario_verdict(sc: Scenario, metrics: dict, *, world: World | None = None) -> dict | None:
    """The scenario's acceptance check applied to a run's metrics, or None: its world's
    verdict (the bare arm: the paper's rule for its trajectory type: a fixed point
    (``hold``) settles within ``PAPER_FIXED_POINT_TOL`` with no force limit hit, a path
    (``quintic``) keeps the max hinge tracking error below ``PAPER_PATH_TOL``; pick-and-place:
    every object placed). Returns {"passed", "text"}. ``world``: the scenario's world when
    the caller has it (:func:`~scara_mj.sim.scenario.build.check_scenario`'s), else it is built.
    A ``metrics`` that is not a mapping raises TypeError (e.g. a log given in its place)."""
    if not isinstance(metrics, Mapping):
        raise TypeError(f"metrics: the run's metrics (a dict: scenario_metrics(sc, log)), got {type(metrics).__name__}")
    return (scenario_world(sc) if world is None else world).verdict(metrics)


_WARNED: set[str] = set()


def paper_verdict(sc: Scenario, metrics: dict) -> dict | None:
    """Deprecated alias of :func:`scenario_verdict` (any world's verdict, not only the
    paper's); warns once, removed in the release after next."""
    if "paper_verdict" not in _WARNED:
        _WARNED.add("paper_verdict")
        warnings.warn(
            "scara_mj.sim.runner.paper_verdict is deprecated: use scenario_verdict (same arguments)",
            DeprecationWarning,
            stacklevel=2,
        )
    return scenario_verdict(sc, metrics)


def record_limit_activity(log: SimLog, trajectory) -> None:
    """For a plan with limit-timed segments (time-optimal or limit-scaled quintic): which
    planned limit is nearest to active at each logged step, as diagnostics ``active_limit``
    (0: none, k: ``LIMIT_NAMES[k - 1]``) and ``limit_ratio`` (the plan's own ratio to it), and
    ``meta["limit_names"]``."""
    act = trajectory.limit_activity(log.t)
    if act is None:
        return
    log.diagnostics["active_limit"], log.diagnostics["limit_ratio"] = act
    log.meta["limit_names"] = list(LIMIT_NAMES)
