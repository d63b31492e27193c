"""The simulation layer: plants behind one protocol (:mod:`.plants`), the step-wise core
with its two engines (:mod:`.core`, :mod:`.compiled`), the log and metrics (:mod:`.log`),
the pick-and-place world (:mod:`.pickplace`), scenarios as data (:mod:`.scenario`) and the
runner that wires a scenario to the core (:mod:`.runner`)."""

from .core import ENGINES, Simulation, simulate
from .errors import ControllerError, SimulationError, SimulationInterrupted
from .log import SimLog, compute_metrics
from .plants import AnalyticPlant, MotorPlant, MujocoPlant, Plant, make_plant

__all__ = ["Simulation", "simulate", "ENGINES", "SimLog", "compute_metrics", "SimulationError",
           "SimulationInterrupted", "ControllerError", "Plant", "MujocoPlant", "AnalyticPlant", "MotorPlant",
           "make_plant"]
