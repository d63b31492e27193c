"""The simulation layer, in rooms by job (``docs/design.md`` lists what each may import):

- the core: plants behind one protocol (:mod:`.plants`), the inputs (:mod:`.inputs`), the
  step-wise :class:`Simulation` with its two engines (:mod:`.core`, :mod:`.stepping` and
  the compiled :mod:`.engine`), N runs at once (:mod:`.batch`), the log and its metrics
  (:mod:`.log`);
- the worlds (:mod:`.worlds`: the base class and registry, the bare arm, the reaching task,
  pick-and-place, inspection);
- the scenario (:mod:`.scenario`): its data, loading, building, running, files, metrics and
  verdicts, the controller comparison. :mod:`.runner` re-exports the names it had for one
  release."""

from .core import ENGINES, Simulation, simulate
from .errors import ControllerError, SimulationError, SimulationInterrupted, SimulationUnstable
from .hooks import Hook
from .log import SimLog, compute_metrics
from .plants import AnalyticPlant, MotorPlant, MujocoPlant, Plant, make_plant
from .worlds import World, register_world  # (the package registers the shipped worlds)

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
