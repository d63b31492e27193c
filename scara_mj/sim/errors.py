"""The errors a simulation run raises; each carries the log up to the failure."""

from __future__ import annotations

__all__ = ["SimulationError", "SimulationInterrupted", "ControllerError"]


class SimulationError(RuntimeError):
    """A run that stopped early; ``.log`` holds everything up to the failure; ``saved_to``:
    where a command saved that partial log (a path; None: no step completed; False: not
    saved by the command)."""

    saved_to: object = False

    def __init__(self, msg: str, log=None):
        """``log``: the :class:`~scara_mj.sim.log.SimLog` up to the failure, or None."""
        super().__init__(msg)
        self.log = log


class SimulationInterrupted(SimulationError):
    """Ctrl-C during a run; ``.log`` holds the steps done."""


class ControllerError(SimulationError):
    """The controller returned a wrong shape, NaN or inf."""
