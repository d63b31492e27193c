"""Comparing controllers: every scenario under every controller, each scenario's world built
once and shared by its runs (``scara-mj compare``, the demo)."""

from __future__ import annotations

from collections.abc import Sequence

from ...control.controllers.registry import BUILTIN_NAMES
from ..log import compute_metrics
from .build import scenario_world
from .data import Scenario
from .running import run

__all__ = ["COMPARED_CONTROLLERS", "compare_controllers"]

#: The built-in controllers the paper's experiments are compared under (``scara-mj
#: compare``, the demo).
COMPARED_CONTROLLERS = BUILTIN_NAMES


def compare_controllers(
    scenarios: Sequence[Scenario],
    controllers: Sequence[str],
    progress: bool = False,
    logs: dict | None = None,
    worlds: dict | None = None,
) -> list[dict]:
    """Run every scenario under every controller (default settings) and collect metrics.
    If ``logs`` is a dict, the logs are stored in it under ``(scenario, controller)``; if
    ``worlds`` is a dict, each scenario's world (built once, shared by its runs: the world
    does not depend on the controller) under the scenario's name (for
    :func:`~scara_mj.sim.scenario.metrics.scenario_verdict`)."""
    rows = []
    for sc in scenarios:
        world = scenario_world(sc)
        if worlds is not None:
            worlds[sc.name] = world
        for name in controllers:
            s2 = sc if name == sc.controller else sc.with_controller(name)
            log = run(s2, progress=progress, world=world)
            m = compute_metrics(log, s2.params)
            rows.append({"scenario": sc.name, "controller": name, **m})
            if logs is not None:
                logs[(sc.name, name)] = log
    return rows
