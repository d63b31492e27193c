"""The compiled closed loop: controller law and MuJoCo step in one numba function.

:func:`scara_mj.sim.simulate` with ``engine="compiled"`` (or ``"auto"``) runs here: per
control step it reads ``qpos``/``qvel`` straight from MuJoCo's ``mjData`` (the arrays the
Python bindings expose are views of it), evaluates the controller's law, saturates, logs
into preallocated arrays and calls MuJoCo's own ``mj_step`` through its C symbol, without
returning to Python. Python takes over only where the compiled code cannot go on:

- at the events of hooks (grasp / release: the hook says when via ``next_time(t)``),
- at an SDRE step whose fast Riccati solve failed a check (scipy's solver then runs in the
  controller, which shares its workspace with this loop),
- on a non-finite force or state (the error and the partial log are raised as in Python).

Which controllers: a controller offers a compiled law through ``compiled_law()`` returning
a :class:`CompiledLaw` (the built-in PD+gravity, computed torque, LQR and the coupled SDRE,
each with or without integral action, do). Its Python ``__call__`` stays the reference: the
tests run both
engines on the same runs and compare the logs.

The physics is MuJoCo's: ``mj_step`` is called with the model and data pointers of the
:class:`mujoco.MjModel` / :class:`mujoco.MjData` the plant holds, exactly as the bindings'
``mujoco.mj_step`` does (the tests check the two give identical states). One difference:
a fatal MuJoCo error (``mju_error``: a broken model, the arena out of memory; not a
warning such as an unstable step, which MuJoCo only records) cannot become a Python
exception across the compiled frame and ends the process; ``engine="python"`` turns it
into ``mujoco.FatalError`` for debugging.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["AVAILABLE", "CompiledLaw", "LAW_PD", "LAW_COMPUTED_TORQUE", "LAW_LQR", "LAW_SDRE",
           "unavailable_reason", "run_chunk", "DONE", "NEED_PYTHON", "BAD_COMMAND", "BAD_STATE"]

LAW_PD, LAW_COMPUTED_TORQUE, LAW_LQR, LAW_SDRE = 0, 1, 2, 3
DONE, NEED_PYTHON, BAD_COMMAND, BAD_STATE = 0, 1, 2, 3

AVAILABLE = False
_REASON = ""


def _find_libmujoco() -> str | None:
    import mujoco

    here = os.path.dirname(mujoco.__file__)
    for pat in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        hits = sorted(glob.glob(os.path.join(here, pat)))
        if hits:
            return hits[0]
    return None


try:
    import llvmlite.binding as _llvm
    import numba
    from numba import types as _t

    _lib = _find_libmujoco()
    if _lib is None:
        raise ImportError("libmujoco not found next to the mujoco package")
    _llvm.load_library_permanently(_lib)
    # mj_step(const mjModel*, mjData*): pointers passed as integers (same ABI on every
    # platform numba targets); resolved by name, so the compiled loop can be cached.
    _mj_step = _t.ExternalFunction("mj_step", _t.void(_t.intp, _t.intp))
    _mj_kinematics = _t.ExternalFunction("mj_kinematics", _t.void(_t.intp, _t.intp))
    AVAILABLE = True
except Exception as e:  # pragma: no cover - numba and mujoco are core dependencies
    _REASON = f"{type(e).__name__}: {e}"


def unavailable_reason() -> str:
    return _REASON


@dataclass
class CompiledLaw:
    """A controller's law in the form the compiled loop evaluates.

    Arrays are *shared* with the controller (integral state, SDRE workspace and counters),
    so the compiled loop and the controller's Python ``__call__`` can take turns.

    kind : one of ``LAW_PD``, ``LAW_COMPUTED_TORQUE``, ``LAW_LQR``, ``LAW_SDRE``
    gains : (12,) float
        PD: kp, kd, ki, integral limit; computed torque: Kp, Kd, Ki, -; LQR and SDRE: integral
        limit, then [3] = 1 with integral, [4] = 1 with feedforward.
    z : (3,) float, the integral state (updated in place)
    model : (23,) float, ``AnalyticModel._packed`` (20) then ``frictionloss`` (3)
    K : (3, 9) float, LQR gain (columns z, e, e' with integral, else e, e' in the first 6)
    sdre : :class:`scara_mj.fast_sdre.SdreWorkspace` or None; ``sdre_cst`` its model
        constants; ``counts`` (5,) int64: calls, Newton iterations, CARE fallbacks, SDRE
        fallbacks, uncontrollable steps
    diag_names, diag_index : the counters logged every step as diagnostics (the names the
        controller's ``diagnostics()`` uses)
    """

    kind: int
    gains: np.ndarray
    z: np.ndarray
    model: np.ndarray
    K: np.ndarray = field(default_factory=lambda: np.zeros((3, 9)))
    sdre: object = None
    sdre_cst: np.ndarray = field(default_factory=lambda: np.zeros(11))
    counts: np.ndarray = field(default_factory=lambda: np.zeros(5, dtype=np.int64))
    ctrb_tol: float = 1e-9
    tol: float = 1e-12
    max_iter: int = 8
    diag_names: tuple = ()
    diag_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def pack_model(model) -> np.ndarray:
    """(23,) float: the packed closed-form constants and the Coulomb friction levels."""
    fc = getattr(model.params, "frictionloss", (0.0, 0.0, 0.0))
    return np.concatenate([model._packed, np.asarray(fc, float)])


_DUMMY_BUF = np.zeros((12, 6, 6))
_DUMMY_L = np.zeros((15, 15))
_DUMMY_X = np.zeros(15)
_DUMMY_HAS = np.zeros(1, dtype=np.bool_)


def law_arrays(law: CompiledLaw):
    """The SDRE arrays of a law (dummies for the others): numba needs one signature."""
    if law.sdre is None:
        return _DUMMY_BUF, _DUMMY_L, _DUMMY_X, _DUMMY_HAS, 0.0
    w = law.sdre
    return w.buf, w.L, w.x, w.has_P, w.qmin


if AVAILABLE:
    # M, C, G and passive forces: the same fused closed form as AnalyticModel.terms, into a
    # (27,) buffer T: M row-major at T[0:9], C at T[9:18], G at T[18:21], passive T[21:24].
    from .fast_sdre import model_terms_kernel, sdre_step

    _njit = numba.njit(cache=True, fastmath=False)

    @_njit
    def _feedforward(mdl, q, qd, rq, rqd, rqdd, T, u):
        """u = M(q) qdd_r + C(q, qd) qd_r + G(q) - passive(q_r, qd_r) + f_c tanh(qd_r / 1e-3)
        (:func:`scara_mj.controllers.sdre.feedforward_torque`)."""
        model_terms_kernel(mdl, q, qd, T)
        for i in range(3):
            s = T[18 + i]
            for j in range(3):
                s += T[3 * i + j] * rqdd[j] + T[9 + 3 * i + j] * rqd[j]
            s += mdl[9 + i] * (rq[i] - mdl[12 + i]) + mdl[15 + i] * rqd[i]   # - passive
            if mdl[20 + i] != 0.0:
                s += mdl[20 + i] * np.tanh(rqd[i] / 1e-3)
            u[i] = s

    @_njit
    def run_chunk(k0, k1, dt, nsub, mptr, dptr, qpos, qvel, ctrl, site_xpos, site,
                  ref, lim, noise, delay, head,
                  kind, gains, z, mdl, Kg, cst, buf, L, x, has_P, qmin, ctrb_tol, tol, max_iter, counts, diag_idx,
                  log_q, log_qd, log_cmd, log_tau, log_tool, log_sat, log_qpos, log_diag, out_status):
        """Steps k0 .. k1-1 of the loop; returns the step where it stopped and why (DONE,
        NEED_PYTHON, BAD_COMMAND, BAD_STATE). ``ref`` (n, 9): q, qd, qdd of the reference
        per step; ``noise`` (k1 - k0, 6) or (0, 6); ``delay`` (d, 3) ring buffer of
        commands with head ``head[0]`` (d = 0: none); ``out_status[0]`` the SDRE status."""
        q = np.empty(3)
        qd = np.empty(3)
        qm = np.empty(3)
        qdm = np.empty(3)
        e = np.empty(3)
        ed = np.empty(3)
        u = np.empty(3)
        uff = np.empty(3)
        T = np.empty(27)
        nd = delay.shape[0]
        has_noise = noise.shape[0] > 0
        keep_qpos = log_qpos.shape[0] > 0
        nq = log_qpos.shape[1]
        for k in range(k0, k1):
            for i in range(3):
                q[i] = qpos[i]
                qd[i] = qvel[i]
                qm[i] = q[i]
                qdm[i] = qd[i]
            if has_noise:
                for i in range(3):
                    qm[i] += noise[k - k0, i]
                    qdm[i] += noise[k - k0, 3 + i]
            rq = ref[k, 0:3]
            rqd = ref[k, 3:6]
            rqdd = ref[k, 6:9]
            # ---- the law ------------------------------------------------------------
            if kind == 0:      # PD + gravity + spring, integral updated first
                model_terms_kernel(mdl, qm, qdm, T)
                for i in range(3):
                    ei = rq[i] - qm[i]
                    zi = z[i] + ei * dt
                    zi = min(max(zi, -gains[9 + i]), gains[9 + i])
                    z[i] = zi
                    u[i] = (gains[i] * ei + gains[3 + i] * (rqd[i] - qdm[i]) + gains[6 + i] * zi + T[18 + i]
                            + mdl[9 + i] * (qm[i] - mdl[12 + i]))
            elif kind == 1:    # computed torque
                model_terms_kernel(mdl, qm, qdm, T)
                for i in range(3):
                    ei = rq[i] - qm[i]
                    z[i] += ei * dt
                    e[i] = rqdd[i] + gains[3 + i] * (rqd[i] - qdm[i]) + gains[i] * ei + gains[6 + i] * z[i]
                for i in range(3):
                    s = T[18 + i] - T[21 + i]                 # G - passive(q, qd)
                    for j in range(3):
                        s += T[3 * i + j] * e[j] + T[9 + 3 * i + j] * qdm[j]
                    u[i] = s
            elif kind == 2:    # LQR: fixed gain, integral after the gain
                for i in range(3):
                    e[i] = qm[i] - rq[i]
                    ed[i] = qdm[i] - rqd[i]
                integral = gains[3] == 1.0
                for i in range(3):
                    s = 0.0
                    if integral:
                        for j in range(3):
                            s -= Kg[i, j] * z[j] + Kg[i, 3 + j] * e[j] + Kg[i, 6 + j] * ed[j]
                    else:
                        for j in range(3):
                            s -= Kg[i, j] * e[j] + Kg[i, 3 + j] * ed[j]
                    u[i] = s
                if integral:
                    for i in range(3):
                        z[i] = min(max(z[i] + e[i] * dt, -gains[i]), gains[i])
                if gains[4] == 1.0:
                    _feedforward(mdl, qm, qdm, rq, rqd, rqdd, T, uff)
                    for i in range(3):
                        u[i] += uff[i]
            else:              # SDRE, coupled loop
                st, it, _ = sdre_step(cst, qm[1], qdm[0], qdm[1], buf, L, x, has_P[0], qmin, ctrb_tol,
                                      tol, max_iter)
                if st != 0:
                    out_status[0] = st
                    return k, 1
                counts[0] += 1
                counts[1] += it
                Kd = buf[6]
                if gains[3] == 1.0:      # integral states first: x = (z, e, e'), z after the gain
                    for i in range(3):
                        s = 0.0
                        for j in range(3):
                            s -= (Kd[i, j] * z[j] + Kd[i, 3 + j] * (qm[j] - rq[j])
                                  + Kd[i, 6 + j] * (qdm[j] - rqd[j]))
                        u[i] = s
                    for i in range(3):
                        z[i] = min(max(z[i] + (qm[i] - rq[i]) * dt, -gains[i]), gains[i])
                else:
                    for i in range(3):
                        s = 0.0
                        for j in range(3):
                            s -= Kd[i, j] * (qm[j] - rq[j]) + Kd[i, 3 + j] * (qdm[j] - rqd[j])
                        u[i] = s
                if gains[4] == 1.0:
                    _feedforward(mdl, qm, qdm, rq, rqd, rqdd, T, uff)
                    for i in range(3):
                        u[i] += uff[i]
            # ---- checks, delay, saturation, log, physics ---------------------------
            if not np.isfinite(u[0] + u[1] + u[2]):
                for i in range(3):
                    log_cmd[k, i] = u[i]
                return k, 2
            sat = False
            _mj_kinematics(mptr, dptr)      # site_xpos of this state (as MujocoPlant.tool)
            for i in range(3):
                log_q[k, i] = q[i]
                log_qd[k, i] = qd[i]
                log_cmd[k, i] = u[i]
                log_tool[k, i] = site_xpos[site, i]
                if abs(u[i]) > lim[i]:
                    sat = True
            if nd > 0:
                h = head[0]
                for i in range(3):
                    c = delay[h, i]
                    delay[h, i] = u[i]
                    u[i] = c
                head[0] = (h + 1) % nd
            for i in range(3):
                a = min(max(u[i], -lim[i]), lim[i])
                log_tau[k, i] = a
                ctrl[i] = a
            log_sat[k] = sat
            if keep_qpos:
                for i in range(nq):
                    log_qpos[k, i] = qpos[i]
            for i in range(diag_idx.shape[0]):
                log_diag[k, i] = counts[diag_idx[i]]
            for _ in range(nsub):
                _mj_step(mptr, dptr)
            if not np.isfinite(qpos[0] + qpos[1] + qpos[2]):
                return k, 3
        return k1, 0

    def _flush_if_dependencies_changed(dispatchers, deps) -> None:
        """numba's cache of a function is keyed by its own file only: ``run_chunk`` compiled
        with an older ``fast_sdre.py`` inside would load unchanged after that file changed.
        Keep a stamp of the dependencies next to the cache and flush when it differs."""
        try:
            stamp = ";".join(f"{p.name}:{p.stat().st_mtime_ns}:{p.stat().st_size}" for p in deps)
            marker = Path(dispatchers[0]._cache._cache_path) / "fastloop.deps"
            old = marker.read_text() if marker.exists() else None
            if old != stamp:
                for d in dispatchers:
                    d._cache.flush()
                marker.write_text(stamp)
        except (OSError, AttributeError):   # unwritable cache or another numba: compile as usual
            pass

    from . import fast_sdre as _fs

    _flush_if_dependencies_changed([run_chunk], [Path(_fs.__file__)])
