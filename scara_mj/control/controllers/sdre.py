"""SDRE tracking controller (paper section 5, corrected; docs/design.md, SDRE).

At every control step: build the SDC pair (A(x), B(x)) at the measured state (step 1),
check controllability (step 2), solve the CARE for P (step 3), and apply

    tau = u_ff - K(x) (x - x_ref),   K = R^-1 B^T P                      (steps 5-6)

If (A, B) is not controllable, the last controllable pair is used (steps 7-8) and the
event is counted in the diagnostics. ``structure="coupled"`` (default) is one 6-state loop
on the full model; ``"paper"`` is the paper's two loops (links 1-2, link 3).
``feedforward=False`` gives the paper's law without u_ff (gravity then sags the quill).
``integral=True`` adds the integral of the error to the state (no steady-state error from
an unmodelled payload).
"""

from __future__ import annotations

import numpy as np

from ..laws import (
    COUNT_CALLS,
    COUNT_CARE_FALLBACKS,
    COUNT_NEWTON,
    COUNT_SDRE_FALLBACKS,
    COUNT_UNCONTROLLABLE,
    LAW_SDRE,
    CompiledLaw,
    feedforward_into,
    integrate_clamped,
)
from ..riccati import CareStats, certify_care, solve_care
from ..sdre_kernel import NOT_LOADED, SdreWorkspace, install_kernel, sdc_constants, sdre_gain_into, warm_up
from .base import Controller, LawParameter, as_vector
from .sdc import controllability_ratio, sdc_coupled, sdc_paper, with_integral

__all__ = ["SDREController", "feedforward_torque"]


def feedforward_torque(model, q, qd, ref) -> np.ndarray:
    """u_ff = M(q) qdd_ref + C(q, qd) qd_ref + G(q) - passive(q_ref, qd_ref) + f_c tanh(qd_ref / v_c),
    shape (3,) (:func:`scara_mj.control.laws.feedforward_into`, the kernel the compiled engine
    runs too). ``model``: an :class:`~scara_mj.model.dynamics.AnalyticModel`."""
    f = lambda a: a if type(a) is np.ndarray and a.dtype == np.float64 else np.asarray(a, dtype=np.float64)
    u = np.empty(3)
    feedforward_into(model.constants, f(q), f(qd), f(ref.q), f(ref.qd), f(ref.qdd), np.empty(27), u)
    return u


class SDREController(Controller):
    """SDRE with feedforward.

    Parameters
    ----------
    q_weights : (3,) float
        Q entries on the position errors (1/rad^2, 1/rad^2, 1/m^2).
    v_weights : (3,) float
        Q entries on the velocity errors.
    r_weights : (3,) float
        R entries on the joint forces.
    i_weights : (3,) float
        Q entries on the integral states (with ``integral=True``).
    structure : {"coupled", "paper"}
    feedforward, integral : bool
    solver : {"fast", "newton", "scipy"}
        CARE method. "fast" (default): the compiled kernel of :mod:`scara_mj.control.sdre_kernel`
        (coupled loop, with or without integral; the paper's two loops or a custom SDC
        use "newton"); "newton": numpy
        Newton-Kleinman warm-started from the last P; "scipy": the reference. The fast
        methods check every result and fall back to scipy (counted in the diagnostics).
    ctrb_tol : float
        Threshold of the controllability test of every path (kernel and numpy): a step's SDC
        pair counts as uncontrollable when the Hadamard ratio of its input block B2 = M^-1
        (``|det|`` over the product of column norms, in [0, 1]:
        :func:`~scara_mj.control.controllers.sdc.controllability_ratio`) is at most this; the
        last controllable pair is used then (counted).
    integral_limit : (3,) float
        Clamp of the integral state (anti-windup), rad s, rad s, m s.
    sdc : callable, optional
        ``sdc(model, q, qd) -> (A, B)`` replacing the coupled SDC (for studies and tests).
    """

    # what the compiled law reads: an assignment tells the engine (Controller.law_changed)
    ilim = LawParameter(array=True)
    z = LawParameter(array=True)

    name = "sdre"

    def __init__(
        self,
        q_weights=(9.0, 9.0, 1.0e4),
        v_weights=(0.01, 0.01, 1.0),
        r_weights=(1.0, 1.0, 1.0),
        i_weights=(2000.0, 2000.0, 2.0e5),
        structure: str = "coupled",
        feedforward: bool = True,
        integral: bool = False,
        solver: str = "fast",
        ctrb_tol: float = 1e-9,
        integral_limit=(0.5, 0.5, 0.05),
        sdc=None,
    ):
        self.qw = as_vector("q_weights", q_weights, 3, nonneg=True)
        self.vw = as_vector("v_weights", v_weights, 3, nonneg=True)
        self.rw = as_vector("r_weights", r_weights, 3, positive=True)
        self.iw = as_vector("i_weights", i_weights, 3, nonneg=True)
        self.ilim = as_vector("integral_limit", integral_limit, 3, positive=True)
        if structure not in ("coupled", "paper"):
            raise ValueError(f"structure = {structure!r}: choose 'coupled' or 'paper'")
        if solver not in ("fast", "scipy", "newton"):
            raise ValueError(f"solver = {solver!r}: choose 'fast', 'newton' or 'scipy'")
        if structure == "paper" and sdc is not None:
            raise ValueError("sdc: a custom SDC works with structure='coupled' only")
        if not (0 < ctrb_tol < 1):
            raise ValueError(f"ctrb_tol = {ctrb_tol!r}: must lie in (0, 1)")
        self.structure, self.feedforward, self.integral = structure, bool(feedforward), bool(integral)
        self.solver, self.ctrb_tol, self.sdc = solver, float(ctrb_tol), sdc

    # -- set-up ------------------------------------------------------------------------
    def reset(self, model, dt):
        """Store the model and dt, clear the counters and choose the gain path (the compiled kernel where
        it applies, else numpy)."""
        super().reset(model, dt)
        self.z = np.zeros(3)
        # calls, Newton iterations, CARE fallbacks to scipy, SDRE fallbacks (last pair
        # reused), uncontrollable steps: one array, shared with the compiled loop.
        self.counts = np.zeros(5, dtype=np.int64)
        self.last_K = None
        Q, R = self._weights(np.arange(3))
        kernel = self.solver == "fast" and self.structure == "coupled" and self.sdc is None
        self.path = _KernelGain(self, Q, R, model) if kernel else _NumpyGain(self)

    # Counters (see ``counts``).
    fallbacks = property(lambda self: int(self.counts[COUNT_SDRE_FALLBACKS]))
    uncontrollable_steps = property(lambda self: int(self.counts[COUNT_UNCONTROLLABLE]))

    @property
    def stats(self) -> CareStats:
        """Calls, Newton iterations and CARE fallbacks to scipy so far."""
        c = self.counts
        return CareStats(
            calls=int(c[COUNT_CALLS]), newton_iterations=int(c[COUNT_NEWTON]), fallbacks=int(c[COUNT_CARE_FALLBACKS])
        )

    @property
    def uses_kernel(self) -> bool:
        """Whether the compiled kernel computes the gain (``solver="fast"``, coupled, no
        custom SDC, numba present)."""
        return isinstance(getattr(self, "path", None), _KernelGain)

    _use_kernel = uses_kernel

    @property
    def P(self) -> np.ndarray | None:
        """The coupled loop's last Riccati solution (n, n) (None before the first gain, and
        for the paper's two loops)."""
        return self.path.P

    @property
    def work(self):
        """The kernel's :class:`~scara_mj.control.sdre_kernel.SdreWorkspace` (kernel path only)."""
        return self.path.work

    def _model_changed(self, model, change):
        self.path.rebind(model)

    # The kernel accepts a P whose relative Riccati residual is <= 1e-12 and whose last
    # Newton step changed the gain by <= GAIN_TOL (1e-9) relative: the forward-error
    # estimate, which the residual alone is not on ill-conditioned problems.
    KERNEL_TOL, KERNEL_MAX_ITER = 1e-12, 8

    def solve_reference(self, status: int, where: str = "SDRE") -> None:
        """What the kernel could not do (``status`` of :func:`scara_mj.control.sdre_kernel.sdre_step`),
        in the kernel's workspace: see :meth:`_KernelGain.solve_reference`."""
        self.path.solve_reference(status, where)

    def _weights(self, idx):
        q, v = self.qw[idx], self.vw[idx]
        Q = np.diag(np.concatenate([self.iw[idx], q, v]) if self.integral else np.concatenate([q, v]))
        return Q, np.diag(self.rw[idx])

    def gain(self, q, qd) -> np.ndarray:
        """The SDRE gain K(x) at the measured state, shape (3, 6) (or (3, 9) with the
        integral, columns ordered (z, e, e')); for ``structure="paper"`` block-diagonal."""
        return self.path.gain(np.asarray(q, dtype=np.float64), np.asarray(qd, dtype=np.float64))

    def __call__(self, t, q, qd, ref):
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        e, ed = q - ref.q, qd - ref.qd
        K = self.gain(q, qd)
        self.last_K = K
        if self.integral:
            x = np.concatenate([self.z, e, ed])
            integrate_clamped(self.z, e, self.dt, self.ilim)  # in place: shared with compiled_law
        else:
            x = np.concatenate([e, ed])
        u = -K @ x
        if self.feedforward:
            u = u + feedforward_torque(self.model, q, qd, ref)
        return u

    def compiled_law(self):
        """The law for the compiled loop (:mod:`scara_mj.sim.compiled`), sharing this
        controller's workspace and counters; None unless the kernel path is in use
        (``solver="fast"``, coupled, no custom SDC; with or without integral)."""
        if not self._use_kernel or not self._law_is_unchanged(SDREController, "__call__", "gain", "solve_reference"):
            return None
        w = self.path.work
        return CompiledLaw(
            LAW_SDRE,
            self.path.cst,
            self.z,
            integral_limit=self.ilim,
            integral=self.integral,
            feedforward=self.feedforward,
            sdre=w,
            counts=self.counts,
            ctrb_tol=self.ctrb_tol,
            tol=self.KERNEL_TOL,
            max_iter=self.KERNEL_MAX_ITER,
            diag_names=("sdre_fallbacks", "sdre_uncontrollable", "care_fallbacks"),
            diag_index=np.array([COUNT_SDRE_FALLBACKS, COUNT_UNCONTROLLABLE, COUNT_CARE_FALLBACKS], dtype=np.int64),
        )

    def after_compiled_run(self):
        """Bring ``last_K`` up to date with the kernel's last gain."""
        if self._use_kernel:
            self.last_K = self.path.work.K.copy()

    def diagnostics(self):
        """Counters logged every step: SDRE fallbacks (last controllable pair reused), uncontrollable
        steps, CARE fallbacks to scipy."""
        return {
            "sdre_fallbacks": float(self.fallbacks),
            "sdre_uncontrollable": float(self.uncontrollable_steps),
            "care_fallbacks": float(self.counts[COUNT_CARE_FALLBACKS]),
        }


class _KernelGain:
    """The gain by the compiled kernel (coupled loop, with or without integral): one call per
    step on a persistent workspace shared with the compiled engine."""

    def __init__(self, ctrl: SDREController, Q, R, model):
        warm_up()
        # The kernel requested, not awaited: a first run compiles it in a child process while
        # the engine compiles here; gain() or the engine installs it before calling it.
        self.ctrl, self.work = ctrl, SdreWorkspace(Q, R, wait=False)
        self._installed = False
        w = self.work
        self._cfg = np.array([w.qmin, ctrl.ctrb_tol, ctrl.KERNEL_TOL, float(ctrl.KERNEL_MAX_ITER)])
        self.rebind(model)

    @property
    def P(self):
        return self.work.P if self.work.has_P[0] else None

    def rebind(self, model):
        self.cst = sdc_constants(model)
        w = self.work
        # Bound once (the gain runs every control step): all of the kernel's arguments but the state.
        self._args = (self.cst, w.buf, w.L, w.x, w.has_P, self._cfg, self.ctrl.counts)

    def gain(self, q, qd):
        if not self._installed:
            install_kernel(self.work.n)
            self._installed = True
        K = np.empty((3, self.work.n))
        status = sdre_gain_into(q, qd, K, *self._args)
        if status != 0:
            self.ctrl.solve_reference(
                status,
                where=f"SDRE at theta2 = {float(q[1]):.6g} rad, "
                f"theta1' = {float(qd[0]):.6g}, theta2' = {float(qd[1]):.6g} rad/s",
            )
            K[:] = self.work.K
        return K

    def solve_reference(self, status: int, where: str) -> None:
        """Solve the CARE with scipy at the pair in the workspace (or, if that pair is not
        controllable, at the last controllable one), certify it (Newton refinement to the same
        gain bound, :func:`scara_mj.control.riccati.certify_care`) and store P and K there.
        Counted. Raises :class:`~scara_mj.control.riccati.RiccatiError` (naming ``where``: the
        state) when even that gain cannot be certified."""
        w, counts = self.work, self.ctrl.counts
        if status == NOT_LOADED:  # (a workspace installs the kernel: not reached)
            raise RuntimeError("SDRE: the compiled kernel is not installed (sdre_kernel.install_kernel)")
        if status == 1:
            counts[COUNT_UNCONTROLLABLE] += 1
            last = w.last_controllable
            if last is None:
                raise ValueError(
                    "SDRE: the SDC pair is not controllable at the first step (loop coupled) "
                    "and no earlier controllable pair exists"
                )
            counts[COUNT_SDRE_FALLBACKS] += 1
            A, B = w.pair_at(self.cst, last)
            if self.ctrl.integral:
                A, B = with_integral(A, B)
        else:
            A, B = w.A.copy(), w.B.copy()
            if status != 6:
                counts[COUNT_CARE_FALLBACKS] += 1
        P, _ = certify_care(A, B, w.Q, w.R, solve_care(A, B, w.Q, w.R, method="scipy"), where=where)
        w.set_P(P)
        w.K[:] = w.Rinv @ B.T @ P


class _NumpyGain:
    """The gain in numpy (the paper's two loops, a custom SDC, ``solver="newton"`` or
    ``"scipy"``): the same controllability measure and fallback rule as the kernel."""

    def __init__(self, ctrl: SDREController):
        self.ctrl = ctrl
        self._last: dict = {}  # loop -> last controllable (A, B)
        self._P: dict = {}  # loop -> last P (warm start)
        self._stats = CareStats()

    P = property(lambda self: self._P.get("coupled"))
    work = None

    def rebind(self, model):
        pass  # the pair is built from ctrl.model at every step

    def _gain(self, loop, A, B, idx, q, qd):
        c = self.ctrl
        if c.integral:
            A, B = with_integral(A, B)
        if controllability_ratio(A, B) > c.ctrb_tol:
            self._last[loop] = (A, B)
        else:
            c.counts[COUNT_UNCONTROLLABLE] += 1
            if loop not in self._last:
                raise ValueError(
                    f"SDRE: the SDC pair is not controllable at the first step "
                    f"(loop {loop}) and no earlier controllable pair exists"
                )
            c.counts[COUNT_SDRE_FALLBACKS] += 1
            A, B = self._last[loop]
        Q, R = c._weights(idx)
        method = "newton" if c.solver == "fast" else c.solver
        before = (self._stats.calls, self._stats.newton_iterations, self._stats.fallbacks)
        P = solve_care(
            A,
            B,
            Q,
            R,
            method=method,
            P0=self._P.get(loop),
            stats=self._stats,
            where=f"SDRE loop {loop} at q = {np.round(q, 6).tolist()}, qd = {np.round(qd, 6).tolist()}",
        )
        c.counts[COUNT_CALLS] += self._stats.calls - before[0]
        c.counts[COUNT_NEWTON] += self._stats.newton_iterations - before[1]
        c.counts[COUNT_CARE_FALLBACKS] += self._stats.fallbacks - before[2]
        self._P[loop] = P
        return np.linalg.solve(R, B.T @ P)

    def gain(self, q, qd):
        c = self.ctrl
        if c.structure == "coupled":
            A, B = (c.sdc or sdc_coupled)(c.model, q, qd)
            return self._gain("coupled", A, B, np.arange(3), q, qd)
        (A12, B12), (A3, B3) = sdc_paper(c.model, q, qd)
        K12 = self._gain("links12", A12, B12, np.array([0, 1]), q, qd)
        K3 = self._gain("link3", A3, B3, np.array([2]), q, qd)
        k = 3 if c.integral else 2
        K = np.zeros((3, 3 * k))
        # Scatter the per-loop gains (columns: [z], e, e' per joint block) into the 3-joint layout.
        for rows, Kl, joints in ((slice(0, 2), K12, [0, 1]), (slice(2, 3), K3, [2])):
            nj = len(joints)
            for b in range(k):
                for jj, j in enumerate(joints):
                    K[rows, b * 3 + j] = Kl[:, b * nj + jj]
        return K

    def solve_reference(self, status, where):  # pragma: no cover - the kernel's only
        raise RuntimeError("solve_reference: only the kernel path hands steps back")
