"""Scenarios as pure data: what a TOML scenario file fixes (parameters, controller, the world
and its plan, the simulation) as frozen dataclasses, and the schema of each table. Loading a
file is :mod:`scara_mj.sim.scenario.load`; what needs a controller or a world built (the
checks too) is :mod:`scara_mj.sim.scenario.build`; running is
:mod:`scara_mj.sim.scenario.running`. This module imports nothing of the simulation core and
builds nothing.

Layout (every table optional but the one the world plans with)::

    name = "paper_fixed_point"
    description = "..."

    [params]                 # a preset and/or any ScaraParams field
    preset = "paper"

    [controller]
    name = "sdre"            # built-in, entry point, or "package.module:Class"
    [controller.settings]    # keyword arguments of the controller
    q_weights = [9.0, 9.0, 1e4]

    [world]                  # default: type = "bare_arm" (the arm alone, along [trajectory])
    type = "pick_and_place"  # a registered world, an entry point, or "package.module:Class"
    ...                      # the world's keys (scara_mj.sim.worlds)

    [trajectory]             # the bare arm's reference
    type = "hold"            # a registered type (scara_mj.control.trajectory_types)
    ...                      # the type's keys

    [plant]                  # optional: the simulated robot when it is not [params]
    preset = "paper"         # (a preset and/or any ScaraParams field, as [params])

    [sim]                    # SIM_FIELDS
    duration = 3.0           # s (default: the plan's end + 0.5 s; shorter than the plan: refused)
    physics = "mujoco"       # how the motion is computed: MuJoCo, or the closed form
    ...

Every table is checked against one schema (:mod:`scara_mj.schema`) when the file is loaded
(:func:`~scara_mj.sim.scenario.load.load_scenario`): an unknown key, a wrong type or a value
out of range raises :class:`ScenarioError` naming the file, the table and the key, before
anything runs; the controller's settings are checked when it is built
(:func:`~scara_mj.sim.scenario.build.check_scenario`, and every run).
Spellings of earlier versions still read: ``[trajectory] type = "pick_and_place"`` as
``[world] type = "pick_and_place"``, and ``[sim] plant`` as ``[sim] physics`` (with a
deprecation line, until the next release: the ``[plant]`` table is the simulated robot's
parameters, ``physics`` how its motion is computed).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from ..._deprecation import renamed
from ...model.params import ScaraParams
from ...schema import Field, SchemaError, check_value
from ..choices import ENGINES, PLANTS, check_seed
from ..rates import DEFAULT_CONTROL_RATE, DEFAULT_PHYSICS_RATE, check_rates
from ..worlds.bare import BareArm

__all__ = [
    "Scenario",
    "ScenarioError",
    "SimSettings",
    "SIM_FIELDS",
    "TOP_FIELDS",
    "CONTROLLER_FIELDS",
    "INTEGRATORS",
    "RENAMED_SIM_KEYS",
    "renamed_sim_keys",
]

INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")
#: ``[sim]`` keys of earlier versions -> their spelling now (read, with a deprecation line, for one release).
RENAMED_SIM_KEYS = {"plant": "physics"}


class ScenarioError(SchemaError):
    """A scenario that cannot run: one line naming the file, the table and the key."""


@dataclass(frozen=True)
class SimSettings:
    """The ``[sim]`` table (see :data:`SIM_FIELDS` for each key's meaning and unit).

    ``physics`` was ``plant`` (still read, with a :class:`DeprecationWarning`, for one release)."""

    duration: float | None = None
    control_rate: float = DEFAULT_CONTROL_RATE
    physics_rate: float = DEFAULT_PHYSICS_RATE
    integrator: str = "RK4"
    physics: str = "mujoco"
    noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    delay_steps: int = 0
    seed: int = 0
    sleep: bool = False
    engine: str = "auto"

    def __post_init__(self):
        # The same checks whether the settings come from a file or from with_sim().
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "seed":  # one rule for seeds everywhere (numpy integers too)
                object.__setattr__(self, "seed", check_seed(v, "[sim] seed"))
            elif v is not None or f.name != "duration":
                v = check_value("[sim]", f.name, list(v) if isinstance(v, tuple) else v, SIM_FIELDS[f.name])
                object.__setattr__(self, f.name, tuple(v) if isinstance(v, list) else v)
        if self.sleep and self.integrator == "RK4":
            raise ValueError(
                "[sim] sleep = true: MuJoCo does not put bodies to sleep under RK4 "
                "(seen with 4.0.1); choose integrator = 'implicitfast', 'implicit' or 'Euler'"
            )
        check_rates(self.control_rate, self.physics_rate, where="[sim] ")

    @property
    def plant(self) -> str:
        """Deprecated spelling of :attr:`physics` (until the next release)."""
        renamed("SimSettings.plant", "SimSettings.physics")
        return self.physics


_D: dict[str, Any] = {f.name: f.default for f in fields(SimSettings)}
#: The ``[sim]`` table: each key, its kind, range, unit and meaning (defaults: :class:`SimSettings`).
SIM_FIELDS = {
    "duration": Field(
        "pos",
        high=3600.0,
        unit="s",
        doc="length of the run (default: the plan's end + 0.5 s; shorter than the plan is refused)",
    ),
    "control_rate": Field("pos", default=_D["control_rate"], low=1.0, high=1e5, unit="Hz", doc="controller rate"),
    "physics_rate": Field(
        "pos",
        default=_D["physics_rate"],
        low=100.0,
        high=1e6,
        unit="Hz",
        doc="integrator rate, an integer multiple of control_rate",
    ),
    "integrator": Field("str", default=_D["integrator"], choices=INTEGRATORS, doc="MuJoCo's integrator"),
    "physics": Field(
        "str",
        default=_D["physics"],
        choices=PLANTS,
        doc="how the motion is computed: MuJoCo, or the closed form integrated by DOP853 "
        "(was 'plant'; the [plant] table is the simulated robot's parameters)",
    ),
    "noise_std": Field(
        "vec3nonneg",
        default=list(_D["noise_std"]),
        unit="rad, rad, m",
        doc="standard deviation of the noise on the measured positions",
    ),
    "velocity_noise_std": Field(
        "vec3nonneg",
        default=list(_D["velocity_noise_std"]),
        unit="rad/s, rad/s, m/s",
        doc="standard deviation of the noise on the measured velocities",
    ),
    "delay_steps": Field("int", default=_D["delay_steps"], doc="control steps between a command and its application"),
    "seed": Field("int", default=_D["seed"], doc="seed of the sensor noise"),
    "sleep": Field("bool", default=_D["sleep"], doc="MuJoCo sleeping: resting bodies leave the solver (not with RK4)"),
    "engine": Field("str", default=_D["engine"], choices=ENGINES, doc="the loop engine"),
}
#: The top level of a scenario file.
TOP_FIELDS = {
    "name": Field("str", doc="the scenario's name (default: the file's stem)"),
    "description": Field("str", default="", doc="what it shows"),
    "params": Field("table", doc="a preset and/or ScaraParams fields (the parameter file's keys)"),
    "plant": Field(
        "table",
        doc="the simulated robot's parameters when they differ from [params], which the controller and the "
        "planner then use as their model (a preset and/or fields, as [params]): e.g. the true robot, with an "
        "identified model in [params]; how its motion is computed is [sim] physics",
    ),
    "controller": Field("table", doc="name and settings"),
    "world": Field("table", doc="type and the world's keys (default: the bare arm)"),
    "trajectory": Field("table", doc="type and the type's keys (the bare arm's reference)"),
    "sim": Field("table", doc="rates, integrator, physics, noise, delay, seed, engine"),
}
CONTROLLER_FIELDS = {
    "name": Field("str", default="sdre", doc="a built-in, an installed entry point, or 'package.module:Class'"),
    "settings": Field("table", doc="the controller's constructor keywords, checked against it"),
}


@dataclass(frozen=True)
class Scenario:
    """A checked scenario: parameters, controller and settings, the world (``world["type"]``
    and its keys) and the bare arm's ``trajectory`` table (None for other worlds), the
    ``[sim]`` settings."""

    name: str
    params: ScaraParams
    controller: str
    controller_settings: Mapping[str, Any]
    trajectory: Mapping[str, Any] | None
    sim: SimSettings
    description: str = ""
    source: str = "<dict>"
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False)
    world: Mapping[str, Any] = field(default_factory=lambda: {"type": BareArm.name})
    plant_params: ScaraParams | None = None  # the [plant] table: the simulated robot, when not [params]

    @property
    def world_type(self) -> str:
        return self.world["type"]

    @property
    def folder(self) -> Path | None:
        """The folder of the scenario's file (a plug-in beside it is found there), or None."""
        p = Path(self.source)
        return p.parent if p.suffix == ".toml" and p.parent.exists() else None

    def with_controller(self, name: str, settings: Mapping[str, Any] | None = None) -> Scenario:
        """The scenario under another controller (default settings unless given). Nothing is
        built here: :func:`~scara_mj.sim.scenario.build.check_scenario` (and every run) checks
        the settings by building the controller."""
        return replace(self, controller=name, controller_settings=dict(settings or {}))

    def with_params(self, params: ScaraParams) -> Scenario:
        """The scenario on other parameters (:func:`~scara_mj.sim.scenario.build.check_scenario`
        checks its plan against them before a run)."""
        if not isinstance(params, ScaraParams):
            raise ValueError(f"{self.source}: params: expected ScaraParams, got {type(params).__name__}")
        return replace(self, params=params)

    def with_plant(self, params: ScaraParams | None) -> Scenario:
        """The scenario simulating the robot ``params`` while the controller and the planner
        keep ``self.params`` as their model (None: the plant is ``self.params`` again)."""
        if params is not None and not isinstance(params, ScaraParams):
            raise ValueError(f"{self.source}: plant: expected ScaraParams, got {type(params).__name__}")
        return replace(self, plant_params=params)

    def with_sim(self, **changes) -> Scenario:
        """The scenario with ``[sim]`` settings changed (checked as when loading; ``plant=``
        is read as ``physics=``, with a deprecation warning, until the next release)."""
        changes = renamed_sim_keys(changes, lambda k: f"with_sim({k}=...)", self.source)
        try:
            return replace(self, sim=replace(self.sim, **changes))
        except (TypeError, ValueError) as e:
            raise ValueError(f"{self.source}: {e}") from None


def renamed_sim_keys(table: Mapping[str, Any], spell: Callable[[str], str], source: str) -> dict:
    """``table`` with the keys of :data:`RENAMED_SIM_KEYS` under their new names, each use
    said (``spell(key)``: the key as the user writes it); both spellings at once are refused.

    Parameters
    ----------
    table : Mapping
        ``[sim]`` keys and values, as given.
    spell : callable
        A key -> how the user wrote it (``"[sim] plant"``, ``"with_sim(plant=...)"``).
    source : str
        The scenario's file, for the messages.

    Returns
    -------
    dict
        The table with the new spellings.

    Raises
    ------
    ValueError
        Both spellings given.
    """
    out = dict(table)
    for old, new in RENAMED_SIM_KEYS.items():
        if old not in out:
            continue
        if new in out:
            raise ValueError(f"{source}: {spell(old)} and {spell(new)} both given: give {spell(new)} only")
        renamed(f"{source}: {spell(old)}", spell(new), "the same values; [plant] is the simulated robot")
        out[new] = out.pop(old)
    return out
