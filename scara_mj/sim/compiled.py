"""The compiled closed loop: controller law and MuJoCo step in one numba function.

:class:`scara_mj.sim.core.Simulation` with ``engine="compiled"`` (or ``"auto"``) runs here: per
control step it reads ``qpos``/``qvel`` straight from MuJoCo's ``mjData`` (the arrays the
Python bindings expose are views of it), evaluates the controller's law, saturates, logs
into preallocated arrays and calls MuJoCo's own ``mj_step`` through its C symbol, without
returning to Python. Python takes over only where the compiled code cannot go on:

- at the events of hooks (grasp / release: the hook says when via ``next_time(t)``),
- at an SDRE step whose fast Riccati solve failed a check (scipy's solver then runs in the
  controller, which shares its workspace with this loop),
- on a non-finite force or state (the error and the partial log are raised as in Python).

Which controllers: a controller offers a compiled law through ``compiled_law()`` returning
a :class:`scara_mj.control.laws.CompiledLaw`, data the controller owns (the built-in
PD+gravity, computed torque, LQR and the coupled SDRE, each with or without integral
action, do); the law itself is evaluated by :func:`scara_mj.control.laws.law_step`. This
module adds only what belongs to the simulation: delay, saturation, the log and MuJoCo's
step. The controllers' Python ``__call__`` stays the reference: the tests run both engines
on the same runs and compare the logs.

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
import time
from collections import namedtuple

import mujoco
import numpy as np

from .._numba import flush_stale_cache
from ..control.laws import CompiledLaw, law_args, law_step
from ..control.sdre_kernel import KERNEL_FILE
from ..model.closed_form import __file__ as _closed_form_file
from ..control.laws import __file__ as _laws_file

__all__ = ["AVAILABLE", "unavailable_reason", "PlantArgs", "InputArgs", "LogArgs", "run_chunk", "CompiledEngine",
           "DONE", "NEED_PYTHON", "BAD_COMMAND", "BAD_STATE"]

# Why run_chunk stopped
DONE, NEED_PYTHON, BAD_COMMAND, BAD_STATE = 0, 1, 2, 3

AVAILABLE = False
_REASON = ""


def _find_libmujoco() -> str | None:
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


#: The MuJoCo side: model and data pointers, views of qpos, qvel, ctrl and site_xpos (valid
#: while the plant's MjData lives), the tool site, substeps per control step, input limits.
PlantArgs = namedtuple("PlantArgs", "mptr dptr qpos qvel ctrl site_xpos site nsub lim")
#: Per-step inputs: the reference rows (n, 9) = q, qd, qdd; the noise rows of this chunk
#: (k1 - k0, 6) or (0, 6); the delay ring buffer (d, 3) and its head (1,) int64.
InputArgs = namedtuple("InputArgs", "ref noise delay head")
#: The log arrays the loop writes (rows k), and the counter slots logged as diagnostics.
LogArgs = namedtuple("LogArgs", "q qd cmd tau tool saturated qpos diag diag_index")


if AVAILABLE:
    _njit = numba.njit(cache=True, fastmath=False)

    @_njit
    def _apply(k, plant, inputs, log, q, qd, u, counts):
        """Log the state and command of step k, delay, saturate and step MuJoCo; returns
        False if the state became non-finite."""
        sat = False
        _mj_kinematics(plant.mptr, plant.dptr)      # site_xpos of this state (as MujocoPlant.tool)
        lim = plant.lim
        for i in range(3):
            log.q[k, i] = q[i]
            log.qd[k, i] = qd[i]
            log.cmd[k, i] = u[i]
            log.tool[k, i] = plant.site_xpos[plant.site, i]
            if abs(u[i]) > lim[i]:
                sat = True
        delay = inputs.delay
        nd = delay.shape[0]
        if nd > 0:
            h = inputs.head[0]
            for i in range(3):
                c = delay[h, i]
                delay[h, i] = u[i]
                u[i] = c
            inputs.head[0] = (h + 1) % nd
        for i in range(3):
            a = min(max(u[i], -lim[i]), lim[i])
            log.tau[k, i] = a
            plant.ctrl[i] = a
        log.saturated[k] = sat
        if log.qpos.shape[0] > 0:
            for i in range(log.qpos.shape[1]):
                log.qpos[k, i] = plant.qpos[i]
        for i in range(log.diag_index.shape[0]):
            log.diag[k, i] = counts[log.diag_index[i]]
        for _ in range(plant.nsub):
            _mj_step(plant.mptr, plant.dptr)
        qp = plant.qpos
        return np.isfinite(qp[0] + qp[1] + qp[2])

    @_njit
    def run_chunk(k0, k1, dt, plant, law, inputs, log):
        """Steps k0 .. k1-1 of the closed loop: measure (plus noise), the law
        (:func:`scara_mj.control.laws.law_step`), then log, delay, saturate, ``mj_step``.

        Parameters: ``plant`` :data:`PlantArgs`, ``law`` :class:`scara_mj.control.laws.LawArgs`,
        ``inputs`` :data:`InputArgs`, ``log`` :data:`LogArgs`. Returns (the step where it
        stopped, why: DONE, NEED_PYTHON, BAD_COMMAND or BAD_STATE, the SDRE kernel's status
        at a NEED_PYTHON)."""
        q = np.empty(3)
        qd = np.empty(3)
        qm = np.empty(3)
        qdm = np.empty(3)
        e = np.empty(3)
        ed = np.empty(3)
        u = np.empty(3)
        uff = np.empty(3)
        T = np.empty(27)
        noise = inputs.noise
        has_noise = noise.shape[0] > 0
        for k in range(k0, k1):
            for i in range(3):
                q[i] = plant.qpos[i]
                qd[i] = plant.qvel[i]
                qm[i] = q[i]
                qdm[i] = qd[i]
            if has_noise:
                for i in range(3):
                    qm[i] += noise[k - k0, i]
                    qdm[i] += noise[k - k0, 3 + i]
            ref = inputs.ref
            st = law_step(law, dt, qm, qdm, ref[k, 0:3], ref[k, 3:6], ref[k, 6:9], T, e, ed, u, uff)
            if st != 0:
                return k, NEED_PYTHON, st
            if not np.isfinite(u[0] + u[1] + u[2]):
                for i in range(3):
                    log.cmd[k, i] = u[i]
                return k, BAD_COMMAND, 0
            if not _apply(k, plant, inputs, log, q, qd, u, law.counts):
                return k, BAD_STATE, 0
        return k1, DONE, 0

    # run_chunk calls the law kernels: recompile it when their files change.
    flush_stale_cache([run_chunk, _apply], [_laws_file, KERNEL_FILE, _closed_form_file], "compiled")


class CompiledEngine:
    """The compiled engine of one run: binds the plant's MuJoCo arrays, the reference rows,
    the delay buffer and the recorder's arrays once; :meth:`run` advances chunks."""

    def __init__(self, plant, dt: float, ref: np.ndarray, lim: np.ndarray, delay, head, rec):
        m, d = plant.m, plant.d
        self.dt = float(dt)
        self.plant = PlantArgs(m._address, d._address, d.qpos, d.qvel, d.ctrl, d.site_xpos, int(plant.site),
                               int(round(dt * plant.physics_rate)), np.ascontiguousarray(lim, dtype=np.float64))
        self.ref = np.ascontiguousarray(ref)
        self.delay, self.head = delay, head
        self.rec = rec
        self._empty_noise = np.zeros((0, 6))
        self._qpos = rec.qpos if rec.qpos is not None else np.zeros((0, 0))

    def _log_args(self, law: CompiledLaw) -> tuple:
        rec = self.rec
        return LogArgs(rec.q, rec.qd, rec.tau_cmd, rec.tau, rec.tool, rec.saturated, self._qpos,
                       rec.use_diag_block(law.diag_names), np.ascontiguousarray(law.diag_index, dtype=np.int64))

    def compile(self, law: CompiledLaw) -> float:
        """Compile (or load from numba's cache) by a call of zero steps; returns the seconds."""
        t0 = time.perf_counter()
        self.run(0, 0, law, None)
        return time.perf_counter() - t0

    def run(self, k0: int, k1: int, law: CompiledLaw, noise) -> tuple[int, int, int]:
        """Steps k0 .. k1-1 with ``noise`` rows (k1 - k0, 6) or None; returns what
        :func:`run_chunk` returns."""
        inputs = InputArgs(self.ref, noise if noise is not None else self._empty_noise, self.delay, self.head)
        stop, why, status = run_chunk(k0, k1, self.dt, self.plant, law_args(law), inputs, self._log_args(law))
        return int(stop), int(why), int(status)
