"""The errors a simulation run raises; each carries the log up to the failure."""

from __future__ import annotations

__all__ = ["SimulationError", "SimulationInterrupted", "ControllerError", "SimulationUnstable"]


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


class SimulationUnstable(SimulationError):
    """The physics blew up: MuJoCo reported a NaN, inf or huge value (its instability
    warnings, :mod:`scara_mj.sim.instability`) in a step. ``.log`` holds the steps before
    it (every row finite; the step that blew up is not in it).

    Attributes
    ----------
    time : float
        When MuJoCo reported it, s (the start of the physics step that failed).
    step : int or None
        The control step that did not complete (None: raised by a plant's ``step`` outside
        a run, which knows no control step).
    warning : str
        What MuJoCo reported, e.g. ``"Nan, Inf or huge value in QACC at DOF 2 (joint d3)"``.
    hint : str
        What to try (a smaller timestep, another integrator).
    substep : int
        The physics step within the control step at which it was reported (0-based).
    warning_id, info : int
        MuJoCo's warning (an ``mjtWarning``) and its ``lastinfo`` (the DOF, qpos index or
        actuator).
    """

    def __init__(
        self,
        msg: str,
        log=None,
        *,
        time: float,
        step: int | None,
        warning: str,
        hint: str = "",
        substep: int = 0,
        warning_id: int = -1,
        info: int = -1,
    ):
        super().__init__(msg, log)
        self.time, self.step, self.warning, self.hint, self.substep = time, step, warning, hint, substep
        self.warning_id, self.info = warning_id, info
