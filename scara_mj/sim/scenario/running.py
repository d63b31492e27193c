"""Running a scenario: its simulation built (:mod:`scara_mj.sim.scenario.build`), run, the
world's results added to the log, and (with an output folder) the log and metrics written
(:mod:`scara_mj.sim.scenario.run_files`). ``world=``: the one world of a run, built by
:func:`~scara_mj.sim.scenario.build.check_scenario` and handed down to the simulation, the
metrics and the verdict."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..core import Simulation
from ..errors import SimulationError
from ..log import SimLog
from ..worlds import World
from .build import build_simulation, physics_choice, scenario_world
from .data import Scenario
from .metrics import record_limit_activity, scenario_metrics
from .run_files import RUN_FILES, output_folder, remove_previous_run, save_partial, write_run

__all__ = ["run", "finish_run", "run_scenario"]


def run(sc: Scenario, *, progress: bool = False, **options) -> SimLog:
    """Simulate scenario ``sc`` (options as
    :func:`~scara_mj.sim.scenario.build.build_simulation`; ``world=``: the scenario's world
    when the caller has it, :func:`~scara_mj.sim.scenario.build.check_scenario`'s) and return
    the log. The world's results go into ``log.meta`` (pick-and-place: ``meta["objects"]``,
    per object); with drives, the log's ``motor_plant`` (in memory only) holds the motor
    history."""
    if "plant" in options:  # the deprecated spelling, said as the caller wrote it
        options["physics"] = physics_choice(options.get("physics"), options.pop("plant"), "run")
    sim, world = build_simulation(sc, **options)
    try:
        log = sim.run(progress=progress)
    except SimulationError as e:
        finish_run(sim, world, e)
        raise
    finish_run(sim, world, log)
    if options.get("drives") is not None:
        log.motor_plant = sim.plant
    return log


def finish_run(sim: Simulation, world: World, outcome) -> None:
    """What :func:`run` adds to a run's log (``outcome``: the log, or the SimulationError
    with its partial log): the world's results, and for a limit-timed plan the limit
    activity. For runs made by :func:`~scara_mj.sim.scenario.build.build_simulation` and
    run elsewhere (a batch)."""
    if isinstance(outcome, SimulationError):
        if outcome.log is not None:
            outcome.log.meta.update(world.results(sim.plant, outcome.log.events))
        return
    outcome.meta.update(world.results(sim.plant, outcome.events))
    record_limit_activity(outcome, sim.trajectory)


def run_scenario(
    sc: Scenario,
    out: Path | None = None,
    *,
    physics: str | None = None,
    progress: bool = False,
    also_removes: Sequence[str] = (),
    world: World | None = None,
    plant: str | None = None,
) -> tuple[SimLog, dict]:
    """Run and (if ``out``) write; a failed run still writes the partial log, then raises.
    The metrics carry the scenario's name, its objects (pick-and-place) and the paper's
    verdict where one applies (``metrics["verdict"]``).

    Before the run, the files an earlier run wrote into ``out``
    (:data:`~scara_mj.sim.scenario.run_files.RUN_FILES`, and the names ``also_removes``: a
    command's other outputs, a video) are removed
    (:func:`~scara_mj.sim.scenario.run_files.remove_previous_run`): after it, the folder
    holds this run's outputs only, or none when it stopped before its first step.

    ``world``: the scenario's world when the caller has it
    (:func:`~scara_mj.sim.scenario.build.check_scenario`'s); the run, its metrics and its
    verdict all use the one world (built here when not given).
    ``physics``: "mujoco" or "analytic" instead of ``[sim] physics`` (``plant``: its
    deprecated spelling, until the next release)."""
    physics = physics_choice(physics, plant, "run_scenario")
    if world is None:
        world = scenario_world(sc)
    if out is None:
        log = run(sc, physics=physics, progress=progress, world=world)
        return log, scenario_metrics(sc, log, world=world)
    with output_folder(out) as out:
        remove_previous_run(out, (*RUN_FILES, *also_removes))
        try:
            log = run(sc, physics=physics, progress=progress, world=world)
        except SimulationError as e:
            save_partial(e, sc, out)
            raise
        metrics = scenario_metrics(sc, log, world=world)
        write_run(log, metrics, out)
    return log, metrics
