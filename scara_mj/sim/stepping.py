"""The Python step of the core: one control step, for any controller and any plant.

measure (plus noise) -> the controller's force (checked: shape (3,), finite) plus any force
from outside -> delay -> saturate -> log -> the plant integrates one control period.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.controllers import Reference
from ..plugins import plugin_home, raised_at
from .errors import ControllerError, SimulationError, SimulationUnstable
from .instability import at_step

__all__ = ["PythonStep", "describe_exception", "t_after"]


def describe_exception(e: BaseException, plain: bool = False, source=None) -> str:
    """An exception in one line (its type named unless ``plain``); ``source``: the
    controller (or any plug-in object) that raised it: the file and line in the plug-in's
    code where it was raised are added (see :func:`scara_mj.plugins.raised_at`)."""
    msg = " ".join(str(e).split())
    text = msg if plain and msg else f"{type(e).__name__}: {msg}" if msg else type(e).__name__
    if source is not None:
        text += raised_at(e, [plugin_home(getattr(source, "wrapped", source))])
    return text


def t_after(k: int, dt: float) -> float:
    """The time at the end of control step k."""
    return k * dt + dt


def _as_reference(rq, rqd, rqdd) -> Reference:
    arr = np.ndarray
    return Reference(
        rq if type(rq) is arr else np.asarray(rq, float),
        rqd if type(rqd) is arr else np.asarray(rqd, float),
        rqdd if type(rqdd) is arr else np.asarray(rqdd, float),
    )


class PythonStep:
    """The Python step of one run (made at ``Simulation.reset``): the controller (a
    :class:`~scara_mj.control.controllers.base.Controller`, or None: forces from outside),
    the plant, the input pipeline, the recorder and the reference."""

    def __init__(self, controller, label: str, plant, inputs, recorder, trajectory, dt: float):
        self.controller, self.label, self.plant, self.inputs = controller, label, plant, inputs
        self.rec, self.trajectory, self.dt = recorder, trajectory, dt
        self.observes = controller is not None and plant.sensors() is not None

    def __call__(self, k: int, force=None, noise=None, ref_row=None) -> None:
        """Control step k (the hooks have run): ``noise`` (q noise, qd noise) or None to
        draw it now; ``ref_row`` (9,) the reference if already sampled."""
        t = k * self.dt
        nz_q, nz_qd = self.inputs.noise_row() if noise is None else noise
        q, qd = self.plant.state()
        qm = q + nz_q if nz_q is not None else q
        qdm = qd + nz_qd if nz_qd is not None else qd
        if ref_row is None:
            ref = _as_reference(*self.trajectory.sample(t))
        else:
            ref = Reference(ref_row[:3], ref_row[3:6], ref_row[6:])
        tau_cmd = self.command(t, qm, qdm, ref, force)
        self.apply(k, q, qd, ref, tau_cmd)

    def command(self, t: float, qm, qdm, ref: Reference, force) -> np.ndarray:
        """The force asked for at this step: the controller's (checked) plus ``force``."""
        c = self.controller
        if c is None:
            return force.copy()
        label = self.label
        if self.observes:
            c.observe(self.plant.sensors())
        try:
            out = c(t, qm, qdm, ref)
        except Exception as e:  # noqa: BLE001 - a user's controller: one line (its class named), the log kept
            raise ControllerError(
                f"controller {label!r} failed at t = {t:.4f} s: {describe_exception(e, source=c)}"
            ) from e
        if type(out) is np.ndarray and out.dtype == np.float64:
            tau = out
        else:
            if out is None:
                raise ControllerError(f"controller {label!r} returned None at t = {t:.4f} s; expected 3 forces")
            try:
                tau = np.asarray(out, dtype=float)
            except (TypeError, ValueError):
                raise ControllerError(
                    f"controller {label!r} returned {out!r} at t = {t:.4f} s; expected 3 numbers"
                ) from None
        if tau.shape != (3,):
            raise ControllerError(f"controller {label!r} returned shape {tau.shape} at t = {t:.4f} s; expected (3,)")
        if not math.isfinite(float(tau.sum())):  # NaN or +-inf anywhere
            raise ControllerError(f"controller {label!r} returned a non-finite force {tau.tolist()} at t = {t:.4f} s")
        return tau + force if force is not None else tau

    def apply(self, k: int, q, qd, ref: Reference, tau_cmd: np.ndarray) -> None:
        """Delay, saturate, log and step the plant one control period."""
        inp, rec = self.inputs, self.rec
        tau = inp.saturate(inp.delayed(tau_cmd))
        if k >= len(rec.t):
            rec.grow(max(2 * len(rec.t), k + 1))
        rec.q[k], rec.qd[k] = q, qd
        rec.q_ref[k], rec.qd_ref[k], rec.qdd_ref[k] = ref.q, ref.qd, ref.qdd
        rec.tau_cmd[k], rec.tau[k] = tau_cmd, tau
        self.plant.tool_into(rec.tool[k])
        rec.saturated[k] = inp.exceeds(tau_cmd)
        if rec.qpos_full is not None:
            rec.qpos_full[k] = self.plant.qpos_full()
        if self.controller is not None:
            rec.record_diagnostics(k, self.controller, self.label)
        rec.n = k + 1
        try:
            self.plant.step(tau, self.dt)
        except SimulationUnstable as e:
            rec.n = k  # the step did not complete: the log keeps the steps before it
            raise at_step(e, k) from None
        if not self.plant.state_is_finite():
            raise SimulationError(f"plant state became non-finite at t = {t_after(k, self.dt):.4f} s")
