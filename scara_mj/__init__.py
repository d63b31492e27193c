"""scara_mj: a 3-DOF SCARA (hinge, hinge, slide) simulator on MuJoCo.

Layers, imports going one way (docs/design.md): :mod:`.model` (parameters, kinematics, the
closed form, MJCF) -> :mod:`.control` (controllers, laws, Riccati solvers, trajectories) ->
:mod:`.sim` (plants, the step-wise core, log, worlds, scenarios and their runs) -> :mod:`.outputs`
(video, figures, reports) -> :mod:`.studies` (benchmarks, sweeps, the standard cycle,
identification) -> :mod:`.apps` (the command line, the demo).

This module is the front door: the names a user imports (``from scara_mj import Simulation``),
each loaded from its module when first used, so ``import scara_mj`` stays light. Importing
the package changes nothing in the host process (environment, matplotlib's backend,
loggers): a render chooses its headless GL context itself
(:func:`scara_mj.outputs.render.gl_backend`).
"""

from __future__ import annotations

from ._lazy import lazy_getattr as _lazy_getattr
from ._version import __version__

#: name -> the module that defines it (loaded on first access).
_API = {
    # parameters and the model
    "ScaraParams": "scara_mj.model.params",
    "preset": "scara_mj.model.params",
    "PRESETS": "scara_mj.model.params",
    "load_params": "scara_mj.model.params",
    "AnalyticModel": "scara_mj.model.dynamics",
    "forward_kinematics": "scara_mj.model.kinematics",
    "inverse_kinematics": "scara_mj.model.kinematics",
    "linearize": "scara_mj.model.linearize",
    "cross_validate": "scara_mj.model.validate",
    # control
    "Controller": "scara_mj.control.controllers.base",
    "Reference": "scara_mj.control.controllers.base",
    "ModelChange": "scara_mj.control.controllers.base",
    "make_controller": "scara_mj.control.controllers.registry",
    "PluginLaw": "scara_mj.control.plugin_law",
    "plugin_kernel": "scara_mj.control.plugin_law",
    "Trajectory": "scara_mj.control.trajectory",
    "Segment": "scara_mj.control.trajectory",
    "Quintic": "scara_mj.control.trajectory",
    "Hold": "scara_mj.control.trajectory",
    "register_trajectory_type": "scara_mj.control.trajectory_types",
    # simulation
    "Simulation": "scara_mj.sim.core",
    "simulate": "scara_mj.sim.core",
    "SimLog": "scara_mj.sim.log",
    "compute_metrics": "scara_mj.sim.log",
    "Plant": "scara_mj.sim.plants",
    "make_plant": "scara_mj.sim.plants",
    "Hook": "scara_mj.sim.hooks",
    "World": "scara_mj.sim.worlds.base",
    "register_world": "scara_mj.sim.worlds.base",
    "Scenario": "scara_mj.sim.scenario.data",
    "load_scenario": "scara_mj.sim.scenario.load",
    "scenario_from_dict": "scara_mj.sim.scenario.load",
    "run": "scara_mj.sim.scenario.running",
    "run_scenario": "scara_mj.sim.scenario.running",
    "check_plugin": "scara_mj.sim.plugin_check",
    "SimulationError": "scara_mj.sim.errors",
    "ControllerError": "scara_mj.sim.errors",
    "CompilingWarning": "scara_mj._numba",
    "run_batch": "scara_mj.sim.batch",
    # outputs
    "render_log": "scara_mj.outputs.render",
    "VideoOptions": "scara_mj.outputs.render",
    "scenario_path": "scara_mj.scenarios",
}

__all__ = ["__version__", *_API]


__getattr__ = _lazy_getattr(__name__, _API, globals())


def __dir__() -> list[str]:
    return sorted(__all__)
