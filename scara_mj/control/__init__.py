"""The control layer: controllers (pure: never MuJoCo, never the simulation loop), their
compiled laws as data (:mod:`.laws`), Riccati solvers (:mod:`.riccati`, :mod:`.sdre_kernel`)
and trajectories (:mod:`.trajectory`). Imports the model layer only."""

from .controllers import (Controller, ControllerProtocol, Reference, available_controllers, make_controller,
                          register)

__all__ = ["Controller", "ControllerProtocol", "Reference", "make_controller", "register", "available_controllers"]
