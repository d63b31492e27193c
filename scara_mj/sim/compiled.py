"""The compiled closed loop: controller law and MuJoCo step in one numba function.

:class:`scara_mj.sim.core.Simulation` with ``engine="compiled"`` (or ``"auto"``) runs here: per
control step it reads ``qpos``/``qvel`` straight from MuJoCo's ``mjData`` (the arrays the
Python bindings expose are views of it), evaluates the controller's law, saturates, logs
into preallocated arrays and calls MuJoCo's own ``mj_step`` through its C symbol, without
returning to Python. Python takes over only where the compiled code cannot go on:

- at the events of hooks (grasp / release: the hook says when via ``next_time(t)``),
- at an SDRE step whose fast Riccati solve failed a check (scipy's solver then runs in the
  controller, which shares its workspace with this loop),
- on a non-finite force or state, or a physics step MuJoCo reports unstable (its
  instability warnings, read from ``mjData.warning`` after every ``mj_step``; see
  :mod:`scara_mj.sim.instability`): the error and the partial log are raised as in Python.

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

import time
from collections import namedtuple

import numpy as np

from .._numba import flush_stale_cache
from ..control.laws import LAW_PD, CompiledLaw, LawArgs, law_args, law_step
from ..control.laws import __file__ as _laws_file
from ..control.plugin_law import PLUGIN_SIGNATURE, PluginLaw, check_plugin_law
from ..control.plugin_law import __file__ as _plugin_file
from ..control.sdre_kernel import KERNEL_FILE
from ..model.closed_form import N_CONSTANTS
from ..model.closed_form import __file__ as _closed_form_file
from ..plugins import plugin_home, raised_at
from .instability import COUNT as _NWARN
from .instability import warning_address
from .libmujoco import libmujoco_path

__all__ = [
    "AVAILABLE",
    "unavailable_reason",
    "PlantArgs",
    "InputArgs",
    "LogArgs",
    "PluginArgs",
    "run_chunk",
    "run_chunks",
    "run_chunks_serial",
    "observe_many",
    "run_rows",
    "run_rows_packed",
    "CompiledEngine",
    "DirectCall",
    "PackedStep",
    "run_packed",
    "DONE",
    "NEED_PYTHON",
    "BAD_COMMAND",
    "BAD_STATE",
    "UNSTABLE",
    "KERNEL_RAISED",
    "unstable_status",
]

# Why run_chunk stopped
DONE, NEED_PYTHON, BAD_COMMAND, BAD_STATE, UNSTABLE, KERNEL_RAISED = 0, 1, 2, 3, 4, 5
_STATUS_INFO = 2**32  # an UNSTABLE status: (substep * 256 + warning) * 2**32 + lastinfo


def unstable_status(status: int) -> tuple[int, int, int]:
    """(substep, index of the warning from :data:`scara_mj.sim.instability.FIRST`, its
    lastinfo) of the status of an ``UNSTABLE`` stop."""
    high, info = divmod(int(status), _STATUS_INFO)
    substep, warning = divmod(high, 256)
    return substep, warning, info


AVAILABLE = False
_REASON = ""


try:
    import llvmlite.binding as _llvm
    import numba
    from numba import types as _t

    _lib = libmujoco_path()
    if _lib is None:
        raise ImportError("libmujoco not found next to the mujoco package")
    _llvm.load_library_permanently(_lib)
    # mj_step(const mjModel*, mjData*): pointers passed as integers (same ABI on every
    # platform numba targets); resolved by name, so the compiled loop can be cached.
    _mj_step = _t.ExternalFunction("mj_step", _t.void(_t.intp, _t.intp))
    _mj_kinematics = _t.ExternalFunction("mj_kinematics", _t.void(_t.intp, _t.intp))
    # mj_getState / mj_setState(m, d, mjtNum* state, int sig): a simulation's state row in and
    # out of a thread's MjData (what mujoco.batch does, with the laws in the same call)
    _mj_getState = _t.ExternalFunction("mj_getState", _t.void(_t.intp, _t.intp, _t.intp, _t.int32))
    _mj_setState = _t.ExternalFunction("mj_setState", _t.void(_t.intp, _t.intp, _t.intp, _t.int32))
    AVAILABLE = True
except Exception as e:  # pragma: no cover - numba and mujoco are core dependencies
    _REASON = f"{type(e).__name__}: {e}"


def unavailable_reason() -> str:
    """Why the compiled loop is unavailable ('' when it is)."""
    return _REASON


#: The MuJoCo side: model and data pointers, views of qpos, qvel, ctrl and site_xpos (valid
#: while the plant's MjData lives), the tool site, substeps per control step, input limits,
#: the address of the watched span of mjData.warning and its length (warnings).
PlantArgs = namedtuple("PlantArgs", "mptr dptr qpos qvel ctrl site_xpos site nsub lim warn nwarn")
#: Per-step inputs: the reference rows (n, 9) = q, qd, qdd; the noise rows of this chunk
#: (k1 - k0, 6) or (0, 6); the delay ring buffer (d, 3) and its head (1,) int64; forces from
#: outside added to the law's, rows of this chunk (k1 - k0, 3) or (0, 3); whether a law
#: runs (False: the force from outside is the command, as with no controller).
InputArgs = namedtuple("InputArgs", "ref noise delay head force use_law")
#: The log arrays the loop writes (rows k), the counter slots (built-in laws) and the state
#: entries (a plug-in) logged as diagnostics, in that order in ``diag``.
LogArgs = namedtuple("LogArgs", "q qd cmd tau tool saturated qpos diag diag_index state_index")
#: A plug-in law (:class:`scara_mj.control.plugin_law.PluginLaw`): whether it is used, its
#: model constants, parameters and state; ``raised`` (1,): set non-zero (by the
#: ``sys.unraisablehook`` the caller installs) when the kernel raised, for numba's C wrapper
#: of the kernel swallows the exception and returns 0; the kernel itself is passed beside it.
PluginArgs = namedtuple("PluginArgs", "use constants params state raised")


if AVAILABLE:
    _njit = numba.njit(cache=True, fastmath=False)
    _njit_inline = numba.njit(cache=True, fastmath=False, inline="always")

    from numba.extending import intrinsic as _intrinsic

    def _pointer_intrinsic(dtype):
        """An intrinsic: an integer address as a typed pointer (what numba.carray takes)."""

        @_intrinsic
        def as_pointer(typingctx, addr):
            sig = _t.CPointer(dtype)(_t.intp)

            def codegen(context, builder, signature, args):
                return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

            return sig, codegen

        return as_pointer

    _f64_at, _i64_at, _bool_at = (_pointer_intrinsic(x) for x in (_t.float64, _t.int64, _t.boolean))
    _i32_at = _pointer_intrinsic(_t.int32)

    # ---- MuJoCo's instability warnings (scara_mj.sim.instability): mjWarningStat pairs
    # (lastinfo, number) of int32 at plant.warn; armed = (-1, 1); fired = number >= 1 and
    # lastinfo >= 0 (a warning that resets the data clears the others to (0, 0)).
    @_njit_inline
    def _arm(warn, nwarn):
        w = numba.carray(_i32_at(warn), (2 * nwarn,))
        for i in range(nwarn):
            w[2 * i] = -1
            w[2 * i + 1] = 1

    @_njit_inline
    def _fired(warn, nwarn):
        """The index of the first watched warning that fired, or -1."""
        w = numba.carray(_i32_at(warn), (2 * nwarn,))
        for i in range(nwarn):
            if w[2 * i] >= 0 and w[2 * i + 1] >= 1:
                return i
        return -1

    # ---- borrowed views: arrays without numba's reference count ---------------------------------
    # numba counts references to an array's memory with atomic operations each time an array
    # crosses a call (as an argument or inside a namedtuple): measured 115 ns to pass a
    # namedtuple of 10 arrays to a function, 34 ns for the same arrays borrowed. The loop
    # below passes its 30-odd arrays to the law and to _apply at every step, so it borrows
    # them once per call: views of the same memory (numba.carray of the data pointer), with
    # no owner to count. The caller's arrays keep the memory alive for the call's duration.
    def _borrower(at):
        @_njit
        def borrow(a):
            if a.flags.c_contiguous:
                return numba.carray(at(a.ctypes.data), a.shape)
            return a  # (not contiguous: as it is; no array of the loop is, see PackedStep)

        return borrow

    _bf, _bi, _bb = _borrower(_f64_at), _borrower(_i64_at), _borrower(_bool_at)

    @_njit
    def _borrow(plant, law, inputs, log):
        """The loop's arguments with every array borrowed (see above)."""
        return (
            PlantArgs(
                plant.mptr, plant.dptr, _bf(plant.qpos), _bf(plant.qvel), _bf(plant.ctrl), _bf(plant.site_xpos),
                plant.site, plant.nsub, _bf(plant.lim), plant.warn, plant.nwarn,
            ),
            LawArgs(
                law.kind, _bf(law.k), _bf(law.z), _bf(law.kp), _bf(law.kd), _bf(law.ki), _bf(law.ilim), law.integral,
                law.feedforward, _bf(law.K), _bf(law.buf), _bf(law.L), _bf(law.x), _bb(law.has_P), law.qmin,
                law.ctrb_tol, law.tol, law.max_iter, _bi(law.counts),
            ),
            InputArgs(
                _bf(inputs.ref), _bf(inputs.noise), _bf(inputs.delay), _bi(inputs.head), _bf(inputs.force),
                inputs.use_law,
            ),
            LogArgs(
                _bf(log.q), _bf(log.qd), _bf(log.cmd), _bf(log.tau), _bf(log.tool), _bb(log.saturated),
                _bf(log.qpos), _bf(log.diag), _bi(log.diag_index), _bi(log.state_index),
            ),
        )  # fmt: skip

    @_njit
    def _apply(k, plant, inputs, log, q, qd, u, counts, state, tool_known):
        """Log the state and command of step k, delay, saturate and step MuJoCo; returns 0,
        1 if the state became non-finite, 2 + j if MuJoCo reported physics step j of it
        unstable (the steps after it not taken). ``tool_known``: the caller has put this
        state's tool point into site_xpos (mj_kinematics of the same qpos), else it is
        computed here."""
        sat = False
        if not tool_known:
            _mj_kinematics(plant.mptr, plant.dptr)  # site_xpos of this state (as MujocoPlant.tool)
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
        nc = log.diag_index.shape[0]
        for i in range(nc):
            log.diag[k, i] = counts[log.diag_index[i]]
        for i in range(log.state_index.shape[0]):
            log.diag[k, nc + i] = state[log.state_index[i]]
        for j in range(plant.nsub):
            _mj_step(plant.mptr, plant.dptr)
            if _fired(plant.warn, plant.nwarn) >= 0:
                return 2 + j
        qp = plant.qpos
        return 0 if np.isfinite(qp[0] + qp[1] + qp[2]) else 1

    @_njit
    def run_chunk(k0, k1, dt, plant, law, plug, kernel, inputs, log):
        """Steps k0 .. k1-1 of the closed loop (:func:`run_chunk_from`, the tool point computed)."""
        return run_chunk_from(k0, k1, dt, plant, law, plug, kernel, inputs, log, False)

    @_njit
    def run_chunk_from(k0, k1, dt, plant, law, plug, kernel, inputs, log, tool_known):
        """Steps k0 .. k1-1 of the closed loop: measure (plus noise), the law (a built-in's,
        :func:`scara_mj.control.laws.law_step`, or a plug-in's ``kernel`` when ``plug.use``),
        then log, delay, saturate, ``mj_step``.

        Parameters: ``plant`` :data:`PlantArgs`, ``law`` :class:`scara_mj.control.laws.LawArgs`,
        ``plug`` :data:`PluginArgs`, ``kernel`` a first-class function of
        :data:`scara_mj.control.plugin_law.PLUGIN_SIGNATURE`, ``inputs`` :data:`InputArgs`,
        ``log`` :data:`LogArgs`; ``tool_known``: site_xpos already holds the tool point of
        the state at k0 (see :func:`run_rows`). Returns (the step where it stopped, why: DONE,
        NEED_PYTHON, BAD_COMMAND, BAD_STATE, UNSTABLE or KERNEL_RAISED (the plug-in's kernel
        raised at that step: its rows not logged, the step not taken), the law's status at a NEED_PYTHON or
        what MuJoCo reported at an UNSTABLE: see :func:`unstable_status`). MuJoCo's
        instability warnings are armed first (the MjData may be a thread's, last used by
        another simulation)."""
        plant, law, inputs, log = _borrow(plant, law, inputs, log)  # (no reference counts per step)
        _arm(plant.warn, plant.nwarn)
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
        force = inputs.force
        has_force = force.shape[0] > 0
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
            st = 0
            if not inputs.use_law:
                for i in range(3):
                    u[i] = 0.0
            elif kernel is not None and plug.use:  # (None: numba prunes the branch, see run_packed)
                st = kernel(
                    k * dt,
                    dt,
                    qm,
                    qdm,
                    ref[k, 0:3],
                    ref[k, 3:6],
                    ref[k, 6:9],
                    plug.constants,
                    plug.params,
                    plug.state,
                    u,
                )
                if plug.raised[0] != 0.0:  # the step's u is whatever the kernel wrote before raising
                    return k, KERNEL_RAISED, 0
            else:
                st = law_step(law, dt, qm, qdm, ref[k, 0:3], ref[k, 3:6], ref[k, 6:9], T, e, ed, u, uff)
            if st != 0:
                return k, NEED_PYTHON, st
            if has_force:  # the controller's force plus the one from outside, as the Python step
                for i in range(3):
                    u[i] += force[k - k0, i]
            if not np.isfinite(u[0] + u[1] + u[2]):
                for i in range(3):
                    log.cmd[k, i] = u[i]
                return k, BAD_COMMAND, 0
            bad = _apply(k, plant, inputs, log, q, qd, u, law.counts, plug.state, tool_known and k == k0)
            if bad == 1:
                return k, BAD_STATE, 0
            if bad > 1:
                w = _fired(plant.warn, plant.nwarn)
                info = numba.carray(_i32_at(plant.warn), (2 * plant.nwarn,))[2 * w]
                return k, UNSTABLE, ((bad - 2) * 256 + w) * _STATUS_INFO + info
        return k1, DONE, 0

    @numba.njit(cache=True, parallel=True)
    def run_chunks(k0, k1, dt, plants, laws, plug, kernel, inputs, logs, out):
        """:func:`run_chunk` for each simulation i of a batch (typed lists ``plants``,
        ``laws``, ``inputs``, ``logs``; steps ``k0[i]`` .. ``k1[i] - 1``; one plug-in argument
        for all), on numba's threads: ``out[i]`` = (stop, why, status). The GIL is released
        for the whole call; each simulation touches only its own MuJoCo data and arrays."""
        n = np.int64(len(plants))
        for j in numba.prange(n):
            i = np.int64(j)  # prange's index is unsigned; the typed lists take a signed one
            stop, why, status = run_chunk(k0[i], k1[i], dt, plants[i], laws[i], plug, kernel, inputs[i], logs[i])
            out[i, 0] = stop
            out[i, 1] = why
            out[i, 2] = status

    @_njit
    def run_chunks_serial(k0, k1, dt, plants, laws, plug, kernel, inputs, logs, out):
        """:func:`run_chunks` on the calling thread alone (one thread asked for): no thread
        pool is started, so a process forked later (a sweep's worker) does not inherit one,
        which OpenMP does not survive."""
        for i in range(len(plants)):
            stop, why, status = run_chunk(k0[i], k1[i], dt, plants[i], laws[i], plug, kernel, inputs[i], logs[i])
            out[i, 0] = stop
            out[i, 1] = why
            out[i, 2] = status

    @_njit_inline
    def _row_in(pl, row, spec, tool, i):
        """Row ``row`` (a simulation's state) into the thread's MjData ``pl``, with its tool
        point: tool[i] is mj_kinematics of this very state (computed where it was saved, or by
        the plant when the row was loaded), so the first step logs it without a second call
        (the thread's site_xpos belonged to another row)."""
        _mj_setState(pl.mptr, pl.dptr, row.ctypes.data, spec)
        for c in range(3):
            pl.site_xpos[pl.site, c] = tool[i, c]

    @_njit_inline
    def _row_out(pl, row, spec, q, qd, tool, out, i, stop, why, status):
        """The thread's MjData back into ``row``; the new state's q, qd and tool point into
        row i of q, qd, tool; what the chunk said into out[i]."""
        _mj_getState(pl.mptr, pl.dptr, row.ctypes.data, spec)
        _mj_kinematics(pl.mptr, pl.dptr)
        for c in range(3):
            q[i, c] = pl.qpos[c]
            qd[i, c] = pl.qvel[c]
            tool[i, c] = pl.site_xpos[pl.site, c]
        out[i, 0] = stop
        out[i, 1] = why
        out[i, 2] = status

    @numba.njit(cache=True, parallel=True)
    def run_rows(k0, k1, dt, threads, spec, states, laws, plug, kernel, inputs, logs, q, qd, tool, out):
        """:func:`run_chunk` for each simulation i of a batch that shares one model, its state
        a row of ``states`` (n, nstate) (``spec``: mjSTATE_INTEGRATION): loaded into the
        MjData of the thread that runs it (``threads``: one PlantArgs per numba thread), run,
        saved back; then the new state's q, qd and tool point into q, qd, tool (n, 3). One
        MjData a thread stays in cache, where n MjData of their own would not (as
        ``mujoco.batch``); the result is the same to the last bit (a test compares)."""
        n = np.int64(len(laws))
        for j in numba.prange(n):
            i = np.int64(j)
            if k1[i] <= k0[i]:
                continue
            pl = threads[numba.get_thread_id()]
            row = states[i]
            _row_in(pl, row, spec, tool, i)
            stop, why, status = run_chunk_from(k0[i], k1[i], dt, pl, laws[i], plug, kernel, inputs[i], logs[i], True)
            _row_out(pl, row, spec, q, qd, tool, out, i, stop, why, status)

    @numba.njit(cache=True, parallel=True)
    def observe_many(plants, q, qd, tool):
        """The joint state and the tool point now of each plant of a batch, into q, qd,
        tool (n, 3): ``mj_kinematics`` first (as ``MujocoPlant.tool``), on numba's threads."""
        n = np.int64(len(plants))
        for j in numba.prange(n):
            i = np.int64(j)
            pl = plants[i]
            _mj_kinematics(pl.mptr, pl.dptr)
            for c in range(3):
                q[i, c] = pl.qpos[c]
                qd[i, c] = pl.qvel[c]
                tool[i, c] = pl.site_xpos[pl.site, c]

    @numba.cfunc(PLUGIN_SIGNATURE, cache=True)
    def _no_plugin(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):
        """The kernel argument when a built-in law runs (never called then)."""
        return 1

    # ---- one control step through three small arrays (a single environment's step) ----------

    @_njit
    def _f1(a, d, i):
        return numba.carray(_f64_at(a[i]), (d[i, 0],))

    @_njit
    def _f2(a, d, i):
        return numba.carray(_f64_at(a[i]), (d[i, 0], d[i, 1]))

    @_njit
    def _f3(a, d, i):
        return numba.carray(_f64_at(a[i]), (d[i, 0], d[i, 1], d[i, 2]))

    @_njit
    def _i1(a, d, i):
        return numba.carray(_i64_at(a[i]), (d[i, 0],))

    @_njit
    def _b1(a, d, i):
        return numba.carray(_bool_at(a[i]), (d[i, 0],))

    @_njit
    def _unpack(a, d, si, sf):
        """(LawArgs, InputArgs, LogArgs) from the addresses ``a``, shapes ``d`` and scalars of
        :class:`PackedStep`'s arrays (its order; the plant's are the first five)."""
        law = LawArgs(
            si[4], _f1(a, d, 5), _f1(a, d, 6), _f1(a, d, 7), _f1(a, d, 8), _f1(a, d, 9), _f1(a, d, 10),
            si[5] != 0, si[6] != 0, _f2(a, d, 11), _f3(a, d, 12), _f2(a, d, 13), _f1(a, d, 14), _b1(a, d, 15),
            sf[0], sf[1], sf[2], si[7], _i1(a, d, 16),
        )  # fmt: skip
        inputs = InputArgs(_f2(a, d, 17), _f2(a, d, 18), _f2(a, d, 19), _i1(a, d, 20), _f2(a, d, 21), si[8] != 0)
        log = LogArgs(
            _f2(a, d, 22), _f2(a, d, 23), _f2(a, d, 24), _f2(a, d, 25), _f2(a, d, 26), _b1(a, d, 27),
            _f2(a, d, 28), _f2(a, d, 29), _i1(a, d, 30), _i1(a, d, 31),
        )  # fmt: skip
        return law, inputs, log

    @numba.njit(cache=True, parallel=True)
    def run_rows_packed(k0, k1, dt, threads, spec, states, A, D, SI, SF, q, qd, tool, out):
        """:func:`run_rows` with each simulation's law, inputs and log given as the arrays of
        its :class:`PackedStep` (``A`` (n, 33) addresses, ``D`` (n, 33, 3) shapes, ``SI``, ``SF``
        its scalars; a built-in law or none): no typed list to read (numba counts the
        references of every array of a namedtuple it takes from one, about 15 ns each) and
        borrowed arrays throughout. The same steps, the same result to the last bit."""
        n = np.int64(A.shape[0])
        for j in numba.prange(n):
            i = np.int64(j)
            if k1[i] <= k0[i]:
                continue
            pl = threads[numba.get_thread_id()]
            row = states[i]
            _row_in(pl, row, spec, tool, i)
            law, inputs, log = _unpack(A[i], D[i], SI[i], SF[i])
            plug = PluginArgs(False, pl.lim, pl.lim, pl.lim, pl.lim)
            stop, why, status = run_chunk_from(k0[i], k1[i], dt, pl, law, plug, None, inputs, log, True)
            _row_out(pl, row, spec, q, qd, tool, out, i, stop, why, status)

    @_njit
    def run_packed(k, dt, a, d, si, sf):
        """Control step k of :func:`run_chunk` with its arguments rebuilt from the addresses
        ``a`` and shapes ``d`` of the arrays of :class:`PackedStep` (in its order) and the
        scalars ``si`` / ``sf``: a call of 6 arguments instead of 9 namedtuples of 32 arrays
        (numba's unboxing of those cost more than the step's physics). Returns (stop, why,
        status) as :func:`run_chunk`; after a step done, the arm's q, qd and tool point into
        the last array (9,). (The tool point is computed again from the plant's state at the
        start of the step, as in every step: a caller may have changed that state between
        steps.)"""
        plant = PlantArgs(
            si[0], si[1], _f1(a, d, 0), _f1(a, d, 1), _f1(a, d, 2), _f2(a, d, 3), si[2], si[3], _f1(a, d, 4),
            si[9], si[10],
        )  # fmt: skip
        law, inputs, log = _unpack(a, d, si, sf)
        plug = PluginArgs(False, plant.lim, plant.lim, plant.lim, plant.lim)
        # the built-in laws only: no plug-in kernel (None: its branch is pruned at compile time;
        # a first-class function argument cost ~10 us a call to unbox)
        stop, why, status = run_chunk_from(k, k + 1, dt, plant, law, plug, None, inputs, log, False)
        if why == DONE:
            # the state after the step, what an environment observes: q, qd and the tool point
            # (mj_kinematics of the new qpos, as MujocoPlant.tool), in C rather than in three
            # Python calls (~4 us)
            after = _f1(a, d, 32)
            _mj_kinematics(plant.mptr, plant.dptr)
            for i in range(3):
                after[i] = plant.qpos[i]
                after[3 + i] = plant.qvel[i]
                after[6 + i] = plant.site_xpos[plant.site, i]
        return stop, why, status

    # run_chunk calls the law kernels: recompile it when their files change.
    flush_stale_cache(
        [
            run_chunk,
            run_chunk_from,
            _apply,
            run_chunks,
            run_chunks_serial,
            run_rows,
            observe_many,
            run_packed,
            run_rows_packed,
            _unpack,
        ],
        [_laws_file, KERNEL_FILE, _closed_form_file, _plugin_file],
        "compiled",
    )

    _NO_PLUGIN_ARGS = PluginArgs(False, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    _DUMMY_LAW = None
    _PLUGIN_CFUNCS: dict = {}

    from numba.core.types.function_type import CompileResultWAP as _CompileResultWAP

    def _plugin_cfunc(kernel, label: str = "controller"):
        """The plug-in's kernel as a C function of the plug-in signature: the loop calls it
        through a pointer, so the loop itself is compiled once, for every plug-in, and cached.
        The pointer is the C wrapper numba builds beside every compiled function (the
        kernel's own compilation, loaded from its cache): nothing is compiled here."""
        cf = _PLUGIN_CFUNCS.get(kernel)
        if cf is None:
            try:
                cres = kernel.get_compile_result(PLUGIN_SIGNATURE)
            except Exception as e:  # noqa: BLE001 - e.g. a kernel compiled for other signatures only
                raise ValueError(
                    f"controller {label!r}: PluginLaw.kernel cannot be compiled for the plug-in signature "
                    f"(decorate it with scara_mj.control.plugin_law.plugin_kernel): {type(e).__name__}: "
                    f"{' '.join(str(e).split())}"
                ) from None
            if cres.signature != PLUGIN_SIGNATURE:
                raise ValueError(
                    f"controller {label!r}: PluginLaw.kernel is compiled as {cres.signature}; the plug-in "
                    f"signature is {PLUGIN_SIGNATURE} (decorate it with plugin_kernel)"
                )
            cf = _PLUGIN_CFUNCS[kernel] = _CompileResultWAP(cres)
        return cf


def _first_call(label: str, kernel, *args) -> int:
    """``kernel(*args)`` from Python (a plug-in's kernel at the first reference); an exception
    it raises is one line naming the plug-in's file and line."""
    try:
        return kernel(*args)
    except Exception as e:  # noqa: BLE001 - the plug-in's kernel: one line, with its file and line
        raise ValueError(
            f"controller {label!r}: its PluginLaw kernel raised at the first reference: "
            f"{type(e).__name__}: {' '.join(str(e).split())}{raised_at(e, [plugin_home(kernel.py_func)])}"
        ) from e


class DirectCall:
    """A numba function called many times with arguments of unchanging types (the per-step
    call of a vector environment): the first call goes through numba's dispatcher, which
    finds (or compiles) the overload; later calls go straight to that overload's entry point,
    skipping the type dispatch (measured 21 -> 8 us for :func:`run_rows`' 15 arguments, most
    of it numba's pure-Python ``typeof`` of the namedtuple and the C-function arguments).

    The caller promises the types stay those of the first call until it calls
    :meth:`forget` (which it does whenever it rebinds an argument). If the overload cannot
    be found by the arguments' types, every call goes through the dispatcher."""

    def __init__(self, dispatcher):
        self.dispatcher = dispatcher
        self._entry = None

    def forget(self) -> None:
        """The argument types may change: the next call dispatches again."""
        self._entry = None

    def __call__(self, *args):
        if self._entry is not None:
            return self._entry(*args)
        out = self.dispatcher(*args)
        overloads = getattr(self.dispatcher, "overloads", None)  # None: not a numba dispatcher
        cres = overloads.get(tuple(numba.typeof(a) for a in args)) if overloads is not None else None
        self._entry = cres.entry_point if cres is not None else None
        return out


class PackedStep:
    """One control step of a built-in law (or none) through :func:`run_packed`: the arrays of
    the chunk's arguments (plant, law, inputs, log: 32 of them, kept alive here) as their
    addresses and shapes, packed once; each call passes three small arrays and the step.
    Built for steps k of one stretch of a run whose force from outside is written into
    :attr:`force` (the inputs' force rows, (1, 3)) before the call; after a step done,
    ``after`` (9,) holds the arm's q, qd and tool point (m). Refused (ValueError) for a
    plug-in law or an array of another layout (the caller then steps as before)."""

    _KINDS = (
        "f1 f1 f1 f2 f1 f1 f1 f1 f1 f1 f1 f2 f3 f2 f1 b1 i1 f2 f2 f2 i1 f2 f2 f2 f2 f2 f2 b1 f2 f2 i1 i1 "  # the loop's
        "f1"  # the state after the step
    ).split()
    _DTYPES = {"f": np.float64, "i": np.int64, "b": np.bool_}

    def __init__(self, plant, law_a, plug, inputs, log, after):
        if plug.use:
            raise ValueError("a plug-in law steps through run_chunk")
        arrays = (
            plant.qpos, plant.qvel, plant.ctrl, plant.site_xpos, plant.lim,
            law_a.k, law_a.z, law_a.kp, law_a.kd, law_a.ki, law_a.ilim, law_a.K, law_a.buf, law_a.L, law_a.x,
            law_a.has_P, law_a.counts,
            inputs.ref, inputs.noise, inputs.delay, inputs.head, inputs.force,
            log.q, log.qd, log.cmd, log.tau, log.tool, log.saturated, log.qpos, log.diag, log.diag_index,
            log.state_index, after,
        )  # fmt: skip
        if after.shape != (9,):
            raise ValueError(f"after {after.shape}: a packed step writes 9 numbers (q, qd, tool)")
        if inputs.force.shape != (1, 3):
            raise ValueError(f"force rows {inputs.force.shape}: a packed step takes one row (1, 3)")
        for x, kind in zip(arrays, self._KINDS):
            if x.dtype != self._DTYPES[kind[0]] or x.ndim != int(kind[1]) or not x.flags.c_contiguous:
                raise ValueError(f"array {x.dtype} {x.shape}: not the {kind} layout run_packed reads")
        self._keep = (arrays, law_a, plug, inputs, log)
        self.force, self.after = inputs.force, after
        self.a = np.array([x.ctypes.data for x in arrays], dtype=np.int64)
        self.d = np.array([tuple(x.shape) + (0,) * (3 - x.ndim) for x in arrays], dtype=np.int64)
        self.si = np.array(
            [plant.mptr, plant.dptr, plant.site, plant.nsub, law_a.kind, law_a.integral, law_a.feedforward,
             law_a.max_iter, inputs.use_law, plant.warn, plant.nwarn], dtype=np.int64,
        )  # fmt: skip
        self.sf = np.array([law_a.qmin, law_a.ctrb_tol, law_a.tol])
        self._call = DirectCall(run_packed)

    def __call__(self, k: int, dt: float) -> tuple[int, int, int]:
        """Step k; (stop, why, status) as :func:`run_chunk`."""
        return self._call(k, dt, self.a, self.d, self.si, self.sf)


class CompiledEngine:
    """The compiled engine of one run: binds the plant's MuJoCo arrays (its
    :class:`~scara_mj.sim.plants.MujocoHandles`), the reference rows, the delay buffer and the
    recorder's arrays once; :meth:`run` advances chunks of a built-in
    (:class:`~scara_mj.control.laws.CompiledLaw`) or plug-in
    (:class:`~scara_mj.control.plugin_law.PluginLaw`) law."""

    def __init__(self, handles, dt: float, ref: np.ndarray, lim: np.ndarray, delay, head, rec):
        m, d = handles.model, handles.data
        self.dt = float(dt)
        self.plant = PlantArgs(
            m._address,
            d._address,
            d.qpos,
            d.qvel,
            d.ctrl,
            d.site_xpos,
            int(handles.tool_site),
            int(round(dt * handles.physics_rate)),
            np.ascontiguousarray(lim, dtype=np.float64),
            warning_address(d),
            _NWARN,
        )
        self.model = m
        self.ref = np.ascontiguousarray(ref)
        self.delay, self.head = delay, head
        self.rec = rec
        self._empty_noise = np.zeros((0, 6))
        self._empty_force = np.zeros((0, 3))
        self._qpos = rec.qpos if rec.qpos is not None else np.zeros((0, 0))
        self._none = np.zeros(0, dtype=np.int64)
        #: (1,) set non-zero when a plug-in's kernel raised (see :data:`PluginArgs`)
        self.kernel_raised = np.zeros(1)

    def _bind(self, law):
        """(LawArgs, PluginArgs, kernel, LogArgs) of ``law``, built-in or plug-in, or None
        (no controller: a dummy law, not run)."""
        global _DUMMY_LAW
        rec = self.rec
        if _DUMMY_LAW is None:
            _DUMMY_LAW = law_args(CompiledLaw(LAW_PD, np.zeros(N_CONSTANTS), np.zeros(3)))
        plugin = isinstance(law, PluginLaw)
        if law is None:  # nothing to log as diagnostics
            names, law_index, state_index = (), self._none, self._none
        else:
            names, index = law.diag_names, np.ascontiguousarray(law.diag_index, dtype=np.int64)
            # the diagnostics' slots: in the built-in law's counters, or in the plug-in's state
            law_index, state_index = (self._none, index) if plugin else (index, self._none)
        log = LogArgs(
            rec.q,
            rec.qd,
            rec.tau_cmd,
            rec.tau,
            rec.tool,
            rec.saturated,
            self._qpos,
            rec.use_diag_block(names),
            law_index,
            state_index,
        )
        if law is None:
            return _DUMMY_LAW, _NO_PLUGIN_ARGS, _no_plugin, log
        if not plugin:
            return law_args(law), _NO_PLUGIN_ARGS, _no_plugin, log
        plug = PluginArgs(True, law.constants, law.params, law.state, self.kernel_raised)
        return _DUMMY_LAW, plug, _plugin_cfunc(law.kernel), log

    def compile(self, law, label: str = "controller") -> float:
        """Check ``law``, then compile (or load from numba's cache) by a call of zero steps;
        returns the seconds. A plug-in law is first run once on a copy of its state at the
        first reference: it must give 3 finite forces."""
        t0 = time.perf_counter()
        if isinstance(law, PluginLaw):
            check_plugin_law(law, label, N_CONSTANTS)
            _plugin_cfunc(law.kernel, label)
            r = self.ref[0]
            u = np.full(3, np.nan)
            st = _first_call(
                label,
                law.kernel,
                0.0,
                self.dt,
                r[:3].copy(),
                r[3:6].copy(),
                r[:3].copy(),
                r[3:6].copy(),
                r[6:].copy(),
                law.constants,
                law.params,
                law.state.copy(),
                u,
            )
            if st == 0 and not np.all(np.isfinite(u)):
                raise ValueError(
                    f"controller {label!r}: its PluginLaw kernel left u = {u.tolist()} at the first "
                    "reference: it must write 3 finite forces into u (or return a non-zero status)"
                )
        elif law is not None and not isinstance(law, CompiledLaw):
            raise ValueError(
                f"controller {label!r}: compiled_law() returned {type(law).__name__}; expected a "
                "PluginLaw (a plug-in) or a CompiledLaw (the built-ins) or None"
            )
        self.run(0, 0, law, None)
        return time.perf_counter() - t0

    def chunk_args(self, law, noise, force=None):
        """(LawArgs, PluginArgs, kernel, InputArgs, LogArgs) of a chunk with ``law`` (or
        None: no controller), ``noise`` rows and ``force`` rows (or None): what
        :func:`run_chunk` takes beside the plant."""
        inputs = InputArgs(
            self.ref,
            noise if noise is not None else self._empty_noise,
            self.delay,
            self.head,
            force if force is not None else self._empty_force,
            law is not None,
        )
        law_a, plug, kernel, log = self._bind(law)
        return law_a, plug, kernel, inputs, log

    def packed(self, law, force, after) -> PackedStep:
        """A :class:`PackedStep` of ``law`` (or None: no controller) with the force rows
        ``force`` (1, 3), no noise, writing the state after each step into ``after`` (9,)."""
        law_a, plug, _kernel, inputs, log = self.chunk_args(law, None, force)
        return PackedStep(self.plant, law_a, plug, inputs, log, after)

    def run(self, k0: int, k1: int, law, noise, force=None) -> tuple[int, int, int]:
        """Steps k0 .. k1-1 with ``noise`` rows (k1 - k0, 6) or None and ``force`` rows
        (k1 - k0, 3) or None; returns what :func:`run_chunk` returns."""
        law_a, plug, kernel, inputs, log = self.chunk_args(law, noise, force)
        stop, why, status = run_chunk(k0, k1, self.dt, self.plant, law_a, plug, kernel, inputs, log)
        return int(stop), int(why), int(status)
