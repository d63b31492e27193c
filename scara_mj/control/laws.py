"""Built-in control laws as data and compiled kernels (no MuJoCo, no simulation loop here).

A built-in controller offers its law to the compiled simulation engine through
``compiled_law()``, which returns a :class:`CompiledLaw`: the law's code and its parameters
in named fields, with arrays *shared* with the controller (integral state, SDRE workspace,
counters), so the compiled engine and the controller's Python ``__call__`` can take turns.
:func:`law_step` evaluates any of them for one control step; the engine
(:mod:`scara_mj.sim.engine`) calls it and never the reverse. The Python ``__call__`` of
each controller stays the readable reference: the tests run both and compare.

The shared pieces (:func:`integrate_clamped`, :func:`feedforward_into`) are what the Python
controllers call too, so each formula is written once.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._numba import __file__ as _numba_file
from .._numba import flush_stale_cache, njit
from .._numba import njit_internal as _internal
from ..model import closed_form as cf
from ..model.closed_form import terms_into

# Slots of CompiledLaw.counts (the SDRE controller's counters), defined with the kernel.
from .sdre_kernel import (
    COUNT_CALLS,
    COUNT_CARE_FALLBACKS,
    COUNT_NEWTON,
    COUNT_SDRE_FALLBACKS,  # noqa: F401
    COUNT_UNCONTROLLABLE,
    N_SLOTS,
    SLOT_K,
    SdreWorkspace,
    sdre_step_call,
)
from .sdre_kernel import KERNEL_FILE as _sdre_kernel_file


def _record(name: str, fields: list[str]) -> Any:
    """A namedtuple class of the declared fields (typed Any: its fields come from data)."""
    return namedtuple(name, fields)


__all__ = [
    "LAW_PD",
    "LAW_COMPUTED_TORQUE",
    "LAW_LQR",
    "LAW_SDRE",
    "LAW_NAMES",
    "COUNT_CALLS",
    "COUNT_NEWTON",
    "COUNT_CARE_FALLBACKS",
    "COUNT_SDRE_FALLBACKS",
    "COUNT_UNCONTROLLABLE",
    "CompiledLaw",
    "LawArgs",
    "LAW_FIELDS",
    "law_args",
    "law_step",
    "integrate_clamped",
    "feedforward_into",
    "FRICTION_SMOOTHING",
]

LAW_PD, LAW_COMPUTED_TORQUE, LAW_LQR, LAW_SDRE = 0, 1, 2, 3
LAW_NAMES = ("pd", "computed_torque", "lqr", "sdre")
#: v_c of the Coulomb-friction feedforward f_c tanh(qd_ref / v_c), m/s or rad/s.
FRICTION_SMOOTHING = 1e-3

_Z3 = lambda: np.zeros(3)


@dataclass
class CompiledLaw:
    """A controller's law in the form the compiled engine evaluates.

    Attributes
    ----------
    kind : int
        One of ``LAW_PD``, ``LAW_COMPUTED_TORQUE``, ``LAW_LQR``, ``LAW_SDRE``.
    constants : (N_CONSTANTS,) float
        The controller model's packed constants (:mod:`scara_mj.model.closed_form`).
    z : (3,) float
        The integral state (updated in place; shared with the controller).
    kp, kd, ki : (3,) float
        PD gains, or computed torque's Kp = wn^2, Kd = 2 zeta wn, Ki.
    integral_limit : (3,) float
        Clamp of the integral state (PD, LQR, SDRE).
    integral, feedforward : bool
        LQR and SDRE: integral states (z, e, e'), feedforward u_ff.
    K : (3, 9) or (3, 6) float
        LQR gain (columns z, e, e' with the integral, else e, e': the first 6 are read).
    sdre : SdreWorkspace or None
        The SDRE kernel's workspace (:class:`scara_mj.control.sdre_kernel.SdreWorkspace`;
        SDRE only).
    counts : (5,) int64
        Slots ``COUNT_*`` (shared with the controller).
    ctrb_tol, tol, max_iter : float, float, int
        The SDRE kernel's controllability threshold, residual bound and Newton iterations.
    diag_names, diag_index : tuple
        Counters logged every step as diagnostics (the names the controller's
        ``diagnostics()`` uses, their slots in ``counts``).
    """

    kind: int
    constants: np.ndarray
    z: np.ndarray
    kp: np.ndarray = field(default_factory=_Z3)
    kd: np.ndarray = field(default_factory=_Z3)
    ki: np.ndarray = field(default_factory=_Z3)
    integral_limit: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    integral: bool = False
    feedforward: bool = False
    K: np.ndarray = field(default_factory=lambda: np.zeros((3, 9)))
    sdre: SdreWorkspace | None = None
    counts: np.ndarray = field(default_factory=lambda: np.zeros(5, dtype=np.int64))
    ctrb_tol: float = 1e-9
    tol: float = 1e-12
    max_iter: int = 8
    diag_names: tuple = ()
    diag_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def __post_init__(self):
        if self.kind not in (LAW_PD, LAW_COMPUTED_TORQUE, LAW_LQR, LAW_SDRE):
            raise ValueError(f"CompiledLaw kind = {self.kind!r}: one of {LAW_NAMES} (codes 0-3)")
        if self.kind == LAW_SDRE and self.sdre is None:
            raise ValueError("CompiledLaw: an SDRE law needs its workspace (sdre=SdreWorkspace)")


#: What :func:`law_step` receives, field by field with its kind: ``"int"``, ``"bool"`` and
#: ``"float"`` scalars, ``"f1"``/``"f2"``/``"f3"`` float64 arrays of 1-3 dimensions, ``"i1"``
#: int64 and ``"b1"`` bool arrays. The compiled engine packs a law from this declaration
#: (:mod:`scara_mj.sim.engine.layout`), so the order is written here only.
LAW_FIELDS = (
    ("kind", "int"),
    ("k", "f1"),
    ("z", "f1"),
    ("kp", "f1"),
    ("kd", "f1"),
    ("ki", "f1"),
    ("ilim", "f1"),
    ("integral", "bool"),
    ("feedforward", "bool"),
    ("K", "f2"),
    ("buf", "f3"),
    ("L", "f2"),
    ("x", "f1"),
    ("has_P", "b1"),
    ("qmin", "float"),
    ("ctrb_tol", "float"),
    ("tol", "float"),
    ("max_iter", "int"),
    ("counts", "i1"),
)
#: A CompiledLaw flattened into one numba-typed tuple (fields: :data:`LAW_FIELDS`).
LawArgs = _record("LawArgs", [name for name, _ in LAW_FIELDS])

_DUMMY_BUF = np.zeros((N_SLOTS, 6, 6))
_DUMMY_L = np.zeros((15, 15))
_DUMMY_X = np.zeros(15)


def law_args(law: CompiledLaw) -> Any:
    """The kernel form of ``law`` (arrays shared, not copied; dummies where a law has no
    SDRE workspace: numba compiles one signature for all laws)."""
    w = law.sdre
    buf, L, x, has_P, qmin = (
        (w.buf, w.L, w.x, w.has_P, w.qmin)
        if w is not None
        else (_DUMMY_BUF, _DUMMY_L, _DUMMY_X, np.zeros(1, dtype=np.bool_), 0.0)
    )
    f = lambda a: np.ascontiguousarray(a, dtype=np.float64)
    return LawArgs(
        int(law.kind),
        f(law.constants),
        law.z,
        f(law.kp),
        f(law.kd),
        f(law.ki),
        f(law.integral_limit),
        bool(law.integral),
        bool(law.feedforward),
        f(law.K),
        buf,
        L,
        x,
        has_P,
        float(qmin),
        float(law.ctrb_tol),
        float(law.tol),
        int(law.max_iter),
        law.counts,
    )


@njit
def integrate_clamped(z, e, dt, limit):
    """z <- clip(z + e dt, -limit, limit), in place (the integral state with anti-windup)."""
    for i in range(3):
        z[i] = min(max(z[i] + e[i] * dt, -limit[i]), limit[i])


@njit
def feedforward_into(k, q, qd, rq, rqd, rqdd, T, u):
    """u = M(q) qdd_r + C(q, qd) qd_r + G(q) - passive(q_r, qd_r) + f_c tanh(qd_r / v_c), the
    feedforward of SDRE and LQR, into ``u`` (3,); ``T`` (N_TERMS,) scratch. The last term
    compensates the Coulomb friction the model knows of (``frictionloss``, zero unless
    motors are modelled), smoothed over v_c = ``FRICTION_SMOOTHING``."""
    terms_into(k, q, qd, T)
    for i in range(3):
        s = T[18 + i]
        for j in range(3):
            s += T[3 * i + j] * rqdd[j] + T[9 + 3 * i + j] * rqd[j]
        s -= cf.passive_entry(k, i, rq[i], rqd[i])
        fc = k[cf.FRIC + i]
        if fc != 0.0:
            s += fc * np.tanh(rqd[i] / FRICTION_SMOOTHING)
        u[i] = s


@_internal
def _riccati_feedback(Kg, z, e, ed, integral, u):
    """u = -K x with x = (z, e, e') (integral) or (e, e')."""
    for i in range(3):
        s = 0.0
        if integral:
            for j in range(3):
                s -= Kg[i, j] * z[j] + Kg[i, 3 + j] * e[j] + Kg[i, 6 + j] * ed[j]
        else:
            for j in range(3):
                s -= Kg[i, j] * e[j] + Kg[i, 3 + j] * ed[j]
        u[i] = s


@_internal
def law_step(law, dt, qm, qdm, rq, rqd, rqdd, T, e, ed, u, uff):
    """One step of ``law`` (:class:`LawArgs`) at the measured state (qm, qdm) and the
    reference (rq, rqd, rqdd): the force into ``u`` (3,). ``T``, ``e``, ``ed``, ``uff`` are
    scratch. Returns 0, or the SDRE kernel's status when it could not certify a gain (the
    caller then hands the step to the controller's Python path; nothing was changed)."""
    k = law.k
    z = law.z
    if law.kind == LAW_PD:  # PD + gravity + spring, the integral updated first
        terms_into(k, qm, qdm, T)
        for i in range(3):
            e[i] = rq[i] - qm[i]
        integrate_clamped(z, e, dt, law.ilim)
        for i in range(3):
            u[i] = (
                law.kp[i] * e[i]
                + law.kd[i] * (rqd[i] - qdm[i])
                + law.ki[i] * z[i]
                + T[18 + i]
                + k[cf.K + i] * (qm[i] - k[cf.QREF + i])
            )
        return 0
    if law.kind == LAW_COMPUTED_TORQUE:
        terms_into(k, qm, qdm, T)
        for i in range(3):
            ei = rq[i] - qm[i]
            z[i] += ei * dt
            e[i] = rqdd[i] + law.kd[i] * (rqd[i] - qdm[i]) + law.kp[i] * ei + law.ki[i] * z[i]
        for i in range(3):
            s = T[18 + i] - T[21 + i]  # G - passive(q, qd)
            for j in range(3):
                s += T[3 * i + j] * e[j] + T[9 + 3 * i + j] * qdm[j]
            u[i] = s
        return 0
    for i in range(3):
        e[i] = qm[i] - rq[i]
        ed[i] = qdm[i] - rqd[i]
    if law.kind == LAW_LQR:
        _riccati_feedback(law.K, z, e, ed, law.integral, u)
    else:  # SDRE, coupled loop
        st, it = sdre_step_call(
            k, qm[1], qdm[0], qdm[1], law.buf, law.L, law.x, law.has_P[0], law.qmin, law.ctrb_tol, law.tol, law.max_iter
        )
        if st != 0:
            return st
        law.counts[COUNT_CALLS] += 1
        law.counts[COUNT_NEWTON] += it
        _riccati_feedback(law.buf[SLOT_K], z, e, ed, law.integral, u)
    if law.integral:  # LQR and SDRE: the integral after the gain
        integrate_clamped(z, e, dt, law.ilim)
    if law.feedforward:
        feedforward_into(k, qm, qdm, rq, rqd, rqdd, T, uff)
        for i in range(3):
            u[i] += uff[i]
    return 0


# law_step holds sdre_step_call's code (the call of the kernel's C function, see _numba.py)
flush_stale_cache(
    [law_step, feedforward_into, integrate_clamped, _riccati_feedback],
    [cf.__file__, _sdre_kernel_file, _numba_file],
    "laws",
)
