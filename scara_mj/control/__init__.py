"""The control layer: controllers (pure: never MuJoCo, never the simulation loop), their
compiled laws as data (:mod:`.laws`), Riccati solvers (:mod:`.riccati`, :mod:`.sdre_kernel`)
and trajectories (:mod:`.trajectory`). Imports the model layer only."""

from scara_mj._lazy import lazy_getattr as _lazy_getattr

from .controllers import Controller, ControllerProtocol, Reference, available_controllers, make_controller, register

#: Loaded on first access (the planners import toppra and scipy's optimisers).
_API = {
    "ModelChange": ".controllers.base",
    "as_controller": ".controllers.base",
    "PluginLaw": ".plugin_law",
    "plugin_kernel": ".plugin_law",
    "Trajectory": ".trajectory",
    "Segment": ".trajectory",
    "Quintic": ".trajectory",
    "Hold": ".trajectory",
    "PlanError": ".trajectory",
    "TrajectoryType": ".trajectory_types",
    "register_trajectory_type": ".trajectory_types",
    "DriveLimits": ".time_optimal",
    "solve_care": ".riccati",
}

__all__ = [
    "Controller",
    "ControllerProtocol",
    "Reference",
    "make_controller",
    "register",
    "available_controllers",
    *sorted(_API),
]


__getattr__ = _lazy_getattr(__name__, _API, globals())
