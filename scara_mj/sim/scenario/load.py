"""Loading a scenario: a TOML file or a mapping read into :class:`~scara_mj.sim.scenario.data.Scenario`,
every table checked against its schema (:mod:`scara_mj.sim.scenario.data`, a world's keys, a
trajectory type's keys). Loading builds nothing: no controller, no world, no plan (that is
:mod:`scara_mj.sim.scenario.build`); a world or a trajectory type named ``module:Class`` is
only looked up, for its keys."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...control.trajectory_types import TRAJECTORY_TYPES, trajectory_type
from ...model.params import ScaraParams, read_toml
from ...scenarios import PAPER_SCENARIOS, SCENARIO_DIR, scenario_path
from ...schema import check_table, check_value, with_source
from ..worlds import BareArm, world_class
from .data import CONTROLLER_FIELDS, SIM_FIELDS, TOP_FIELDS, Scenario, ScenarioError, SimSettings, renamed_sim_keys

__all__ = ["load_scenario", "scenario_from_dict", "paper_scenarios"]


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>", *, default_name: str | None = None) -> Scenario:
    """A :class:`Scenario` from a mapping (a parsed TOML file), each table checked against its
    schema; raises :class:`ScenarioError` naming ``source``, the table and the key. ``default_name``: the
    name when the data has none (default: the stem of ``source``)."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: a scenario is a table of tables, got {type(data).__name__}")
    try:
        return _scenario_from_dict(data, source, default_name)
    except ScenarioError:
        raise
    except ValueError as e:
        raise ScenarioError(with_source(source, e)) from None


def _table(data, key):
    return dict(data.get(key) or {})


def _scenario_from_dict(data: Mapping[str, Any], source: str, default_name: str | None) -> Scenario:
    top = check_table(f"{source}:", data, TOP_FIELDS)
    name = top.get("name", default_name or Path(source).stem)
    try:
        params = ScaraParams.from_dict(data.get("params", {"preset": "paper"}), source=f"{source}: [params]")
    except ValueError as e:
        raise ValueError(with_source(source, e, "[params]")) from None

    plant_params = None
    if "plant" in data:
        try:
            plant_params = ScaraParams.from_dict(data["plant"], source=f"{source}: [plant]")
        except ValueError as e:
            raise ValueError(with_source(source, e, "[plant]")) from None

    ctrl = check_table(f"{source}: [controller]", _table(data, "controller"), CONTROLLER_FIELDS)

    world, trajectory = _table(data, "world"), _table(data, "trajectory") if "trajectory" in data else None
    if trajectory is not None and trajectory.get("type") == "pick_and_place" and not world:
        world, trajectory = trajectory, None  # the spelling of earlier versions
    wtype = world.pop("type", BareArm.name)
    cls = world_class(
        check_value(f"{source}: [world]", "type", wtype, "str"),
        [Path(source).parent] if source.endswith(".toml") else (),
    )
    world = {
        "type": cls.name or wtype,
        **check_table(f"{source}: [world]", world, cls.keys, what=f"for world {cls.name or wtype!r}"),
    }
    if wtype != world["type"]:
        world["spec"] = wtype  # how the file named it ("package.module:Class"): logs record it
    if cls.uses_trajectory:
        if trajectory is None:
            raise ValueError(f"{source}: missing [trajectory] table (types: {', '.join(TRAJECTORY_TYPES)})")
        kind = trajectory.pop("type", None)
        ttype = trajectory_type(kind, [Path(source).parent] if source.endswith(".toml") else ())
        trajectory = {
            "type": ttype.name,
            **check_table(f"{source}: [trajectory]", trajectory, ttype.keys, what=f"for type {ttype.name!r}"),
        }
    elif trajectory is not None:
        raise ValueError(f"{source}: [trajectory]: world {cls.name!r} plans its own motion; remove the table")

    sim_table = renamed_sim_keys(_table(data, "sim"), lambda k: f"[sim] {k}", source)
    sim = check_table(f"{source}: [sim]", sim_table, SIM_FIELDS)
    sim_kw: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in sim.items()}
    try:
        sim_settings = SimSettings(**sim_kw)
    except ValueError as e:
        raise ValueError(with_source(source, e)) from None
    return Scenario(
        name=name,
        params=params,
        controller=ctrl.get("name", CONTROLLER_FIELDS["name"].default),
        controller_settings=dict(ctrl.get("settings", {})),
        trajectory=trajectory,
        sim=sim_settings,
        description=top.get("description", ""),
        source=source,
        raw=dict(data),
        world=world,
        plant_params=plant_params,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Load a scenario file, each table checked against its schema; :class:`ScenarioError` on
    anything wrong with it (the controller's settings are checked when it is built:
    :func:`~scara_mj.sim.scenario.build.check_scenario`)."""
    try:
        data = read_toml(path, "scenario")
    except ValueError as e:
        raise ScenarioError(" ".join(str(e).split())) from None
    path = Path(path)
    # A shipped scenario is named by its name, not by a path inside site-packages.
    shipped = path.resolve().parent == SCENARIO_DIR and path.suffix == ".toml"
    return scenario_from_dict(
        data, source=f"shipped scenario {path.stem!r}" if shipped else str(path), default_name=path.stem
    )


def paper_scenarios() -> list[Scenario]:
    """The paper's experiments as loaded scenarios (:data:`~scara_mj.scenarios.PAPER_SCENARIOS`)."""
    return [load_scenario(scenario_path(name)) for name in PAPER_SCENARIOS]
