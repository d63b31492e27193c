"""Running scenarios: the runner asks the scenario's world (:mod:`scara_mj.sim.worlds`) for its
scene, plan and hooks, builds plant and controller, runs the simulation core and writes the
outputs atomically. The one place that wires a scenario to :class:`~scara_mj.sim.core.Simulation`;
it knows no world by name.

Verdicts: a run is judged by its world (:meth:`World.verdict`; the bare arm asks its
trajectory type: the paper's rules for a fixed point and a path), so the command line and
the Python API judge a run the same way.
"""

from __future__ import annotations

import inspect
import os
import tempfile
import warnings
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .._deprecation import renamed
from ..atomic import LOCK_NAME, atomic_write_json, folder_lock, output_target
from ..control.controllers.registry import BUILTIN_NAMES, make_controller
from ..control.time_optimal import ACTIVE_TOL, LIMIT_NAMES
from ..control.trajectory_types import PAPER_FIXED_POINT_TOL, PAPER_PATH_TOL
from ..model.drives import Drives, with_drives
from ..model.dynamics import AnalyticModel
from ..model.params import ScaraParams
from ..scenarios import PAPER_SCENARIOS, scenario_path
from ..schema import with_source
from .core import Simulation
from .errors import SimulationError
from .log import SimLog, compute_metrics
from .plants import make_plant
from .scenario import Scenario, ScenarioError, load_scenario, scenario_controller, scenario_world
from .worlds import World

__all__ = [
    "LOCK_NAME",
    "NO_CONTROLLER",
    "check_duration",
    "output_folder",
    "save_partial",
    "scenario_metrics",
    "PAPER_SCENARIOS",
    "COMPARED_CONTROLLERS",
    "paper_scenarios",
    "build_simulation",
    "run",
    "write_run",
    "run_scenario",
    "RUN_FILES",
    "remove_previous_run",
    "compare_controllers",
    "check_out_dir",
    "check_scenario",
    "scenario_verdict",
    "paper_verdict",
    "record_limit_activity",
    "plan_limit_metrics",
    "PAPER_FIXED_POINT_TOL",
    "PAPER_PATH_TOL",
]

#: The built-in controllers the paper's experiments are compared under (``scara-mj
#: compare``, the demo).
COMPARED_CONTROLLERS = BUILTIN_NAMES


def paper_scenarios() -> list[Scenario]:
    """The paper's experiments as loaded scenarios (:data:`PAPER_SCENARIOS`)."""
    return [load_scenario(scenario_path(name)) for name in PAPER_SCENARIOS]


@contextmanager
def output_folder(out: str | Path):
    """``out`` created if needed, checked writable and locked for this run
    (:func:`~scara_mj.atomic.folder_lock`): a second run writing to the same folder at the
    same time is refused (a lock left by a run that died is taken over). On leaving, the
    lock is released, and a folder this run created and left empty (it failed before
    writing anything) is removed."""
    out = Path(out)
    created = not out.exists()
    check_out_dir(out)
    try:
        with folder_lock(out):
            yield out
    finally:
        if created and out.exists() and not any(out.iterdir()):
            out.rmdir()


def save_partial(e: SimulationError, sc: Scenario, out: Path, stem: str = "log") -> Path | None:
    """Write what a failed run had (``<stem>.npz``, ``.csv``, ``metrics.json`` with
    ``failed``) and record where on the error (``e.saved_to``); None if it had no step."""
    e.saved_to = None
    if e.log is None or not len(e.log):
        return None
    m = compute_metrics(e.log, sc.params)
    m["failed"] = str(e)
    write_run(e.log, m, out, stem=stem)
    e.saved_to = out / f"{stem}.npz"
    return e.saved_to


def check_out_dir(out: str | Path) -> Path:
    """Create ``out`` if needed and check it is writable, before any simulation runs."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(
            f"output folder {str(out)!r} is not writable: it is a file, not a folder (give a folder; "
            f"it is made if missing)"
        )
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"output folder {str(out)!r} is not writable: {str(parent)!r} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        # a new file of its own (O_EXCL): a link left at a fixed name would be written through
        fd, probe = tempfile.mkstemp(prefix=".scara_mj_write_test.", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise ValueError(f"output folder {str(out)!r} is not writable: {e.strerror or e}") from None
    return out


def check_scenario(
    sc: Scenario, physics: str | None = None, *, world: World | None = None, plant: str | None = None
) -> World:
    """Everything that can be refused before a run (the world and its plan, the physics
    choice, the duration), as a :class:`~scara_mj.sim.scenario.ScenarioError` naming the
    scenario.

    Parameters
    ----------
    sc : Scenario
        The scenario to check.
    physics : str or None
        "mujoco" or "analytic" instead of its ``[sim] physics``.
    world : World or None
        The scenario's world when the caller has built it (else it is built here).
    plant : str or None
        Deprecated spelling of ``physics`` (until the next release).

    Returns
    -------
    World
        The scenario's world, checked: hand it to :func:`run`, :func:`run_scenario`,
        :func:`scenario_metrics` and :func:`scenario_verdict` (``world=``), which then
        do not build it again.
    """
    physics = _physics_choice(physics, plant, "check_scenario")
    try:
        if world is None:
            world = scenario_world(sc)
        _check_physics(world, physics or sc.sim.physics)
        check_duration(sc, world.plan())
        return world
    except ScenarioError:
        raise
    except ValueError as e:
        raise ScenarioError(with_source(sc.source, e)) from None


def _check_physics(world: World, physics: str) -> None:
    if world.needs_scene and physics == "analytic":
        raise ValueError(
            f"physics 'analytic': the {world.name} world needs MuJoCo (its scene: contacts, sites, the grasp)"
        )


def _physics_choice(physics: str | None, plant: str | None, where: str) -> str | None:
    """``physics``, or the deprecated ``plant=`` of ``where`` (said); both at once are refused."""
    if plant is None:
        return physics
    if physics is not None:
        raise ValueError(f"{where}: physics= and plant= both given: give physics= only")
    renamed(f"{where}(plant=...)", f"{where}(physics=...)", "the same values; plant_params is the simulated robot")
    return plant


#: ``build_simulation(controller=NO_CONTROLLER)``: no controller at all (None means the scenario's).
NO_CONTROLLER = object()


def check_duration(
    sc: Scenario,
    plan,
    duration: float | None = None,
    key: str = "[sim] duration",
    default: str = "the plan's end + 0.5 s",
) -> None:
    """Refuse a duration shorter than the scenario's plan: the run would stop mid-move and
    its final error be measured against a reference that is still moving.

    Parameters
    ----------
    sc : Scenario
        The scenario; its ``[sim] duration`` is checked unless ``duration`` is given.
    plan : Trajectory
        The scenario's plan (its ``duration``, s, is the plan's end).
    duration : float or None
        s; a duration that overrides the scenario's (a sweep's), checked instead.
    key : str
        The name of the setting the message gives (``"[sim] duration"``, a sweep's ``"duration"``).
    default : str
        What leaving that setting out gives, for the message.

    Raises
    ------
    ValueError
        The duration ends before the plan does.
    """
    d, end = sc.sim.duration if duration is None else duration, float(plan.duration)
    if d is not None and d < end - 1e-9:
        kind = sc.trajectory["type"] if sc.trajectory is not None else sc.world_type
        raise ValueError(
            f"{key} = {d:g} s is shorter than the {kind} plan ({end:.4g} s): "
            f"the run would stop mid-move; give at least {end:.4g} s, or leave duration out ({default})"
        )


def build_simulation(
    sc: Scenario,
    *,
    controller=None,
    physics: str | None = None,
    plant_params: ScaraParams | None = None,
    drives: Drives | None = None,
    world: World | None = None,
    reference=None,
    reuse_plant=None,
    plant: str | None = None,
    **overrides,
) -> tuple[Simulation, World]:
    """The :class:`Simulation` of scenario ``sc`` and its :class:`~scara_mj.sim.worlds.World`.

    ``controller``: an object (or a class) instead of the scenario's, or :data:`NO_CONTROLLER`
    for none (every step's force then comes from ``Simulation.step(force=...)``); ``physics``:
    "mujoco" or "analytic" instead of ``[sim] physics`` (``plant=``: its deprecated
    spelling, until the next release); ``reuse_plant``: a plant an
    earlier build of the same scenario made (``sim.plant``: reused, its reset clears it; an
    environment's episodes share one arm); ``plant_params``: the plant's
    parameters when they differ from the scenario's (an unknown payload, extra friction);
    ``drives``: DC motors on the MuJoCo arm (the controller then outputs voltages);
    ``world``: a world instead of the scenario's; ``reference``: a reference to track instead
    of the world's plan (the world's hooks still act at the plan's events: an environment's
    target mode). ``overrides``: any keyword of
    :class:`Simulation` (duration, noise_std, delay_steps, seed, controller_model, ...).

    A scenario with a ``[plant]`` table (``sc.plant_params``) simulates that robot while the
    controller's model and the plan are made from ``sc.params`` (what the user knows of the
    robot: an identified model, say), unless ``plant_params``, ``controller_model`` or
    ``reference`` say otherwise.
    """
    s = sc.sim
    physics = _physics_choice(physics, plant, "build_simulation")
    if world is None:
        world = scenario_world(sc)
    if plant_params is None and sc.plant_params is not None:
        plant_params = sc.plant_params
        overrides.setdefault("controller_model", AnalyticModel(sc.params))
        if reference is None:
            reference = world.plan()  # planned on the model, as a user would
    params = plant_params or sc.params
    if drives is not None:
        params = with_drives(params, drives)
    if controller is NO_CONTROLLER:
        ctrl = None
    elif controller is None:
        ctrl = scenario_controller(sc)
    else:
        ctrl = make_controller(controller) if inspect.isclass(controller) else controller
    world = world.with_params(params)
    kind = reuse_plant.kind if reuse_plant is not None else physics or s.physics
    _check_physics(world, kind)
    plan = world.plan()
    check_duration(sc, plan)
    if reuse_plant is not None:
        pl = reuse_plant
    else:
        scene = world.scene(s.physics_rate, s.integrator)
        pl = make_plant(kind, params, physics_rate=s.physics_rate, integrator=s.integrator, model=scene, drives=drives)
    kw: dict[str, Any] = dict(
        duration=s.duration or plan.duration + world.settle_time,
        control_rate=s.control_rate,
        physics_rate=s.physics_rate,
        integrator=s.integrator,
        noise_std=s.noise_std,
        velocity_noise_std=s.velocity_noise_std,
        delay_steps=s.delay_steps,
        seed=s.seed,
        engine=s.engine,
        q0=world.q0,
        hooks=world.hooks(pl),
        keep_qpos_full=world.keeps_qpos_full,
        meta={
            "scenario": sc.name,
            **world.meta(plan),
            "world_spec": sc.world.get("spec", sc.world_type),
            "world_path": str(sc.folder.resolve()) if sc.folder else None,
        },
    )
    kw.update(overrides)
    return Simulation(params, ctrl, plan if reference is None else reference, plant=pl, **kw), world


def run(sc: Scenario, *, progress: bool = False, **options) -> SimLog:
    """Simulate scenario ``sc`` (options as :func:`build_simulation`; ``world=``: the
    scenario's world when the caller has it, :func:`check_scenario`'s) and return the log. The
    world's results go into ``log.meta`` (pick-and-place: ``meta["objects"]``, per object);
    with drives, the log's ``motor_plant`` (in memory only) holds the motor history."""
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
    activity. For runs made by :func:`build_simulation` and run elsewhere (a batch)."""
    if isinstance(outcome, SimulationError):
        if outcome.log is not None:
            outcome.log.meta.update(world.results(sim.plant, outcome.log.events))
        return
    outcome.meta.update(world.results(sim.plant, outcome.events))
    record_limit_activity(outcome, sim.trajectory)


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


def write_run(log: SimLog, metrics: dict, out: Path, stem: str = "log") -> dict[str, Path]:
    """Write ``<stem>.npz``, ``<stem>.csv`` and ``metrics.json`` atomically."""
    paths = {"npz": log.save_npz(out / f"{stem}.npz"), "csv": log.save_csv(out / f"{stem}.csv")}
    paths["metrics"] = atomic_write_json(out / "metrics.json", metrics)
    return paths


def scenario_verdict(sc: Scenario, metrics: dict, *, world: World | None = None) -> dict | None:
    """The scenario's acceptance check applied to a run's metrics, or None: its world's
    verdict (the bare arm: the paper's rule for its trajectory type: a fixed point
    (``hold``) settles within ``PAPER_FIXED_POINT_TOL`` with no force limit hit, a path
    (``quintic``) keeps the max hinge tracking error below ``PAPER_PATH_TOL``; pick-and-place:
    every object placed). Returns {"passed", "text"}. ``world``: the scenario's world when
    the caller has it (:func:`check_scenario`'s), else it is built."""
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


#: The files :func:`run_scenario` writes into its folder (:func:`write_run`).
RUN_FILES = ("log.npz", "log.csv", "metrics.json")


def remove_previous_run(out: Path, names: Sequence[str]) -> None:
    """Remove the files ``names`` an earlier run left in ``out`` (through a symbolic link:
    its target, the file a write replaces), so that the folder never shows another run's
    outputs beside this one's, even when this run stops before it writes any.

    Parameters
    ----------
    out : Path
        The run's output folder (locked by :func:`output_folder`).
    names : sequence of str
        File names in ``out``.

    Raises
    ------
    ValueError
        A name is a folder, a fifo, a device or a socket (:func:`~scara_mj.atomic.output_target`).
    """
    for name in names:
        target = output_target(out / name)
        if target.is_file():
            target.unlink()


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

    Before the run, the files an earlier run wrote into ``out`` (:data:`RUN_FILES`, and the
    names ``also_removes``: a command's other outputs, a video) are removed
    (:func:`remove_previous_run`): after it, the folder holds this run's outputs only, or
    none when it stopped before its first step.

    ``world``: the scenario's world when the caller has it (:func:`check_scenario`'s); the
    run, its metrics and its verdict all use the one world (built here when not given).
    ``physics``: "mujoco" or "analytic" instead of ``[sim] physics`` (``plant``: its
    deprecated spelling, until the next release)."""
    physics = _physics_choice(physics, plant, "run_scenario")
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


def scenario_metrics(sc: Scenario, log: SimLog, *, world: World | None = None) -> dict:
    """:func:`compute_metrics` plus the scenario's name, its objects (pick-and-place) and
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
    :func:`scenario_verdict`)."""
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
