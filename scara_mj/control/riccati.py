"""Continuous algebraic Riccati equation (CARE) solvers and checks.

    A^T P + P A - P B R^-1 B^T P + Q = 0,     K = R^-1 B^T P

``solve_care(A, B, Q, R, method=...)``:

* ``"scipy"``: the reference, :func:`scipy.linalg.solve_continuous_are`.
* ``"newton"``: Newton-Kleinman iterations warm-started from ``P0`` (the previous control
  step's solution is an excellent start), each a Lyapunov solve; the result is checked
  (relative residual, symmetry, positive definiteness, A - BK Hurwitz) and the reference
  is used instead when a check fails or the start is not stabilising.
* ``"fast"``: the same iteration compiled (:func:`scara_mj.control.sdre_kernel.newton_certified`) for
  the SCARA's SDC structure (n = 6, m = 3, A = [[0, I], [*, *]], B = [0; *]; or n = 9 with
  the integral states), with the Lyapunov solves reduced to 15 (24) unknowns; accepts only
  a relative residual <= 1e-12. Other shapes run "newton". The SDRE controller calls the kernel directly with a persistent
  workspace (no allocation per step); this entry point is for everything else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["solve_care", "care_residual", "lqr_gain", "is_controllable", "CareStats",
           "lyapunov_small"]


@dataclass
class CareStats:
    """Counters of a solver object: calls, Newton iterations, fallbacks to scipy."""

    calls: int = 0
    newton_iterations: int = 0
    fallbacks: int = 0


def care_residual(A, B, Q, R, P) -> float:
    """Relative residual ||A^T P + P A - P B R^-1 B^T P + Q||_F / (||A^T P||_F + ||P B R^-1 B^T P||_F + ||Q||_F)."""
    BRB = B @ np.linalg.solve(R, B.T)
    AtP = A.T @ P
    PBRBP = P @ BRB @ P
    res = AtP + AtP.T - PBRBP + Q
    scale = 2 * np.linalg.norm(AtP) + np.linalg.norm(PBRBP) + np.linalg.norm(Q)
    return float(np.linalg.norm(res) / scale) if scale > 0 else float(np.linalg.norm(res))


def is_controllable(A, B, tol: float = 1e-9) -> bool:
    """Kalman rank test on the controllability matrix [B, AB, ..., A^{n-1} B].

    The pair counts as controllable when the smallest singular value of the (column-
    scaled) controllability matrix exceeds ``tol`` times the largest.
    """
    n = A.shape[0]
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    Cm = np.hstack(blocks)
    norms = np.linalg.norm(Cm, axis=0)
    norms[norms == 0] = 1.0
    s = np.linalg.svd(Cm / norms, compute_uv=False)
    return bool(s[-1] > tol * s[0]) if s[0] > 0 else False


def lyapunov_small(A, Qm) -> np.ndarray:
    """Solve A^T X + X A = Qm for small n by the Kronecker form (n^2 unknowns).

    For the sizes here (n = 2..9) one dense LU of the n^2 x n^2 operator is far cheaper
    than scipy's Bartels-Stewart with its Python overhead.
    """
    n = A.shape[0]
    # vec(A^T X + X A) = (I kron A^T + A^T kron I) vec(X) (column-major vec), filled in place
    # (np.kron costs more than the solve at these sizes): L4[j, i, l, k] multiplies X[k, l]
    # in equation (i, j).
    idx = np.arange(n)
    L4 = np.zeros((n, n, n, n))
    L4[idx, :, idx, :] = A.T
    L4[:, idx, :, idx] += A.T
    x = np.linalg.solve(L4.reshape(n * n, n * n), Qm.reshape(-1, order="F"))
    return x.reshape(n, n, order="F")


def _scipy(A, B, Q, R):
    return sla.solve_continuous_are(A, B, Q, R)


def _checks_ok(A, B, Q, R, P, tol) -> bool:
    if not np.all(np.isfinite(P)):
        return False
    if np.abs(P - P.T).max() > 1e-10 * max(np.abs(P).max(), 1e-300):
        return False
    if care_residual(A, B, Q, R, P) > tol:
        return False
    try:
        np.linalg.cholesky(0.5 * (P + P.T))
    except np.linalg.LinAlgError:
        return False
    K = np.linalg.solve(R, B.T @ P)
    return bool(np.max(np.linalg.eigvals(A - B @ K).real) < 0)


def _sdc_structured(A, B) -> bool:
    """A = [[0, I], [*]] and B = [0; *] with the last 3 rows free: the SDC (n = 6) or the SDC
    with integral states (n = 9), the two structures the compiled kernel solves."""
    A, B = np.asarray(A), np.asarray(B)
    n = A.shape[0]
    if n not in (6, 9) or A.shape != (n, n) or B.shape != (n, 3):
        return False
    top = np.zeros((n - 3, n))
    top[:, 3:] = np.eye(n - 3)
    return np.array_equal(A[:n - 3], top) and not np.any(B[:n - 3])


def solve_care(A, B, Q, R, *, method: str = "scipy", P0=None, tol: float = 1e-10,
               max_iter: int = 20, stats: CareStats | None = None) -> np.ndarray:
    """Stabilising solution P of the CARE, shape (n, n).

    Parameters
    ----------
    A : (n, n), B : (n, m), Q : (n, n) symmetric PSD, R : (m, m) symmetric PD
    method : {"scipy", "newton", "fast"}
    P0 : (n, n), optional
        Warm start for "newton" (must make A - B R^-1 B^T P0 Hurwitz, else scipy is used).
    tol : float
        Relative residual accepted from "newton" (see :func:`care_residual`).
    stats : CareStats, optional
        Updated with the number of calls, iterations and fallbacks.
    """
    if method not in ("scipy", "newton", "fast"):
        raise ValueError(f"method = {method!r}: choose 'scipy', 'newton' or 'fast'")
    if stats is not None:
        stats.calls += 1
    if method == "scipy" or P0 is None:
        return _scipy(A, B, Q, R)
    if method == "fast" and _sdc_structured(A, B):
        from .sdre_kernel import HAVE_NUMBA, SdreWorkspace, newton_certified

        if HAVE_NUMBA:
            w = SdreWorkspace(Q, R)
            w.A[:] = A
            w.B[:] = B
            w.P[:] = P0
            status, it, _ = newton_certified(w.buf, w.L, w.x, w.qmin, 1e-12, max_iter)
            if stats is not None:
                stats.newton_iterations += it
            if status == 0:
                return w.P.copy()
            if stats is not None:
                stats.fallbacks += 1
            return _scipy(A, B, Q, R)
    P = np.asarray(P0, float)
    RinvBt = np.linalg.solve(R, B.T)
    # Kleinman needs a stabilising start; a P0 from a nearby state nearly always is.
    if np.max(np.linalg.eigvals(A - B @ (RinvBt @ P)).real) >= 0:
        if stats is not None:
            stats.fallbacks += 1
        return _scipy(A, B, Q, R)
    for it in range(max_iter):
        K = RinvBt @ P
        Ak = A - B @ K
        # (A - BK)^T P+ + P+ (A - BK) = -(Q + K^T R K)
        Pn = lyapunov_small(Ak, -(Q + K.T @ R @ K))
        Pn = 0.5 * (Pn + Pn.T)
        if stats is not None:
            stats.newton_iterations += 1
        done = np.linalg.norm(Pn - P) <= 1e-13 * np.linalg.norm(Pn)
        P = Pn
        if done:
            break
    if _checks_ok(A, B, Q, R, P, max(tol, 1e-12)):
        return P
    if stats is not None:
        stats.fallbacks += 1
    return _scipy(A, B, Q, R)


def lqr_gain(A, B, Q, R, **kwargs) -> tuple[np.ndarray, np.ndarray]:
    """(K, P) with K = R^-1 B^T P, P from :func:`solve_care`."""
    P = solve_care(A, B, Q, R, **kwargs)
    return np.linalg.solve(R, B.T @ P), P
