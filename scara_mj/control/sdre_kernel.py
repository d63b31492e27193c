"""Fast SDRE gain for the coupled 6-state SCARA loop: one compiled call per control step.

The kernel (numba, ``cache=True``) fuses what a step needs:

1. the SDC pair at the measured state from the packed constants of
   :mod:`scara_mj.model.closed_form` (A = [[0, I], [-M^-1 K, -M^-1 (C + D)]], B = [0; M^-1]),
2. the controllability test of the paper's step 2: for this structure the controllability
   matrix contains ``[[0, M^-1], [M^-1, *]]``, so (A, B) is controllable exactly when the input
   block B2 = M^-1 is non-singular; the test is the Hadamard ratio of B2 (``|det|`` over the
   product of its column norms, in [0, 1]) against ``ctrb_tol``, the same measure as the
   numpy path (:func:`scara_mj.control.controllers.sdc.controllability_ratio`),
3. Newton-Kleinman iterations warm-started from the polynomial extrapolation of the last
   steps' P (up to the cubic through four; the order that predicted the last solution best,
   so that noisy measurements fall back to lower orders; along a smooth motion one Newton
   step then lands within the gain tolerance; the last P alone when that start fails or has
   no predecessor), each a
   symmetric Lyapunov solve reduced by the SDC's structure to 15 unknowns (:func:`lyap_structured`);
   iterations stop once the last one changed the gain by at most ``GAIN_TOL`` (the size of a
   further Newton correction: the forward-error estimate) and the relative residual is
   below ``tol``,
4. the checks on the result: relative Riccati residual <= ``tol``, P positive definite
   (Cholesky), A - BK Hurwitz (a Lyapunov certificate from the residual; when it does not
   apply, a Lyapunov equation solved for the closed loop).

No array is allocated per call: :class:`SdreWorkspace` holds the weights, the warm start
and scratch, and the compiled engine (:mod:`scara_mj.sim.engine`) calls the
kernel on the same buffers as the Python controller. Compiled code calls it through
:func:`sdre_step_call`: the kernel is a C function of each size (6, 9 states), compiled once
per size in use, its callers hold only the call (see :class:`scara_mj._numba.AddressCall`).

When a check fails (or there is no warm start) the caller falls back to scipy's solver and
counts it. The same algorithm in numpy is :func:`scara_mj.control.riccati.solve_care` with
``method="newton"``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types as _nt

from .._numba import AddressCall, flush_stale_cache, request_install
from .._numba import __file__ as _numba_file
from .._numba import njit as _njit
from .._numba import njit_inline as _inline
from .._numba import njit_internal as _internal
from ..model import closed_form as cf
from ..model.closed_form import coriolis_entries, mass_entries
from .riccati import GAIN_TOL, register_structured_solver

__all__ = [
    "SdreWorkspace",
    "sdc_constants",
    "sdre_step",
    "sdre_step_call",
    "install_kernel",
    "request_kernel",
    "sdre_gain_into",
    "GAIN_TOL",
    "COUNT_CALLS",
    "COUNT_NEWTON",
    "COUNT_CARE_FALLBACKS",
    "COUNT_SDRE_FALLBACKS",
    "COUNT_UNCONTROLLABLE",
    "sdre_gains_along",
    "newton_certified",
    "lyap_structured",
    "lyap_structured_integral",
    "sdc_kernel",
    "warm_up",
    "SLOTS",
    "sdc_structured",
    "solve_sdc_care",
    "SLOT_Q",
    "SLOT_R",
    "SLOT_RINV",
    "SLOT_P",
    "SLOT_A",
    "SLOT_B",
    "SLOT_K",
]


@_njit
def sdc_kernel(k, t2, w1, w2, A, B):
    """Fill A (6, 6) and B (6, 3) of the coupled SDC in place from the packed model
    constants ``k`` (:mod:`scara_mj.model.closed_form`) at theta2 = ``t2`` and joint
    velocities ``w1``, ``w2``; return (det of the hinge block of M, the product of its column
    norms): their ratio is the Hadamard ratio of the input block B2 = M^-1
    (:func:`scara_mj.control.controllers.sdc.controllability_ratio`, the measure ``ctrb_tol``
    bounds in every path).

    A = [[0, I], [-M^-1 K_s, -M^-1 (C + D)]], B = [0; M^-1], with M and C from the closed
    form (K_s and D diagonal). A singular M gives (0, 1), A and B untouched."""
    M11, M12, M22, M33 = mass_entries(k, t2)
    det = M11 * M22 - M12 * M12
    if det == 0.0 or M33 == 0.0:
        # M singular (degenerate constants): ratio 0, uncontrollable; A and B not filled. (No
        # division by zero: the kernel's C function could not raise it.)
        return 0.0, 1.0
    i11, i12, i22 = M22 / det, -M12 / det, M11 / det
    i33 = 1.0 / M33
    c11, c12, c21 = coriolis_entries(k, t2, w1, w2)
    Kd0, Kd1, Kd2 = k[cf.K], k[cf.K + 1], k[cf.K + 2]
    # C + D
    C11, C12, C21, C22 = c11 + k[cf.DAMP], c12, c21, k[cf.DAMP + 1]
    A[:, :] = 0.0
    B[:, :] = 0.0
    for i in range(3):
        A[i, 3 + i] = 1.0
    # -M^-1 Ks (diagonal Ks)
    A[3, 0] = -i11 * Kd0
    A[3, 1] = -i12 * Kd1
    A[4, 0] = -i12 * Kd0
    A[4, 1] = -i22 * Kd1
    A[5, 2] = -i33 * Kd2
    # -M^-1 (C + D)
    A[3, 3] = -(i11 * C11 + i12 * C21)
    A[3, 4] = -(i11 * C12 + i12 * C22)
    A[4, 3] = -(i12 * C11 + i22 * C21)
    A[4, 4] = -(i12 * C12 + i22 * C22)
    A[5, 5] = -i33 * k[cf.DAMP + 2]
    B[3, 0] = i11
    B[3, 1] = i12
    B[4, 0] = i12
    B[4, 1] = i22
    B[5, 2] = i33
    return det, math.sqrt((M11 * M11 + M12 * M12) * (M12 * M12 + M22 * M22))


@_internal
def _solve_n(L, x, m):
    """Gaussian elimination with partial pivoting on the leading m x m block of ``L`` (the
    structured Lyapunov solves' 15 and 24 unknowns); x overwritten. False if singular."""
    for c in range(m):
        p = c
        big = abs(L[c, c])
        for r in range(c + 1, m):
            if abs(L[r, c]) > big:
                big = abs(L[r, c])
                p = r
        if big == 0.0:
            return False
        if p != c:
            for k in range(c, m):
                L[c, k], L[p, k] = L[p, k], L[c, k]
            x[c], x[p] = x[p], x[c]
        inv = 1.0 / L[c, c]
        for r in range(c + 1, m):
            f = L[r, c] * inv
            if f != 0.0:
                for k in range(c + 1, m):
                    L[r, k] -= f * L[c, k]
                x[r] -= f * x[c]
    for c in range(m - 1, -1, -1):
        s = x[c]
        for k in range(c + 1, m):
            s -= L[c, k] * x[k]
        x[c] = s / L[c, c]
    return True


# --------------------------------------------------------------------------------------
# The allocation-free SDRE step
# --------------------------------------------------------------------------------------
def _sym_index(n):
    idx = np.empty((n, n), dtype=np.int64)
    c = 0
    for i in range(n):
        for j in range(i, n):
            idx[i, j] = c
            idx[j, i] = c
            c += 1
    return idx


# Slots of SdreWorkspace.buf, a (12, n, n) array: one buffer, so a call passes few arguments.
# _S row 0: (theta2, theta1', theta2', 1) of the last controllable state; _S[1, 0]: how many
# of _H1, _H2, _H3 hold the P accepted at the 1, 2, 3 calls before the warm start's, _S[1, 1]:
# the order of the extrapolation that predicted the last solution best (0: none yet; see
# newton_certified);
# _P0 the warm start kept while Newton runs (restored into _P on failure). The public names (SLOT_*) are what
# other modules read, e.g. the compiled loop reads the gain at buf[SLOT_K].
KERNEL_FILE = __file__
SLOTS = ("Q", "R", "Rinv", "P", "A", "B", "K", "T", "AK", "W", "S", "P0", "K0", "H1", "H2", "H3")
_Q, _R, _RINV, _P, _A, _B, _K, _T, _AK, _W, _S, _P0, _K0, _H1, _H2, _H3 = range(16)
N_SLOTS = len(SLOTS)
# Slots of an SDRE controller's counters (int64, shared with the compiled engine): calls,
# Newton iterations, CARE fallbacks to scipy, SDRE fallbacks (last controllable pair
# reused), uncontrollable steps.
COUNT_CALLS, COUNT_NEWTON, COUNT_CARE_FALLBACKS, COUNT_SDRE_FALLBACKS, COUNT_UNCONTROLLABLE = range(5)
# GAIN_TOL: the forward-error bound every CARE path applies, defined with the generic solvers
# (:mod:`scara_mj.control.riccati`); the kernel's Newton stops on it too.
SLOT_Q, SLOT_R, SLOT_RINV, SLOT_P, SLOT_A, SLOT_B, SLOT_K = _Q, _R, _RINV, _P, _A, _B, _K
# Status codes of sdre_step (NOT_LOADED: of sdre_step_call only)
OK, UNCONTROLLABLE, LYAP_SINGULAR, RESIDUAL, NOT_SPD, NOT_HURWITZ, NO_WARM_START, NOT_CERTIFIED, NOT_LOADED = range(9)


_IDX3 = _sym_index(3)  # (a, b) -> unknown of a symmetric 3 x 3 block


@_njit
def lyap_structured(Ak, W, L, x, X):
    """Symmetric X (6, 6) with Ak^T X + X Ak = -W, for Ak = [[0, I], [F1, F2]] (any closed
    loop A - BK of this SDC: A's first block row is [0, I] and B's is 0). Returns False if
    the system is singular.

    With X = [[X11, X12], [X12^T, X22]] the block equations are

        (1,1)  F1^T X12^T + X12 F1                = -W11
        (1,2)  X11 + F1^T X22 + X12 F2            = -W12
        (2,2)  X12 + X12^T + F2^T X22 + X22 F2    = -W22

    so X11 follows from (1,2) once X12 (9 unknowns) and X22 (6) are known; the symmetry of
    that X11 gives 3 equations, (1,1) and (2,2) six each: 15 unknowns instead of the 21 of
    the plain symmetric Kronecker form (a third of the elimination work).
    Unknowns: u[3a + b] = X12[a, b], u[9 + IDX3[a, b]] = X22[a, b]. ``L`` (>= 15 x 15) and
    ``x`` (>= 15) are scratch.
    """
    L[:15, :15] = 0.0
    r = 0
    for a in range(3):
        for b in range(a, 3):
            # (1,1)[a, b]: sum_k F1[k, a] X12[b, k] + X12[a, k] F1[k, b] = -W11[a, b]
            for k in range(3):
                L[r, 3 * b + k] += Ak[3 + k, a]
                L[r, 3 * a + k] += Ak[3 + k, b]
            x[r] = -W[a, b]
            r += 1
    for a in range(3):
        for b in range(a, 3):
            # (2,2)[a, b]: X12[a, b] + X12[b, a] + sum_k F2[k, a] X22[k, b] + X22[a, k] F2[k, b]
            L[r, 3 * a + b] += 1.0
            L[r, 3 * b + a] += 1.0
            for k in range(3):
                L[r, 9 + _IDX3[k, b]] += Ak[3 + k, 3 + a]
                L[r, 9 + _IDX3[a, k]] += Ak[3 + k, 3 + b]
            x[r] = -W[3 + a, 3 + b]
            r += 1
    for a in range(3):
        for b in range(a + 1, 3):
            # S = -W12 - F1^T X22 - X12 F2 symmetric: S[a, b] - S[b, a] = 0
            for k in range(3):
                L[r, 9 + _IDX3[k, b]] -= Ak[3 + k, a]
                L[r, 9 + _IDX3[k, a]] += Ak[3 + k, b]
                L[r, 3 * a + k] -= Ak[3 + k, 3 + b]
                L[r, 3 * b + k] += Ak[3 + k, 3 + a]
            x[r] = W[a, 3 + b] - W[b, 3 + a]
            r += 1
    if not _solve_n(L, x, 15):
        return False
    for a in range(3):
        for b in range(3):
            X[a, 3 + b] = x[3 * a + b]
            X[3 + b, a] = x[3 * a + b]
            X[3 + a, 3 + b] = x[9 + _IDX3[a, b]]
    for a in range(3):
        for b in range(a, 3):
            s = -W[a, 3 + b]
            for k in range(3):
                s -= Ak[3 + k, a] * X[3 + k, 3 + b] + X[a, 3 + k] * Ak[3 + k, 3 + b]
            X[a, b] = s
            X[b, a] = s
    return True


@_njit
def lyap_structured_integral(Ak, W, L, x, X):
    """Symmetric X (9, 9) with Ak^T X + X Ak = -W for the SDC with integral states,
    Ak = [[0, I, 0], [0, 0, I], [G0, G1, G2]] (state z, e, e'). Returns False if singular.

    With X = [X_ij] (3 x 3 blocks, i, j = 0..2) the block equations (i, j) give

        (0,1)  X00 = -W01 - G0^T X21 - X02 G1
        (0,2)  X01 = -W02 - G0^T X22 - X02 G2
        (1,2)  X11 = -W12 - X02 - G1^T X22 - X12 G2

    and the rest, (0,0) G0^T X20 + X02 G0 = -W00, (1,1) X01 + X10 + G1^T X21 + X12 G1 = -W11,
    (2,2) X12 + X21 + G2^T X22 + X22 G2 = -W22, and the symmetry of X00 and X11, are 24
    equations in the 24 unknowns X02 (9), X12 (9), X22 (6) (45 in the plain symmetric form).
    Unknowns: u[3a + b] = X02[a, b], u[9 + 3a + b] = X12[a, b], u[18 + IDX3[a, b]] = X22[a, b].
    """
    L[:24, :24] = 0.0
    r = 0
    for a in range(3):  # (0,0)
        for b in range(a, 3):
            for k in range(3):
                L[r, 3 * b + k] += Ak[6 + k, a]
                L[r, 3 * a + k] += Ak[6 + k, b]
            x[r] = -W[a, b]
            r += 1
    for a in range(3):  # (1,1), X01 and X10 substituted
        for b in range(a, 3):
            for k in range(3):
                L[r, 18 + _IDX3[k, b]] -= Ak[6 + k, a]  # G0[k, a]
                L[r, 18 + _IDX3[k, a]] -= Ak[6 + k, b]
                L[r, 3 * a + k] -= Ak[6 + k, 6 + b]  # G2[k, b]
                L[r, 3 * b + k] -= Ak[6 + k, 6 + a]
                L[r, 9 + 3 * b + k] += Ak[6 + k, 3 + a]  # G1[k, a]
                L[r, 9 + 3 * a + k] += Ak[6 + k, 3 + b]
            x[r] = -W[3 + a, 3 + b] + W[a, 6 + b] + W[b, 6 + a]
            r += 1
    for a in range(3):  # (2,2)
        for b in range(a, 3):
            L[r, 9 + 3 * a + b] += 1.0
            L[r, 9 + 3 * b + a] += 1.0
            for k in range(3):
                L[r, 18 + _IDX3[k, b]] += Ak[6 + k, 6 + a]
                L[r, 18 + _IDX3[a, k]] += Ak[6 + k, 6 + b]
            x[r] = -W[6 + a, 6 + b]
            r += 1
    for a in range(3):  # X00 symmetric
        for b in range(a + 1, 3):
            for k in range(3):
                L[r, 9 + 3 * b + k] -= Ak[6 + k, a]
                L[r, 3 * a + k] -= Ak[6 + k, 3 + b]
                L[r, 9 + 3 * a + k] += Ak[6 + k, b]
                L[r, 3 * b + k] += Ak[6 + k, 3 + a]
            x[r] = W[a, 3 + b] - W[b, 3 + a]
            r += 1
    for a in range(3):  # X11 symmetric
        for b in range(a + 1, 3):
            L[r, 3 * a + b] -= 1.0
            L[r, 3 * b + a] += 1.0
            for k in range(3):
                L[r, 18 + _IDX3[k, b]] -= Ak[6 + k, 3 + a]
                L[r, 18 + _IDX3[k, a]] += Ak[6 + k, 3 + b]
                L[r, 9 + 3 * a + k] -= Ak[6 + k, 6 + b]
                L[r, 9 + 3 * b + k] += Ak[6 + k, 6 + a]
            x[r] = W[3 + a, 6 + b] - W[3 + b, 6 + a]
            r += 1
    if not _solve_n(L, x, 24):
        return False
    for a in range(3):
        for b in range(3):
            X[a, 6 + b] = x[3 * a + b]
            X[6 + b, a] = x[3 * a + b]
            X[3 + a, 6 + b] = x[9 + 3 * a + b]
            X[6 + b, 3 + a] = x[9 + 3 * a + b]
            X[6 + a, 6 + b] = x[18 + _IDX3[a, b]]
    for a in range(3):
        for b in range(3):
            s01 = -W[a, 6 + b]
            for k in range(3):
                s01 -= Ak[6 + k, a] * X[6 + k, 6 + b] + X[a, 6 + k] * Ak[6 + k, 6 + b]
            X[a, 3 + b] = s01
            X[3 + b, a] = s01
    for a in range(3):
        for b in range(a, 3):
            s00 = -W[a, 3 + b]
            s11 = -W[3 + a, 6 + b] - X[a, 6 + b]
            for k in range(3):
                s00 -= Ak[6 + k, a] * X[6 + k, 3 + b] + X[a, 6 + k] * Ak[6 + k, 3 + b]
                s11 -= Ak[6 + k, 3 + a] * X[6 + k, 6 + b] + X[3 + a, 6 + k] * Ak[6 + k, 6 + b]
            X[a, b] = s00
            X[b, a] = s00
            X[3 + a, 3 + b] = s11
            X[3 + b, 3 + a] = s11
    return True


# The kernel calls the two structured solvers through C functions (AddressCall, as its own
# callers call it), each compiled when a workspace of its size is first made
# (install_kernel): a run with 6 states never compiles the 9-state solver, and the kernel's
# own C function holds neither. Their C signature: (Ak, W, X, n, L, L rows, L columns, x,
# len(x)) -> 1 solved, 0 singular (or not installed: the caller then falls back).
def _lyap6_c(Ak, W, X, n, L, mL, nL, x, mx):
    """:func:`lyap_structured` as a C function."""
    solved = lyap_structured(
        numba.carray(Ak, (n, n)),
        numba.carray(W, (n, n)),
        numba.carray(L, (mL, nL)),
        numba.carray(x, (mx,)),
        numba.carray(X, (n, n)),
    )
    return 1 if solved else 0


def _lyap9_c(Ak, W, X, n, L, mL, nL, x, mx):
    """:func:`lyap_structured_integral` as a C function."""
    solved = lyap_structured_integral(
        numba.carray(Ak, (n, n)),
        numba.carray(W, (n, n)),
        numba.carray(L, (mL, nL)),
        numba.carray(x, (mx,)),
        numba.carray(X, (n, n)),
    )
    return 1 if solved else 0


_f8, _i8, _f8p = _nt.float64, _nt.int64, _nt.CPointer(_nt.float64)
_LYAP_SIG = _i8(_f8p, _f8p, _f8p, _i8, _f8p, _i8, _i8, _f8p, _i8)
_LYAP6 = AddressCall("scara_mj_lyap_structured", _lyap6_c, _LYAP_SIG, missing=0)
_LYAP9 = AddressCall("scara_mj_lyap_structured_integral", _lyap9_c, _LYAP_SIG, missing=0)
_lyap6_call, _lyap9_call = _LYAP6.call, _LYAP9.call


@_internal
def _lyap(Ak, W, L, x, X, n):
    """Ak^T X + X Ak = -W by the structured solver of size ``n`` (6: :func:`lyap_structured`,
    9: :func:`lyap_structured_integral`), through its C function; False if singular."""
    args = (Ak, W, X, n, L, L.shape[0], L.shape[1], x, x.shape[0])
    return (_lyap6_call(args) if n == 6 else _lyap9_call(args)) != 0


# The gain, residual and Newton step, for n states. The kernel's C function of each size calls
# them with n a constant: numba then compiles a copy for that n (the argument typed as the
# literal value), where LLVM unrolls the loops (one copy for any n cost a tenth more per gain).
@_internal
def _gain_only_n(buf, n):
    """From P: T = B^T P (rows 0-2) and K = R^-1 T."""
    P, B, Rinv, K, T = buf[_P], buf[_B], buf[_RINV], buf[_K], buf[_T]
    for i in range(3):
        for j in range(n):
            s = 0.0
            for k in range(n - 3, n):  # B = [0; M^-1]: only the last 3 rows are non-zero
                s += B[k, i] * P[k, j]
            T[i, j] = s
    for i in range(3):
        for j in range(n):
            K[i, j] = Rinv[i, 0] * T[0, j] + Rinv[i, 1] * T[1, j] + Rinv[i, 2] * T[2, j]


@_internal
def _gain_and_residual_n(buf, n):
    """From P: T = B^T P (rows 0-2), K = R^-1 T, and the Riccati residual
    Res = A^T P + P A - T^T K + Q (T^T K = P B R^-1 B^T P). Returns (relative residual as
    :func:`scara_mj.control.riccati.care_residual`, ``||Res||_F``)."""
    _gain_only_n(buf, n)
    P, A, Q, K, T = buf[_P], buf[_A], buf[_Q], buf[_K], buf[_T]
    AtP = buf[_AK]  # scratch here
    # A's first n - 3 rows are [0 I] (the SDC structure, checked where a pair comes from
    # outside): row k < n - 3 holds a single 1, at column k + 3. So the sum over k is P[i-3, j]
    # (or 0) plus the last three rows' terms, the same additions in the same order as the
    # full sum (the skipped terms are exact zeros).
    for i in range(n):
        for j in range(n):
            s = P[i - 3, j] if i >= 3 else 0.0
            for k in range(n - 3, n):
                s += A[k, i] * P[k, j]
            AtP[i, j] = s
    n_atp = 0.0
    n_pbp = 0.0
    n_q = 0.0
    n_res = 0.0
    for i in range(n):
        for j in range(n):
            pbp = T[0, i] * K[0, j] + T[1, i] * K[1, j] + T[2, i] * K[2, j]
            r = AtP[i, j] + AtP[j, i] - pbp + Q[i, j]
            n_atp += AtP[i, j] * AtP[i, j]
            n_pbp += pbp * pbp
            n_q += Q[i, j] * Q[i, j]
            n_res += r * r
    scale = 2.0 * np.sqrt(n_atp) + np.sqrt(n_pbp) + np.sqrt(n_q)
    res = np.sqrt(n_res)
    return (res / scale if scale > 0.0 else res), res


@_internal
def _newton_step_n(buf, L, x, n):
    """One Newton-Kleinman step from the P in ``buf`` (K and T of that P already set):
    P <- X with (A - BK)^T X + X (A - BK) = -(Q + K^T R K)."""
    A, B, Q, K, T, Ak, P, W = buf[_A], buf[_B], buf[_Q], buf[_K], buf[_T], buf[_AK], buf[_P], buf[_W]
    # the structured Lyapunov solves read only the last three rows of A - BK (F1, F2)
    for i in range(n - 3, n):
        for j in range(n):
            Ak[i, j] = A[i, j] - (B[i, 0] * K[0, j] + B[i, 1] * K[1, j] + B[i, 2] * K[2, j])
    for i in range(n):
        for j in range(i, n):
            w = Q[i, j] + T[0, i] * K[0, j] + T[1, i] * K[1, j] + T[2, i] * K[2, j]  # K^T R K = T^T K
            W[i, j] = w
            W[j, i] = w
    return _lyap(Ak, W, L, x, P, n)


@_internal
def _is_spd(P, Lc):
    """Cholesky into the scratch ``Lc`` (numba's raises; we want a flag)."""
    n = P.shape[0]
    for j in range(n):
        s = P[j, j]
        for k in range(j):
            s -= Lc[j, k] * Lc[j, k]
        if not s > 0.0:
            return False
        Lc[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            t = P[i, j]
            for k in range(j):
                t -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = t / Lc[j, j]
    return True


@_njit
def sdre_step(cst, t2, w1, w2, buf, L, x, has_P0, qmin, ctrb_tol, tol, max_iter):
    """One SDRE gain of the coupled loop, in place.

    Parameters
    ----------
    cst : (N_CONSTANTS,) float
        The packed model constants (:func:`scara_mj.model.closed_form.pack`).
    t2, w1, w2 : float
        theta2, theta1', theta2' of the measured state.
    buf : (N_SLOTS, n, n) float, n = 6 (e, e') or 9 (z, e, e': integral states)
        :class:`SdreWorkspace` buffer: Q, R, R^-1 in; P in (warm start) and out; A, B, K out.
    L, x : (15, 15), (15,) float (24 and 24 for n = 9)
        Scratch of the Lyapunov solve.
    has_P0 : bool
        Whether ``buf``'s P is a warm start.
    qmin : float
        Smallest eigenvalue of Q (the Hurwitz certificate, below).
    ctrb_tol, tol : float
        Controllability threshold; the relative residual at which Newton stops and which the
        result must reach to be accepted.
    max_iter : int
        Newton iterations before giving up (a start far from the solution: the caller
        falls back).

    Returns
    -------
    (status, iterations, relative residual). Status ``OK`` (0): P and K in ``buf`` pass every
    check. Otherwise (1 uncontrollable, 2-5 a failed check, 6 no warm start) the caller must
    solve with the reference and write P; ``buf``'s A and B hold the pair.

    Notes
    -----
    Checks on the accepted P: the last Newton step changed K by <= ``GAIN_TOL`` relative (the
    forward-error estimate) and the relative residual is <= ``tol``; P positive definite
    (Cholesky, which also needs symmetry: the solve returns a symmetric P by construction);
    A - BK Hurwitz. For the last, with Res the Riccati residual,
    (A - BK)^T P + P (A - BK) = -(Q + K^T R K - Res), so P > 0 and ``||Res||_F`` < min eig(Q)
    prove it (Lyapunov); when that certificate fails, the Lyapunov equation of A - BK with
    -I is solved and its solution must be positive definite.
    At least one Newton step is taken from the warm start, so that the gain's change can be
    measured: the residual alone does not bound the gain error on ill-conditioned problems.
    """
    return _sdre_step_n(cst, t2, w1, w2, buf, L, x, has_P0, qmin, ctrb_tol, tol, max_iter, buf.shape[1])


@_njit
def newton_certified(buf, L, x, qmin, tol, max_iter):
    """Newton-Kleinman from the P in ``buf`` on the pair (A, B) in ``buf`` (the SDC
    structure: ``A = [[0, I], [*, *]]``, ``B = [0; *]``), then the checks; (status, iterations,
    relative residual) as :func:`sdre_step`. On failure the warm start is put back into P,
    so a second attempt (the Python path after the compiled loop) sees the same start."""
    return _newton_certified_n(buf, L, x, qmin, tol, max_iter, buf.shape[1])


# The functions of the kernel below take the size n (6 or 9), a constant in the kernel's C
# function of each size, so that a run with 6 states compiles no code for 9: numba drops the
# branches of the other size and compiles the callees for the constant (see _gain_only_n).
# _sdre_step_n, _newton_certified_n, _newton_checked and _hurwitz_by_lyapunov are inlined
# (numba IR) into that C function: numba links into each compiled function the code of all
# it calls and optimizes it there once more, so each level of separate functions would
# compile the code below it again.
@_inline
def _sdre_step_n(cst, t2, w1, w2, buf, L, x, has_P0, qmin, ctrb_tol, tol, max_iter, n):
    """:func:`sdre_step` for ``n`` states."""
    A, B = buf[_A], buf[_B]
    if n == 6:
        A_sdc, B_sdc = A[:, :], B[:, :3]
    else:
        # With integral states (z, e, e'): A = [[0, I, 0], [0, A_sdc]], B = [0; B_sdc]. The
        # augmented pair is controllable exactly when (A_sdc, B_sdc) is and [[A, B], [C, 0]]
        # (C = [I 0]: z integrates the position error) has full rank, i.e. again det M != 0.
        A[:3, :] = 0.0
        A[3:, :3] = 0.0
        B[:3, :] = 0.0
        for i in range(3):
            A[i, 3 + i] = 1.0
        A_sdc, B_sdc = A[3:, 3:], B[3:, :3]
    det, diag_prod = sdc_kernel(cst, t2, w1, w2, A_sdc, B_sdc)  # (one call: one specialisation)
    if not (abs(det) > ctrb_tol * abs(diag_prod)) or not (cst[cf.M33] > 0.0):
        return UNCONTROLLABLE, 0, np.nan
    last = buf[_S]
    last[0, 0], last[0, 1], last[0, 2], last[0, 3] = t2, w1, w2, 1.0
    if not has_P0:
        return NO_WARM_START, 0, np.nan
    return _newton_certified_n(buf, L, x, qmin, tol, max_iter, n)


@_inline
def _newton_certified_n(buf, L, x, qmin, tol, max_iter, n):
    """:func:`newton_certified` for ``n`` states."""
    P, P0, S = buf[_P], buf[_P0], buf[_S]
    _copy(P0, P)
    have = int(S[1, 0])
    order = min(have, int(S[1, 1]) - 1 if S[1, 1] > 0.0 else 3)
    # Start 0: the polynomial through the last order + 1 accepted solutions (control steps
    # are evenly spaced). Along a smooth motion the error of the cubic is fourth order in the
    # step: along 32 reaching episodes at 1 kHz the gain of the cubic's P was within 1.3e-10
    # of the solution at every step (the parabola's 1.9e-8, the line's 1.6e-6), so the first
    # Newton step changes the gain by less than GAIN_TOL and certifies alone. Noisy
    # measurements make the sequence rough, where a higher order amplifies the noise: the
    # order (0, the last solution itself, to 3) is the one that predicted the last solution
    # best. Start 1 (no extrapolation, or start 0 failed its checks): the last solution.
    # (One loop, not two calls: _newton_checked is inlined, once.)
    used = 0
    status, rel = NOT_CERTIFIED, np.nan
    for start in range(0 if order > 0 else 1, 2):
        if start == 0:
            _extrapolate(buf, order, P)
        status, it, rel = _newton_checked(buf, L, x, qmin, tol, max_iter, n)
        used += it
        if status == OK:
            _push_history(buf, have)
            return status, used, rel
        _copy(P, P0)
    S[1, 0] = 0.0
    S[1, 1] = 0.0
    return status, used, rel


@_internal
def _copy(dst, src):
    """``dst[:, :] = src`` for two arrays of one shape, as a loop: numba's array assignment
    adds a broadcast check whose formatted error message compiles for seconds."""
    for i in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            dst[i, j] = src[i, j]


@_internal
def _extrapolate(buf, order, out):
    """The polynomial extrapolation of order 1-3 from P0 (this call's warm start) and the
    history H1.. (the solutions before it) to this call, into ``out``."""
    P0, H1, H2, H3 = buf[_P0], buf[_H1], buf[_H2], buf[_H3]
    n = P0.shape[0]
    for i in range(n):
        for j in range(n):
            if order == 1:
                out[i, j] = 2.0 * P0[i, j] - H1[i, j]
            elif order == 2:
                out[i, j] = 3.0 * (P0[i, j] - H1[i, j]) + H2[i, j]
            else:
                out[i, j] = 4.0 * (P0[i, j] + H2[i, j]) - 6.0 * H1[i, j] - H3[i, j]


@_internal
def _push_history(buf, have):
    """After an accepted solution P: the order whose extrapolation was nearest it (0: P0
    itself) becomes the next call's (:func:`newton_certified`; stored plus one), and P0 (the
    solution before) the newest of the history (``have`` entries before this call)."""
    P, P0, H1, H2, H3, S = buf[_P], buf[_P0], buf[_H1], buf[_H2], buf[_H3], buf[_S]
    n = P.shape[0]
    if have > 0:
        # the four predictions' squared errors in one pass (orders above ``have`` ignored)
        e0 = e1 = e2 = e3 = 0.0
        for i in range(n):
            for j in range(n):
                p, p0, h1, h2 = P[i, j], P0[i, j], H1[i, j], H2[i, j]
                d0 = p0 - p
                d1 = 2.0 * p0 - h1 - p
                d2 = 3.0 * (p0 - h1) + h2 - p
                d3 = 4.0 * (p0 + h2) - 6.0 * h1 - H3[i, j] - p
                e0 += d0 * d0
                e1 += d1 * d1
                e2 += d2 * d2
                e3 += d3 * d3
        best, best_err = 0, e0
        if have >= 1 and e1 < best_err:
            best, best_err = 1, e1
        if have >= 2 and e2 < best_err:
            best, best_err = 2, e2
        if have >= 3 and e3 < best_err:
            best = 3
        S[1, 1] = best + 1
    if have >= 2:
        _copy(H3, H2)
    if have >= 1:
        _copy(H2, H1)
    _copy(H1, P0)
    S[1, 0] = min(have + 1, 3)


@_internal
def _gain_change(K, K0, n):
    """``||K - K0||_F`` / ``||K||_F`` over the 3 x n gain."""
    num = 0.0
    den = 0.0
    for i in range(3):
        for j in range(n):
            d = K[i, j] - K0[i, j]
            num += d * d
            den += K[i, j] * K[i, j]
    return np.sqrt(num / den) if den > 0.0 else np.sqrt(num)


@_inline
def _newton_checked(buf, L, x, qmin, tol, max_iter, n):
    A, B = buf[_A], buf[_B]
    _gain_only_n(buf, n)
    K, K0 = buf[_K], buf[_K0]
    it = 0
    dk = np.inf
    rel, res = np.inf, np.inf
    # Newton until the last step changed the gain by at most GAIN_TOL AND the residual is
    # small: the size of a further correction is the forward-error estimate (the residual
    # alone does not bound it when the Lyapunov operator is ill-conditioned). The residual
    # is evaluated only once the gain has settled.
    while it < max_iter:
        for i in range(3):
            for j in range(n):
                K0[i, j] = K[i, j]
        it += 1
        if not _newton_step_n(buf, L, x, n):
            return LYAP_SINGULAR, it, np.nan
        _gain_only_n(buf, n)
        dk = _gain_change(K, K0, n)
        if dk <= GAIN_TOL:
            rel, res = _gain_and_residual_n(buf, n)
            if rel <= tol:
                break
    if not (dk <= GAIN_TOL):
        return NOT_CERTIFIED, it, rel
    if not (rel <= tol):
        return RESIDUAL, it, rel
    if not _is_spd(buf[_P], buf[_W]):
        return NOT_SPD, it, rel
    if not (qmin > res):
        Ak, K = buf[_AK], buf[_K]
        for i in range(n):
            for j in range(n):
                Ak[i, j] = A[i, j] - (B[i, 0] * K[0, j] + B[i, 1] * K[1, j] + B[i, 2] * K[2, j])
        if not _hurwitz_by_lyapunov(buf, L, x, n):
            return NOT_HURWITZ, it, rel
    return OK, it, rel


@_inline
def _hurwitz_by_lyapunov(buf, L, x, n):
    """Whether Ak = buf[_AK] is Hurwitz, by Lyapunov's theorem: Ak^T X + X Ak = -I has a
    positive definite solution exactly when it is (a singular equation: eigenvalues summing
    to zero, not Hurwitz). The structured solvers and the Cholesky already here do it; no
    eigenvalue routine (numba's took seconds to compile)."""
    W, X = buf[_W], buf[_K0]
    W[:, :] = 0.0
    for i in range(n):
        W[i, i] = 1.0
    return _lyap(buf[_AK], W, L, x, X, n) and _is_spd(X, W)


# --------------------------------------------------------------------------------------
# The kernel as its compiled callers call it: a C function per size, compiled once
# --------------------------------------------------------------------------------------
# numba would link sdre_step's code into each compiled caller (sdre_gain_into, law_step, the
# simulation loops) and compile it there again; called through its address (AddressCall),
# it is compiled once, and only for the sizes in use. Its C signature: the arrays as data
# pointers with their shapes; one int64 returned, status + _PACK * iterations.
_PACK = 16


def _sdre_step_c6(cst, ncst, t2, w1, w2, buf, n, L, mL, nL, x, mx, has_P0, qmin, ctrb_tol, tol, max_iter):
    """:func:`sdre_step` for 6 states as the C function :func:`sdre_step_call` calls
    (compiled by :func:`install_kernel`). Nothing in it raises: its divisions are by checked
    pivots and norms (and a singular M is caught before, see :func:`sdc_kernel`)."""
    c, b, l, y = _views(cst, ncst, buf, 6, L, mL, nL, x, mx)
    st, it, _ = _sdre_step_n(c, t2, w1, w2, b, l, y, has_P0 != 0, qmin, ctrb_tol, tol, max_iter, 6)
    return st + _PACK * it


def _sdre_step_c9(cst, ncst, t2, w1, w2, buf, n, L, mL, nL, x, mx, has_P0, qmin, ctrb_tol, tol, max_iter):
    """:func:`sdre_step` for 9 states as a C function (see :func:`_sdre_step_c6`)."""
    c, b, l, y = _views(cst, ncst, buf, 9, L, mL, nL, x, mx)
    st, it, _ = _sdre_step_n(c, t2, w1, w2, b, l, y, has_P0 != 0, qmin, ctrb_tol, tol, max_iter, 9)
    return st + _PACK * it


@_internal
def _views(cst, ncst, buf, n, L, mL, nL, x, mx):
    """The arrays behind the C function's pointers."""
    return (
        numba.carray(cst, (ncst,)),
        numba.carray(buf, (N_SLOTS, n, n)),
        numba.carray(L, (mL, nL)),
        numba.carray(x, (mx,)),
    )


_KERNEL_SIG = _i8(_f8p, _i8, _f8, _f8, _f8, _f8p, _i8, _f8p, _i8, _i8, _f8p, _i8, _i8, _f8, _f8, _f8, _i8)
_KERNEL6 = AddressCall("scara_mj_sdre_step6", _sdre_step_c6, _KERNEL_SIG, missing=NOT_LOADED)
_KERNEL9 = AddressCall("scara_mj_sdre_step9", _sdre_step_c9, _KERNEL_SIG, missing=NOT_LOADED)
_kernel6_call, _kernel9_call = _KERNEL6.call, _KERNEL9.call


def install_kernel(n: int = 6) -> None:
    """Compile (or load from numba's cache) the C functions :func:`sdre_step_call` calls for
    ``n`` states (6, or 9 with the integral): the kernel and the structured solver of that
    size, once per process. :class:`SdreWorkspace` calls it (or, with ``wait=False``,
    :func:`request_kernel`), so any workspace's arrays can be passed."""
    for c in _kernel_calls(n):
        c.install()


def request_kernel(n: int = 6) -> None:
    """The C functions of ``n`` states will be needed: when numba's cache lacks them, a child
    process compiles them now (:func:`scara_mj._numba.request_install`) while this one goes
    on; :func:`install_kernel`, or the compiled engine before it runs, waits and loads them."""
    request_install(_kernel_calls(n))


def _kernel_calls(n: int) -> tuple:
    """The kernel's and the structured solver's :class:`~scara_mj._numba.AddressCall` of ``n``
    states."""
    return (_KERNEL6, _LYAP6) if n == 6 else (_KERNEL9, _LYAP9)


@_internal
def sdre_step_call(cst, t2, w1, w2, buf, L, x, has_P0, qmin, ctrb_tol, tol, max_iter):
    """:func:`sdre_step` (same arguments, C-contiguous arrays) for compiled callers, through
    the kernel's address: returns (status, Newton iterations); status ``NOT_LOADED`` if
    :func:`install_kernel` has not run in this process."""
    args = (
        cst, cst.shape[0], t2, w1, w2, buf, buf.shape[1], L, L.shape[0], L.shape[1], x, x.shape[0],
        has_P0, qmin, ctrb_tol, tol, max_iter,
    )  # fmt: skip
    r = _kernel6_call(args) if buf.shape[1] == 6 else _kernel9_call(args)
    return r % _PACK, r // _PACK


@_njit
def sdre_gain_into(q, qd, K_out, cst, buf, L, x, has_P, cfg, counts):
    """:func:`sdre_step` at the state (q, qd) as one call from Python (the state and the
    output first, so a caller binds the rest once): ``cfg`` = (qmin,
    ctrb_tol, tol, max_iter), the counters updated, the gain copied into ``K_out`` (3, n)
    when the status is OK. Returns the status. (Few arguments, all arrays: the dispatch
    cost is most of a call from Python.)"""
    st, it = sdre_step_call(cst, q[1], qd[0], qd[1], buf, L, x, has_P[0], cfg[0], cfg[1], cfg[2], int(cfg[3]))
    counts[COUNT_CALLS] += 1
    counts[COUNT_NEWTON] += it
    if st == OK:
        K = buf[_K]
        for i in range(3):
            for j in range(K_out.shape[1]):
                K_out[i, j] = K[i, j]
    return st


@_njit
def sdre_gains_along(cst, t2, w1, w2, buf, L, x, qmin, ctrb_tol, tol, max_iter, K_out, status_out, iter_out):
    """:func:`sdre_step` along a sequence of states (arrays ``t2``, ``w1``, ``w2`` of
    length n), each warm-started from the one before, in one compiled call: gains into
    ``K_out`` (n, 3, 6), statuses and iterations into ``status_out``, ``iter_out`` (n,).
    Stops at the first state whose status is not OK (returns its index; n if none): the
    caller solves that one with the reference and calls again from there. ``buf`` must
    hold a warm start."""
    n = t2.shape[0]
    for i in range(n):
        st, it = sdre_step_call(cst, t2[i], w1[i], w2[i], buf, L, x, True, qmin, ctrb_tol, tol, max_iter)
        status_out[i] = st
        iter_out[i] = it
        if st != 0:
            return i
        for r in range(3):
            for c in range(K_out.shape[2]):
                K_out[i, r, c] = buf[_K][r, c]
    return n


class SdreWorkspace:
    """Arrays of one SDRE loop (coupled: 6 states (e, e'), or 9 with the integral (z, e, e')):
    the weights, the warm start and the last result, as named views into one buffer that
    :func:`sdre_step` reads and writes.

    ``wait=False``: the kernel is requested (:func:`request_kernel`), not installed; whoever
    calls it first installs it (:func:`install_kernel`; the compiled engine does so itself).
    """

    def __init__(self, Q, R, *, wait: bool = True):
        Q = np.asarray(Q, float)
        R = np.asarray(R, float)
        if Q.shape not in ((6, 6), (9, 9)) or R.shape != (3, 3):
            raise ValueError(
                f"SdreWorkspace: Q must be 6 x 6 (or 9 x 9 with integral states) and R 3 x 3, "
                f"got {Q.shape} and {R.shape}"
            )
        n = Q.shape[0]
        request_kernel(n)
        if wait:
            install_kernel(n)
        self.n = n
        self.buf = np.zeros((N_SLOTS, n, n))
        self.buf[_Q] = Q
        self.buf[_R, :3, :3] = R
        self.buf[_RINV, :3, :3] = np.linalg.inv(R)
        m = 15 if n == 6 else 24  # unknowns of the structured Lyapunov solve
        self.L = np.zeros((m, m))
        self.x = np.zeros(m)
        self.qmin = float(np.linalg.eigvalsh(0.5 * (Q + Q.T)).min())
        self.has_P = np.zeros(1, dtype=np.bool_)  # array: shared with the compiled loop

    def __setstate__(self, state) -> None:
        """Unpickled (or copied), in a process that may not have the kernel yet: install it."""
        self.__dict__.update(state)
        install_kernel(self.n)

    def set_P(self, P) -> None:
        """A warm start from outside (a reference solve): P written, the extrapolation's
        history cleared (its last solution was not this one's predecessor)."""
        self.buf[_P] = P
        self.buf[_S, 1, :2] = 0.0
        self.has_P[0] = True

    Q = property(lambda s: s.buf[_Q])
    R = property(lambda s: s.buf[_R, :3, :3])
    Rinv = property(lambda s: s.buf[_RINV, :3, :3])
    P = property(lambda s: s.buf[_P])
    A = property(lambda s: s.buf[_A])
    B = property(lambda s: s.buf[_B, :, :3])
    K = property(lambda s: s.buf[_K, :3, :])

    @property
    def last_controllable(self):
        """(theta2, theta1', theta2') of the last controllable state, or None."""
        row = self.buf[_S, 0]
        return (float(row[0]), float(row[1]), float(row[2])) if row[3] == 1.0 else None

    def pair_at(self, cst, state):
        """(A, B) of the 6-state SDC at ``state`` = (theta2, theta1', theta2') for constants
        ``cst`` (:func:`scara_mj.control.controllers.sdc.with_integral` augments it)."""
        A, B = np.zeros((6, 6)), np.zeros((6, 3))
        sdc_kernel(cst, *state, A, B)
        return A, B


def sdc_constants(model) -> np.ndarray:
    """The ``cst`` argument of :func:`sdre_step` for an
    :class:`~scara_mj.model.dynamics.AnalyticModel`: its packed constants (armature included)."""
    return model.constants


def warm_up() -> None:
    """Compile (or load from the cache) what a controller calls, once, outside any timed
    region: the kernel (:func:`install_kernel`) and :func:`sdre_gain_into` (one signature
    serves 6 and 9 states); later calls return at once."""
    global _WARM
    if _WARM:
        return
    from ..model.params import preset

    cst = cf.pack(preset("paper"))
    # Not waiting for the kernel: this call compiles sdre_gain_into (it returns NOT_LOADED
    # until the kernel is installed), while a child may be compiling the kernel itself.
    w = SdreWorkspace(np.eye(6), np.eye(3), wait=False)
    q = np.array([0.0, 0.3, 0.0])
    sdre_gain_into(
        q,
        q,
        np.zeros((3, 6)),
        cst,
        w.buf,
        w.L,
        w.x,
        w.has_P,
        np.array([w.qmin, 1e-9, 1e-12, 8.0]),
        np.zeros(5, dtype=np.int64),
    )
    _WARM = True


_WARM = False


def sdc_structured(A, B) -> bool:
    """``A = [[0, I], [*]]`` and ``B = [0; *]`` with the last 3 rows free: the SDC (n = 6) or the SDC
    with integral states (n = 9), the two structures the compiled kernel solves."""
    A, B = np.asarray(A), np.asarray(B)
    n = A.shape[0]
    if n not in (6, 9) or A.shape != (n, n) or B.shape != (n, 3):
        return False
    top = np.zeros((n - 3, n))
    top[:, 3:] = np.eye(n - 3)
    return np.array_equal(A[: n - 3], top) and not np.any(B[: n - 3])


def solve_sdc_care(A, B, Q, R, P0, max_iter, stats):
    """``solve_care(method="fast")`` on the SDC structures: the compiled certified Newton
    (:func:`newton_certified`); None if the pair is not of that structure or it fails."""
    if not sdc_structured(A, B) or np.asarray(Q).shape != np.asarray(A).shape:
        return None
    w = SdreWorkspace(Q, R)
    w.A[:] = A
    w.B[:] = B
    w.set_P(P0)
    status, it, _ = newton_certified(w.buf, w.L, w.x, w.qmin, 1e-12, max_iter)
    if stats is not None:
        stats.newton_iterations += it
    return w.P.copy() if status == 0 else None


register_structured_solver(solve_sdc_care)


# The kernels above call closed_form's: recompile them when that file changes.
flush_stale_cache(
    [
        sdc_kernel,
        sdre_step,
        newton_certified,
        sdre_gains_along,
        sdre_gain_into,
        sdre_step_call,
        _KERNEL6,
        _KERNEL9,
        _newton_checked,
        _gain_only_n,
        _gain_and_residual_n,
        _newton_step_n,
        _lyap,
    ],
    [cf.__file__, _numba_file],
    "sdre_kernel",
)
