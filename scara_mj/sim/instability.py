"""MuJoCo's instability warnings as a run that stops (:class:`~scara_mj.sim.errors.SimulationUnstable`).

MuJoCo checks each step for a NaN, an inf or a huge value (above 1e10) in ``qpos``,
``qvel``, ``qacc`` and the controls. On one it records a warning in ``mjData.warning``
(``mjWARN_BADQPOS``, ``mjWARN_BADQVEL``, ``mjWARN_BADQACC``, ``mjWARN_BADCTRL``), prints it
the first time (and appends it to ``MUJOCO_LOG.TXT`` in the working directory) and goes on:
for qpos, qvel and qacc from the model's initial state (``mj_resetData``), for the controls
with zero controls. A run that went on would log that reset state as the arm's. Both engines
read the warnings after every physics step instead and stop the run at the first one: the
log keeps the control steps before it.

Arming. MuJoCo prints a warning only while its counter is 0. A plant's ``MjData`` has the
watched warnings armed (:meth:`Watch.arm`): counter 1, ``lastinfo`` -1. MuJoCo then counts a
warning without printing it (the run's error says it, once) and sets ``lastinfo`` to the DOF
or actuator; one that resets the data clears every counter first and then counts its own
(counter 1, ``lastinfo`` the DOF). A watched warning has fired when its counter is >= 1 and its
``lastinfo`` >= 0. This is the ``MjData``'s own state: nothing of the process (MuJoCo's
message handlers, other ``MjData``) changes.
"""

from __future__ import annotations

import ctypes

import mujoco

from .errors import SimulationUnstable

__all__ = ["WATCHED", "FIRST", "COUNT", "Watch", "warning_address", "describe", "hint", "unstable_error", "at_step"]

_W = mujoco.mjtWarning
#: The warnings that stop a run: MuJoCo's "NaN, Inf or huge value" checks.
WATCHED = tuple(int(w) for w in (_W.mjWARN_BADQPOS, _W.mjWARN_BADQVEL, _W.mjWARN_BADQACC, _W.mjWARN_BADCTRL))
#: The compiled loop reads warnings FIRST .. FIRST + COUNT - 1 (one span of mjData.warning;
#: in MuJoCo 4.x exactly the four of WATCHED).
FIRST, COUNT = min(WATCHED), max(WATCHED) - min(WATCHED) + 1
_STAT = 8  # bytes of one mjWarningStat: int lastinfo, int number
_ARMED = (ctypes.c_int32 * (2 * COUNT))(*([-1, 1] * COUNT))
_ARMED_BYTES = bytes(_ARMED)


def warning_address(data) -> int:
    """The address of ``data.warning[FIRST]`` (an ``mjWarningStat``: lastinfo, number; int32
    each), what the compiled loop reads after each ``mj_step``."""
    return int(data.warning.lastinfo.ctypes.data) + _STAT * FIRST


class Watch:
    """The watched warnings of one ``MjData`` (see the module's text).

    Parameters
    ----------
    model : mujoco.MjModel
    data : mujoco.MjData
        Kept alive by its owner (the plant) as long as this watch is used.
    """

    __slots__ = ("model", "data", "_raw")

    def __init__(self, model, data):
        self.model, self.data = model, data
        self._raw = (ctypes.c_char * (_STAT * COUNT)).from_address(warning_address(data))

    def arm(self) -> None:
        """Counter 1 and lastinfo -1 for each watched warning: MuJoCo counts them silently."""
        ctypes.memmove(self._raw, _ARMED, _STAT * COUNT)

    def changed(self) -> bool:
        """Whether the watched warnings differ from armed (cheap: one 32-byte comparison)."""
        return self._raw.raw != _ARMED_BYTES

    def fired(self) -> tuple[int, int] | None:
        """(warning id, its lastinfo) of the first watched warning that fired, or None."""
        w = self.data.warning
        for i in range(FIRST, FIRST + COUNT):
            if int(w.number[i]) >= 1 and int(w.lastinfo[i]) >= 0:
                return i, int(w.lastinfo[i])
        return None


def _name(model, obj, i: int) -> str:
    name = mujoco.mj_id2name(model, obj, i) if 0 <= i else None
    return f" ({'actuator' if obj == mujoco.mjtObj.mjOBJ_ACTUATOR else 'joint'} {name})" if name else ""


def describe(model, warning: int, info: int) -> str:
    """What MuJoCo reported, in its words, with the joint (or actuator) named: e.g. "Nan, Inf
    or huge value in QACC at DOF 2 (joint d3)"."""
    text = mujoco.mju_warningText(warning, info).replace("The simulation is unstable.", "").strip().rstrip(".")
    obj = mujoco.mjtObj
    if warning == _W.mjWARN_BADCTRL:
        return text + _name(model, obj.mjOBJ_ACTUATOR, info)
    if warning == _W.mjWARN_BADQPOS:  # info: an index into qpos
        adr = [int(a) for a in model.jnt_qposadr]
        j = max((k for k, a in enumerate(adr) if a <= info), default=-1, key=lambda k: adr[k])
    else:  # info: a DOF
        j = int(model.dof_jntid[info]) if 0 <= info < model.nv else -1
    return text + _name(model, obj.mjOBJ_JOINT, j)


def hint(model, warning: int) -> str:
    """What to try, from the model's own timestep and integrator."""
    if warning == _W.mjWARN_BADCTRL:
        return "MuJoCo zeroed the controls of that step: keep the forces (and force limits) finite and below 1e10"
    rate = f"physics_rate above {1.0 / model.opt.timestep:g} Hz"
    implicit = (mujoco.mjtIntegrator.mjINT_IMPLICIT, mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    if model.opt.integrator in implicit:
        return f"try a smaller timestep ({rate})"
    return f'try a smaller timestep ({rate}) or the implicit integrator (integrator = "implicit")'


def unstable_error(
    model, warning: int, info: int, time: float, step: int | None, substep: int = 0
) -> SimulationUnstable:
    """The error of a run that MuJoCo reported unstable.

    Parameters
    ----------
    model : mujoco.MjModel
        The run's model (names, timestep, integrator).
    warning, info : int
        The warning (an ``mjtWarning``) and its ``lastinfo`` (a DOF, qpos index or actuator).
    time : float
        When MuJoCo reported it, s.
    step : int or None
        The control step that did not complete (the log keeps the ``step`` steps before it);
        None: outside a run (a plant stepped alone).
    substep : int
        The physics step within that control step.

    Returns
    -------
    SimulationUnstable
        Its message: when, what, how many steps the log keeps, what to try.
    """
    what, todo = describe(model, warning, info), hint(model, warning)
    return SimulationUnstable(
        _message(what, todo, time, step),
        time=time,
        step=step,
        warning=what,
        hint=todo,
        substep=substep,
        warning_id=warning,
        info=info,
    )


def at_step(e: SimulationUnstable, step: int) -> SimulationUnstable:
    """``e`` (raised by a plant, which knows no control step) as the error of control step
    ``step`` of a run."""
    return SimulationUnstable(
        _message(e.warning, e.hint, e.time, step),
        time=e.time,
        step=step,
        warning=e.warning,
        hint=e.hint,
        substep=e.substep,
        warning_id=e.warning_id,
        info=e.info,
    )


def _message(what: str, todo: str, time: float, step: int | None) -> str:
    if step is None:
        return f"simulation unstable at t = {time:.4f} s: MuJoCo reported {what}; {todo}"
    kept = (
        "no step completed before it"
        if step == 0
        else f"the log keeps the {step} step{'s' if step != 1 else ''} before it"
    )
    return f"simulation unstable at t = {time:.4f} s (step {step}): MuJoCo reported {what}; {kept}; {todo}"
