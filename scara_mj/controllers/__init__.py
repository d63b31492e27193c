"""Controllers: the plug-in API (:mod:`.base`) and the built-ins."""

from .base import (ENTRY_POINT_GROUP, Controller, ControllerProtocol, Reference,
                   available_controllers, make_controller, register)
from .builtin import ComputedTorqueController, LQRController, PDGravityController, SDREController

__all__ = ["Controller", "ControllerProtocol", "Reference", "make_controller", "register",
           "available_controllers", "ENTRY_POINT_GROUP", "SDREController", "LQRController",
           "ComputedTorqueController", "PDGravityController"]
