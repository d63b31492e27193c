"""Scenarios, in rooms by job: a scenario file from its data to its written run.

- :mod:`.data`: the scenario as frozen data (:class:`Scenario`, :class:`SimSettings`) and the
  schema of each table (:data:`SIM_FIELDS`, :data:`TOP_FIELDS`, :data:`CONTROLLER_FIELDS`);
  pure: it imports nothing of the simulation core and builds nothing;
- :mod:`.load`: a file or a mapping read and checked against those schemas
  (:func:`load_scenario`, :func:`scenario_from_dict`);
- :mod:`.build`: the scenario's controller, world and plan made, the checks that need them
  (:func:`check_scenario`), and the :class:`~scara_mj.sim.core.Simulation` wired from them
  (:func:`build_simulation`);
- :mod:`.running`: a run, its world's results, its files written (:func:`run`,
  :func:`run_scenario`); :mod:`.run_files`: the output folder and what is written there;
- :mod:`.metrics`: the metrics and the verdict of a run (:func:`scenario_metrics`,
  :func:`scenario_verdict`); :mod:`.compare`: every scenario under every controller.

Every name below is importable from here; :mod:`scara_mj.sim.runner` re-exports the runner's
names of earlier versions for one release.
"""

from .build import (
    NO_CONTROLLER,
    build_simulation,
    check_controller,
    check_duration,
    check_scenario,
    scenario_controller,
    scenario_trajectory,
    scenario_world,
)
from .compare import COMPARED_CONTROLLERS, compare_controllers
from .data import CONTROLLER_FIELDS, INTEGRATORS, SIM_FIELDS, TOP_FIELDS, Scenario, ScenarioError, SimSettings
from .load import load_scenario, paper_scenarios, scenario_from_dict
from .metrics import plan_limit_metrics, record_limit_activity, scenario_metrics, scenario_verdict
from .run_files import RUN_FILES, check_out_dir, output_folder, remove_previous_run, save_partial, write_run
from .running import finish_run, run, run_scenario

__all__ = [
    # data
    "Scenario",
    "ScenarioError",
    "SimSettings",
    "SIM_FIELDS",
    "TOP_FIELDS",
    "CONTROLLER_FIELDS",
    "INTEGRATORS",
    # load
    "load_scenario",
    "scenario_from_dict",
    "paper_scenarios",
    # build
    "scenario_controller",
    "scenario_trajectory",
    "scenario_world",
    "check_controller",
    "check_scenario",
    "check_duration",
    "NO_CONTROLLER",
    "build_simulation",
    # run
    "run",
    "finish_run",
    "run_scenario",
    "RUN_FILES",
    "output_folder",
    "check_out_dir",
    "remove_previous_run",
    "write_run",
    "save_partial",
    # metrics and verdicts
    "scenario_metrics",
    "scenario_verdict",
    "plan_limit_metrics",
    "record_limit_activity",
    # comparison
    "COMPARED_CONTROLLERS",
    "compare_controllers",
]
