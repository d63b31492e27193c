"""Importing this module registers the built-in controllers."""

from .computed_torque import ComputedTorqueController  # noqa: F401
from .lqr import LQRController  # noqa: F401
from .pd import PDGravityController  # noqa: F401
from .sdre import SDREController  # noqa: F401
