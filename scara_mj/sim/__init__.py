"""The simulation layer: plants behind one protocol (:mod:`.plants`), the step-wise core
with its two engines (:mod:`.core`, :mod:`.compiled`), the log and metrics (:mod:`.log`),
the worlds (:mod:`.worlds`: the bare arm; :mod:`.reach`, :mod:`.pickplace`, :mod:`.inspection`), scenarios
as data (:mod:`.scenario`) and the runner that wires a scenario to the core (:mod:`.runner`)."""

from . import inspection, pickplace, reach  # noqa: F401,E402  (the shipped worlds register themselves)
from .core import ENGINES, Simulation, simulate
from .errors import ControllerError, SimulationError, SimulationInterrupted, SimulationUnstable
from .hooks import Hook
from .log import SimLog, compute_metrics
from .plants import AnalyticPlant, MotorPlant, MujocoPlant, Plant, make_plant
from .worlds import World, register_world

__all__ = [
    "Simulation",
    "simulate",
    "ENGINES",
    "SimLog",
    "compute_metrics",
    "SimulationError",
    "SimulationInterrupted",
    "SimulationUnstable",
    "ControllerError",
    "Plant",
    "MujocoPlant",
    "AnalyticPlant",
    "MotorPlant",
    "make_plant",
    "World",
    "register_world",
    "Hook",
]
