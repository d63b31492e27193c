"""Building a scenario: what needs a controller, a world or a plan made from the data
(:mod:`scara_mj.sim.scenario.data`), and the checks that need them: the scenario's
controller, world and plan, the checks before a run (:func:`check_scenario`), and the
:class:`~scara_mj.sim.core.Simulation` wired from them (:func:`build_simulation`). The one
place that wires a scenario to the simulation core; it knows no world by name."""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from ..._deprecation import renamed
from ...control.controllers.registry import make_controller
from ...control.trajectory import Trajectory
from ...model.drives import Drives, with_drives
from ...model.dynamics import AnalyticModel
from ...model.params import ScaraParams
from ...schema import with_source
from ..core import Simulation
from ..plants import make_plant
from ..worlds import BareArm, World, world_class
from .data import Scenario, ScenarioError

__all__ = [
    "scenario_controller",
    "scenario_world",
    "scenario_trajectory",
    "check_controller",
    "check_scenario",
    "check_duration",
    "NO_CONTROLLER",
    "build_simulation",
]


def scenario_controller(sc: Scenario):
    """A new controller as the scenario's ``[controller]`` table asks for (a plug-in named
    ``module:Class`` is also looked for beside the scenario's file)."""
    try:
        return make_controller(
            sc.controller, search_paths=[sc.folder] if sc.folder else (), **dict(sc.controller_settings)
        )
    except ValueError as e:
        raise ValueError(f"{sc.source}: [controller] {e}") from e


def scenario_world(sc: Scenario):
    """The :class:`~scara_mj.sim.worlds.base.World` of the scenario, built and validated."""
    cls = world_class(sc.world.get("spec", sc.world_type), [sc.folder] if sc.folder else ())
    return cls.from_scenario(sc)


def scenario_trajectory(sc: Scenario) -> tuple[Trajectory, np.ndarray]:
    """(trajectory, q0) of a bare-arm scenario (another world plans its own:
    :func:`scenario_world`); raises before anything runs, naming the file and the key."""
    if sc.trajectory is None:
        raise ValueError(
            f"{sc.source}: world {sc.world_type!r} plans its own motion (no [trajectory]): "
            "scara_mj.sim.scenario.scenario_world(sc).plan()"
        )
    world = BareArm(sc.params, sc.trajectory)
    try:
        return world.plan(), world.q0
    except ValueError as e:  # PlanError, or a point refused by joint_position
        raise ValueError(f"{sc.source}: {' '.join(str(e).split())}") from None


def check_controller(sc: Scenario) -> None:
    """Build the scenario's controller once to check its settings (the check loading a file
    did in earlier versions), then drop it.

    Parameters
    ----------
    sc : Scenario
        The scenario; its ``[controller]`` name and settings are checked.

    Raises
    ------
    ScenarioError
        The controller cannot be found or refuses a setting, in one line naming the file.
    """
    try:
        scenario_controller(sc)
    except ValueError as e:
        raise ScenarioError(with_source(sc.source, e)) from None


def check_scenario(
    sc: Scenario, physics: str | None = None, *, world: World | None = None, plant: str | None = None
) -> World:
    """Everything that can be refused before a run (the controller's settings, the world and
    its plan, the physics choice, the duration), as a
    :class:`~scara_mj.sim.scenario.data.ScenarioError` naming the scenario. The controller is
    built to check its settings (then dropped: each run builds its own).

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
        The scenario's world, checked: hand it to
        :func:`~scara_mj.sim.scenario.running.run`,
        :func:`~scara_mj.sim.scenario.running.run_scenario`,
        :func:`~scara_mj.sim.scenario.metrics.scenario_metrics` and
        :func:`~scara_mj.sim.scenario.metrics.scenario_verdict` (``world=``), which then do
        not build it again.

    Raises
    ------
    ScenarioError
        The first of those checks that fails, in one line naming the scenario's file.
    """
    physics = physics_choice(physics, plant, "check_scenario")
    try:
        check_controller(sc)  # its settings first, before the world is built
        if world is None:
            world = scenario_world(sc)
        _check_physics(world, physics or sc.sim.physics)
        check_duration(sc, world.plan(), default=_default_duration(world))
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


def physics_choice(physics: str | None, plant: str | None, where: str) -> str | None:
    """``physics``, or the deprecated ``plant=`` of ``where`` (said); both at once are refused.

    Parameters
    ----------
    physics : str or None
        "mujoco", "analytic" or None (the scenario's ``[sim] physics``).
    plant : str or None
        The same under its deprecated name.
    where : str
        The function the caller called, for the messages.

    Returns
    -------
    str or None
        The choice.

    Raises
    ------
    ValueError
        Both given.
    """
    if plant is None:
        return physics
    if physics is not None:
        raise ValueError(f"{where}: physics= and plant= both given: give physics= only")
    renamed(f"{where}(plant=...)", f"{where}(physics=...)", "the same values; plant_params is the simulated robot")
    return plant


#: ``build_simulation(controller=NO_CONTROLLER)``: no controller at all (None means the scenario's).
NO_CONTROLLER = object()


def _default_duration(world: World) -> str:
    """What leaving ``[sim] duration`` out gives with ``world``, in words (for a message)."""
    settle = float(world.settle_time)
    return f"the plan's end + {settle:g} s" if settle > 0 else "the plan's end"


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
    """The :class:`Simulation` of scenario ``sc`` and its :class:`~scara_mj.sim.worlds.base.World`.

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
    physics = physics_choice(physics, plant, "build_simulation")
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
    check_duration(sc, plan, default=_default_duration(world))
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
