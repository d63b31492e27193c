"""The compiled step: the closed loop of N slots advanced in one numba call.

Per control step of a slot the kernel reads ``qpos``/``qvel`` straight from MuJoCo's
``mjData``, adds the sensor noise, evaluates the law (a built-in's,
:func:`scara_mj.control.laws.law_step`, or a plug-in's kernel), adds the force from outside,
logs, delays, saturates and calls MuJoCo's own ``mj_step`` through its C symbol, without
returning to Python. It stops early where only Python can go on: a law that hands the step
back (an SDRE gain it could not certify), a non-finite command or state, a physics step
MuJoCo reports unstable (its instability warnings, read from ``mjData.warning`` after every
``mj_step``; :mod:`scara_mj.sim.instability`), a plug-in kernel that raised.

Two entry points, the same function over the slots: :func:`advance` on numba's threads (the
GIL released; each slot touches only its own arrays and MjData) and :func:`advance_serial`
on the calling thread (no thread pool is started, so a process forked later, a sweep's
worker, does not inherit one, which OpenMP does not survive). Their arguments:

``kernel``
    None (the built-in laws; numba prunes the plug-in branch) or a plug-in's C function of
    :data:`scara_mj.control.plugin_law.PLUGIN_SIGNATURE`.
``ctl`` (n, 5) int64
    Per slot: the first step, the step to stop before (equal: the slot is not advanced),
    and written back: the step where it stopped, why (:data:`DONE`, ...), a status.
``A, D, SI, SF``
    The packed slots (:class:`scara_mj.sim.engine.layout.SlotTable`): rows 0 .. n-1, then,
    with state rows, one row per numba thread holding that thread's MjData (plant fields).
``obs`` (n, 9) float64
    Written after each slot's stretch: the arm's q, qd and tool point (m) then. With state
    rows it is also read: the tool point of the state row (computed where the row was
    saved), so the first step logs it without a second ``mj_kinematics``.
``states`` (n, nstate) float64
    Empty second dimension: each slot steps its own MjData. Otherwise every slot runs one
    model and its state (mjSTATE_INTEGRATION) is a row here, loaded into the running
    thread's MjData for its stretch and saved back, as ``mujoco.batch`` does: one MjData a
    thread stays in cache, where n MjData of their own would not; the result is the same to
    the last bit (a test compares).

The physics is MuJoCo's: ``mj_step`` with the pointers of the plant's ``MjModel`` /
``MjData``, as the bindings' ``mujoco.mj_step`` (the tests check the two give identical
states). One difference: a fatal MuJoCo error (``mju_error``: a broken model, the arena
out of memory; not an instability warning, which MuJoCo only records) cannot become a
Python exception across the compiled frame and ends the process; ``engine="python"`` turns
it into ``mujoco.FatalError`` for debugging.
"""

from __future__ import annotations

import llvmlite.binding as _llvm
import numba
import numpy as np
from numba import types as _t
from numba.core.types.function_type import CompileResultWAP as _CompileResultWAP

from ..._numba import __file__ as _numba_file
from ..._numba import flush_stale_cache, njit, njit_inline, njit_internal
from ...control.laws import __file__ as _laws_file
from ...control.laws import law_step
from ...control.plugin_law import PLUGIN_SIGNATURE
from ...control.plugin_law import __file__ as _plugin_file
from ...control.sdre_kernel import KERNEL_FILE
from ...model.closed_form import __file__ as _closed_form_file
from ..libmujoco import libmujoco_path
from ._unpack import __file__ as _unpack_file
from ._unpack import unpack, unpack_plant
from .layout import __file__ as _layout_file
from .pointers import __file__ as _pointers_file
from .pointers import i32_at

__all__ = [
    "advance",
    "advance_serial",
    "DONE",
    "NEED_PYTHON",
    "BAD_COMMAND",
    "BAD_STATE",
    "UNSTABLE",
    "KERNEL_RAISED",
    "K0",
    "K1",
    "STOP",
    "WHY",
    "STATUS",
    "unstable_status",
    "plugin_cfunc",
]

#: Why a slot stopped (``ctl[i, WHY]``)
DONE, NEED_PYTHON, BAD_COMMAND, BAD_STATE, UNSTABLE, KERNEL_RAISED = 0, 1, 2, 3, 4, 5
#: The columns of ``ctl``
K0, K1, STOP, WHY, STATUS = 0, 1, 2, 3, 4
_STATUS_INFO = 2**32  # an UNSTABLE status: (substep * 256 + warning) * 2**32 + lastinfo


def unstable_status(status: int) -> tuple[int, int, int]:
    """(substep, index of the warning from :data:`scara_mj.sim.instability.FIRST`, its
    lastinfo) of the status of an ``UNSTABLE`` stop."""
    high, info = divmod(int(status), _STATUS_INFO)
    substep, warning = divmod(high, 256)
    return substep, warning, info


_lib = libmujoco_path()
if _lib is None:  # pragma: no cover - the mujoco wheel ships it
    raise ImportError("the compiled engine needs libmujoco next to the mujoco package; none was found")
_llvm.load_library_permanently(_lib)
# mj_step(const mjModel*, mjData*): pointers passed as integers (the same ABI on every
# platform numba targets); resolved by name, so the compiled loop can be cached.
_mj_step = _t.ExternalFunction("mj_step", _t.void(_t.intp, _t.intp))
_mj_kinematics = _t.ExternalFunction("mj_kinematics", _t.void(_t.intp, _t.intp))
# mj_getState / mj_setState(m, d, mjtNum* state, int sig): a slot's state row in and out of
# a thread's MjData (what mujoco.batch does, with the laws in the same call)
_mj_getState = _t.ExternalFunction("mj_getState", _t.void(_t.intp, _t.intp, _t.intp, _t.int32))
_mj_setState = _t.ExternalFunction("mj_setState", _t.void(_t.intp, _t.intp, _t.intp, _t.int32))


# ---- MuJoCo's instability warnings (scara_mj.sim.instability): mjWarningStat pairs
# (lastinfo, number) of int32 at plant.warn; armed = (-1, 1); fired = number >= 1 and
# lastinfo >= 0 (a warning that resets the data clears the others to (0, 0)).
@njit_inline
def _arm(warn, nwarn):
    w = numba.carray(i32_at(warn), (2 * nwarn,))
    for i in range(nwarn):
        w[2 * i] = -1
        w[2 * i + 1] = 1


@njit_inline
def _fired(warn, nwarn):
    """The index of the first watched warning that fired, or -1."""
    w = numba.carray(i32_at(warn), (2 * nwarn,))
    for i in range(nwarn):
        if w[2 * i] >= 0 and w[2 * i + 1] >= 1:
            return i
    return -1


@njit_internal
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


@njit_internal
def run_steps(k0, k1, dt, plant, law, plug, kernel, inputs, log, tool_known):
    """Steps k0 .. k1-1 of one slot: measure (plus this stretch's noise rows, row k - k0),
    the law (the plug-in's ``kernel`` when it is not None, else :func:`law_step`), plus the
    force from outside, then log, delay, saturate, ``mj_step``. ``tool_known``: site_xpos
    already holds the tool point of the state at k0. Returns (the step where it stopped, why,
    the law's status at a NEED_PYTHON or what MuJoCo reported at an UNSTABLE: see
    :func:`unstable_status`). MuJoCo's instability warnings are armed first (the MjData may
    be a thread's, last used by another slot)."""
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
    ref = inputs.ref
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
        st = 0
        if not inputs.use_law:
            for i in range(3):
                u[i] = 0.0
        elif kernel is not None:  # (a type, not a value: numba compiles one branch or the other)
            st = kernel(
                k * dt, dt, qm, qdm, ref[k, 0:3], ref[k, 3:6], ref[k, 6:9], plug.constants, plug.params, plug.state, u
            )
            if plug.raised[0] != 0.0:  # the step's u is whatever the kernel wrote before raising
                return k, KERNEL_RAISED, 0
        else:
            st = law_step(law, dt, qm, qdm, ref[k, 0:3], ref[k, 3:6], ref[k, 6:9], T, e, ed, u, uff)
        if st != 0:
            return k, NEED_PYTHON, st
        if has_force:  # the controller's force plus the one from outside, as the Python step
            for i in range(3):
                u[i] += force[0, i]
        if not np.isfinite(u[0] + u[1] + u[2]):
            for i in range(3):
                log.cmd[k, i] = u[i]
            return k, BAD_COMMAND, 0
        bad = _apply(k, plant, inputs, log, q, qd, u, law.counts, plug.state, tool_known and k == k0)
        if bad == 1:
            return k, BAD_STATE, 0
        if bad > 1:
            w = _fired(plant.warn, plant.nwarn)
            info = numba.carray(i32_at(plant.warn), (2 * plant.nwarn,))[2 * w]
            return k, UNSTABLE, ((bad - 2) * 256 + w) * _STATUS_INFO + info
    return k1, DONE, 0


@njit_inline
def _advance_slot(i, thread, kernel, ctl, A, D, SI, SF, obs, states):
    """Slot i's stretch ctl[i, K0] .. ctl[i, K1] - 1 (run on numba thread ``thread``)."""
    k0 = ctl[i, K0]
    k1 = ctl[i, K1]
    if k1 <= k0:
        return
    plant, law, plug, inputs, log, slot = unpack(A[i], D[i], SI[i], SF[i])
    rows = states.shape[1] > 0
    if rows:
        t = ctl.shape[0] + thread
        plant = unpack_plant(A[t], D[t], SI[t], SF[t])
        _mj_setState(plant.mptr, plant.dptr, states[i].ctypes.data, slot.spec)
        for c in range(3):
            plant.site_xpos[plant.site, c] = obs[i, 6 + c]
    stop, why, status = run_steps(k0, k1, slot.dt, plant, law, plug, kernel, inputs, log, rows)
    if rows:
        _mj_getState(plant.mptr, plant.dptr, states[i].ctypes.data, slot.spec)
    # the state now, what an environment observes: q, qd and the tool point (mj_kinematics of
    # the new qpos, as MujocoPlant.tool)
    _mj_kinematics(plant.mptr, plant.dptr)
    for c in range(3):
        obs[i, c] = plant.qpos[c]
        obs[i, 3 + c] = plant.qvel[c]
        obs[i, 6 + c] = plant.site_xpos[plant.site, c]
    ctl[i, STOP] = stop
    ctl[i, WHY] = why
    ctl[i, STATUS] = status


@numba.njit(cache=True, parallel=True)
def advance(kernel, ctl, A, D, SI, SF, obs, states):
    """Every slot's stretch (see the module's text), on numba's threads."""
    n = np.int64(ctl.shape[0])
    for j in numba.prange(n):
        _advance_slot(np.int64(j), numba.get_thread_id(), kernel, ctl, A, D, SI, SF, obs, states)


@njit
def advance_serial(kernel, ctl, A, D, SI, SF, obs, states):
    """:func:`advance` on the calling thread alone."""
    for i in range(ctl.shape[0]):
        _advance_slot(i, 0, kernel, ctl, A, D, SI, SF, obs, states)


# The loop calls the laws' kernels (the SDRE one by address, see _numba.py) and the generated
# unpack: recompile it when their files change.
flush_stale_cache(
    [advance, advance_serial, run_steps, _apply, unpack, unpack_plant],
    [_laws_file, KERNEL_FILE, _closed_form_file, _plugin_file, _unpack_file, _layout_file, _pointers_file, _numba_file],
    "engine",
)

_PLUGIN_CFUNCS: dict = {}


def plugin_cfunc(kernel, label: str = "controller"):
    """The plug-in's kernel as a C function of the plug-in signature: the loop calls it
    through a pointer, so the loop itself is compiled once, for every plug-in, and cached.
    The pointer is the C wrapper numba builds beside every compiled function (the kernel's
    own compilation, loaded from its cache): nothing is compiled here.

    Raises
    ------
    ValueError
        The kernel cannot be compiled for, or was compiled for another than, the plug-in
        signature (naming the controller).
    """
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
