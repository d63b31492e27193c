"""Fast SDRE gain for the coupled 6-state SCARA loop: one compiled call per control step.

The kernel (numba, ``cache=True``) fuses what a step needs:

1. the SDC pair at the measured state from the lumped constants of
   :func:`scara_mj.dynamics.constants` (A = [[0, I], [-M^-1 K, -M^-1 (C + D)]], B = [0; M^-1]),
2. the controllability test of the paper's step 2: for this structure the controllability
   matrix contains [[0, M^-1], [M^-1, *]], so (A, B) is controllable exactly when M is
   non-singular; the kernel tests det(M) against ``ctrb_tol`` times the product of its
   diagonal (Hadamard's bound),
3. Newton-Kleinman iterations warm-started from the previous step's P, each a Lyapunov
   solve in Kronecker form (36 unknowns, one LU),
4. the checks on the result: relative Riccati residual <= ``tol``, P symmetric positive
   definite (Cholesky), A - BK Hurwitz (eigenvalues).

When a check fails (or there is no warm start) the caller falls back to scipy's solver and
counts it. Without numba the same algorithm runs in numpy (:func:`scara_mj.riccati.solve_care`
with ``method="newton"``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["HAVE_NUMBA", "sdre_gain_kernel", "sdc_kernel", "warm_up"]

try:
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - numba is a core dependency
    HAVE_NUMBA = False


def _njit(f):
    return numba.njit(cache=True, fastmath=False)(f) if HAVE_NUMBA else f


@_njit
def sdc_kernel(a, b, d, d22, m3, Kd, Dd, t2, w1, w2, A, B):
    """Fill A (6, 6) and B (6, 3) in place; return det of the hinge block of M.

    M11 = a + 2 b cos t2, M12 = d + b cos t2, M22 = d22, M33 = m3 (armature included by the
    caller: a = M11c, d22 = M22, m3 = M33 of :class:`~scara_mj.dynamics.DynamicsConstants`)."""
    c2 = np.cos(t2)
    s2 = np.sin(t2)
    M11 = a + 2.0 * b * c2
    M12 = d + b * c2
    M22 = d22
    det = M11 * M22 - M12 * M12
    i11, i12, i22 = M22 / det, -M12 / det, M11 / det
    i33 = 1.0 / m3
    h = b * s2
    # C + D
    C11, C12, C21, C22 = -h * w2 + Dd[0], -h * (w1 + w2), h * w1, Dd[1]
    A[:, :] = 0.0
    B[:, :] = 0.0
    for i in range(3):
        A[i, 3 + i] = 1.0
    # -M^-1 Ks (diagonal Ks)
    A[3, 0] = -i11 * Kd[0]
    A[3, 1] = -i12 * Kd[1]
    A[4, 0] = -i12 * Kd[0]
    A[4, 1] = -i22 * Kd[1]
    A[5, 2] = -i33 * Kd[2]
    # -M^-1 (C + D)
    A[3, 3] = -(i11 * C11 + i12 * C21)
    A[3, 4] = -(i11 * C12 + i12 * C22)
    A[4, 3] = -(i12 * C11 + i22 * C21)
    A[4, 4] = -(i12 * C12 + i22 * C22)
    A[5, 5] = -i33 * Dd[2]
    B[3, 0] = i11
    B[3, 1] = i12
    B[4, 0] = i12
    B[4, 1] = i22
    B[5, 2] = i33
    return det, M11 * M22


@_njit
def _solve_inplace(L, x):
    """Gaussian elimination with partial pivoting, small dense systems; x overwritten."""
    m = L.shape[0]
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


@_njit
def _lyap(Ak, Qm):
    """Symmetric X with Ak^T X + X Ak = Qm (Qm symmetric), n(n+1)/2 unknowns.

    Equation (i, j), i <= j: sum_k Ak[k, i] X[k, j] + X[i, k] Ak[k, j] = Qm[i, j], with X[k, j]
    stored once as its upper-triangle entry.
    """
    n = Ak.shape[0]
    m = n * (n + 1) // 2
    idx = np.empty((n, n), dtype=np.int64)
    c = 0
    for i in range(n):
        for j in range(i, n):
            idx[i, j] = c
            idx[j, i] = c
            c += 1
    L = np.zeros((m, m))
    x = np.empty(m)
    for i in range(n):
        for j in range(i, n):
            r = idx[i, j]
            x[r] = Qm[i, j]
            for k in range(n):
                L[r, idx[k, j]] += Ak[k, i]
                L[r, idx[i, k]] += Ak[k, j]
    if not _solve_inplace(L, x):
        return np.full((n, n), np.nan)
    X = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            X[i, j] = x[idx[i, j]]
    return X


@_njit
def _newton(A, B, Q, R, Rinv, P0, max_iter, tol):
    n = A.shape[0]
    RinvBt = Rinv @ B.T
    P = P0.copy()
    K = RinvBt @ P
    Ak = A - B @ K
    # Kleinman's theorem needs a stabilising start; a start that is not is caught by the
    # final checks (the iteration then does not reach a positive definite, stabilising P).
    it = 0
    for it in range(1, max_iter + 1):
        Pn = _lyap(Ak, -(Q + K.T @ R @ K))
        if not np.isfinite(Pn[0, 0]):
            return P, K, it, 2
        diff = np.linalg.norm(Pn - P)
        P = Pn
        K = RinvBt @ P
        Ak = A - B @ K
        if diff <= 1e-13 * np.linalg.norm(P):
            break
    # checks: residual, symmetry, positive definiteness, Hurwitz
    BRB = B @ RinvBt
    AtP = A.T @ P
    PBRBP = P @ BRB @ P
    res = AtP + AtP.T - PBRBP + Q
    scale = 2.0 * np.linalg.norm(AtP) + np.linalg.norm(PBRBP) + np.linalg.norm(Q)
    if not np.isfinite(scale) or np.linalg.norm(res) > tol * scale:
        return P, K, it, 3
    for i in range(n):
        if P[i, i] <= 0.0:
            return P, K, it, 4
    # Cholesky by hand (numba's cholesky raises; we want a status code)
    Lc = np.zeros((n, n))
    for j in range(n):
        s = P[j, j]
        for k in range(j):
            s -= Lc[j, k] * Lc[j, k]
        if s <= 0.0:
            return P, K, it, 4
        Lc[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            t = P[i, j]
            for k in range(j):
                t -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = t / Lc[j, j]
    # Hurwitz: (A - BK)^T P + P (A - BK) = -(Q + K^T R K) + res. With P > 0 (above), A - BK
    # is Hurwitz when Q + K^T R K - res > 0, which min eig(Q) > ||res||_F guarantees for a
    # diagonal Q (Lyapunov); otherwise look at the eigenvalues.
    qmin = np.inf
    diagonal = True
    for i in range(n):
        qmin = min(qmin, Q[i, i])
        for j in range(n):
            if i != j and Q[i, j] != 0.0:
                diagonal = False
    if not (diagonal and qmin > np.linalg.norm(res)):
        if np.max(np.linalg.eigvals(Ak.astype(np.complex128)).real) >= 0.0:
            return P, K, it, 5
    return P, K, it, 0


@_njit
def sdre_gain_kernel(a, b, d, d22, m3, Kd, Dd, t2, w1, w2, Q, R, Rinv, P0, has_P0, ctrb_tol, tol, max_iter):
    """One SDRE step of the coupled loop.

    Returns (K (3, 6), P (6, 6), A, B, status, iterations) with status 0: Newton result
    accepted; 1: (A, B) not controllable; 2-5: Newton rejected (no stabilising start,
    residual, not positive definite, not Hurwitz) or 6: no warm start, so the caller
    solves with scipy.
    """
    A = np.zeros((6, 6))
    B = np.zeros((6, 3))
    det, diag_prod = sdc_kernel(a, b, d, d22, m3, Kd, Dd, t2, w1, w2, A, B)
    if not (abs(det) > ctrb_tol * abs(diag_prod)) or not (m3 > 0.0):
        return np.zeros((3, 6)), np.zeros((6, 6)), A, B, 1, 0
    if not has_P0:
        return np.zeros((3, 6)), np.zeros((6, 6)), A, B, 6, 0
    P, K, it, status = _newton(A, B, Q, R, Rinv, P0, max_iter, tol)
    return K, P, A, B, status, it


def warm_up() -> None:
    """Compile (or load from the cache) the kernels once, outside any timed region."""
    if not HAVE_NUMBA:
        return
    Q = np.eye(6)
    R = np.eye(3)
    P0 = np.eye(6)
    sdre_gain_kernel(0.03, 0.006, 0.006, 0.006, 0.15, np.zeros(3), np.zeros(3), 0.3, 0.1, 0.2, Q, R, R, P0, True,
                     1e-9, 1e-10, 20)


@_njit
def model_terms_kernel(k, q, qd, out):
    """M, C, G and the passive forces for one state in one compiled call (the closed form
    of :mod:`scara_mj.dynamics`, fused). ``k`` packs (a, b, d, m3, S1, S2, gx, gy, gz,
    K(3), q_ref(3), D(3)); ``out`` (27,) receives M (9, row-major), C (9), G (3), passive (3), bias C qd + G (3).
    and then M22, M33 (with armature). Few arguments and no returned arrays: the dispatch cost is what dominates here."""
    a, b, d, m3, S1, S2, gx, gy, gz = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8]
    d22, m33 = k[18], k[19]      # M22 and M33 with the armature
    t1, t2 = q[0], q[1]
    c2, s2 = np.cos(t2), np.sin(t2)
    s1, c1 = np.sin(t1), np.cos(t1)
    s12, c12 = np.sin(t1 + t2), np.cos(t1 + t2)
    out[:] = 0.0
    out[0] = a + 2.0 * b * c2
    out[1] = d + b * c2
    out[3] = out[1]
    out[4] = d22
    out[8] = m33
    h = b * s2
    out[9] = -h * qd[1]
    out[10] = -h * (qd[0] + qd[1])
    out[12] = h * qd[0]
    g2 = -(gx * (-S2 * s12) + gy * (S2 * c12))
    out[18] = -(gx * (-S1 * s1) + gy * (S1 * c1)) + g2
    out[19] = g2
    out[20] = m3 * gz
    for i in range(3):
        out[21 + i] = -k[9 + i] * (q[i] - k[12 + i]) - k[15 + i] * qd[i]
    # bias = C qd + G
    out[24] = out[9] * qd[0] + out[10] * qd[1] + out[18]
    out[25] = out[12] * qd[0] + out[19]
    out[26] = out[20]
