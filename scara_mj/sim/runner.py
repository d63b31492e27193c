"""The runner's names of earlier versions, kept importable for one release: each now lives in
a module of :mod:`scara_mj.sim.scenario` by its job (building and checks in
:mod:`~scara_mj.sim.scenario.build`, running in :mod:`~scara_mj.sim.scenario.running`, the
output folder and files in :mod:`~scara_mj.sim.scenario.run_files`, metrics and verdicts in
:mod:`~scara_mj.sim.scenario.metrics`, the controller comparison in
:mod:`~scara_mj.sim.scenario.compare`), and every one is importable from
:mod:`scara_mj.sim.scenario`. Import them from there; this module defines nothing."""

from __future__ import annotations

from ..atomic import LOCK_NAME
from ..control.trajectory_types import PAPER_FIXED_POINT_TOL, PAPER_PATH_TOL
from ..scenarios import PAPER_SCENARIOS

# Names the runner's namespace held, not in its __all__ (code reached them as runner.X).
from .scenario.build import (  # noqa: F401, E402
    NO_CONTROLLER,
    build_simulation,
    check_duration,
    check_scenario,
    scenario_controller,
    scenario_world,
)
from .scenario.compare import COMPARED_CONTROLLERS, compare_controllers
from .scenario.data import Scenario, ScenarioError  # noqa: F401, E402
from .scenario.load import (
    load_scenario,  # noqa: F401, E402
    paper_scenarios,
)
from .scenario.metrics import (
    paper_verdict,
    plan_limit_metrics,
    record_limit_activity,
    scenario_metrics,
    scenario_verdict,
)
from .scenario.run_files import RUN_FILES, check_out_dir, output_folder, remove_previous_run, save_partial, write_run
from .scenario.running import finish_run, run, run_scenario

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
    "finish_run",
]
