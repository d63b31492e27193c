"""Controllers: the plug-in API (:mod:`.base`), how they are found (:mod:`.registry`) and
the built-ins. Pure: nothing here imports MuJoCo or the simulation loop."""

from .base import Controller, ControllerProtocol, Reference
from .computed_torque import ComputedTorqueController
from .lqr import LQRController
from .pd import PDGravityController
from .registry import ENTRY_POINT_GROUP, available_controllers, make_controller, register
from .sdre import SDREController

__all__ = [
    "Controller",
    "ControllerProtocol",
    "Reference",
    "make_controller",
    "register",
    "available_controllers",
    "ENTRY_POINT_GROUP",
    "SDREController",
    "LQRController",
    "ComputedTorqueController",
    "PDGravityController",
]
