"""Continuous algebraic Riccati equation (CARE) solvers and checks: generic (any n, m), with
nothing of the SCARA in them. The SCARA's structured kernel (:mod:`.sdre_kernel`) builds on
this module and registers itself for ``method="fast"``.

    A^T P + P A - P B R^-1 B^T P + Q = 0,     K = R^-1 B^T P

Every path returns only a *certified* solution (:func:`certify_care`): P is refined by
Newton-Kleinman steps until the next step changes the gain K by at most ``GAIN_TOL``
relative (Frobenius norm). The size of a further Newton correction is a first-order
estimate of the forward error (the correction is the inverse closed-loop Lyapunov operator
applied to the residual: condition times residual), so an ill-conditioned problem whose
small residual hides a wrong gain is refined, or refused with :class:`RiccatiError`, never
passed on as right. The residual alone does not bound the gain error.

``solve_care(A, B, Q, R, method=...)``:

* ``"scipy"``: the reference, :func:`scipy.linalg.solve_continuous_are`, then certified.
* ``"newton"``: Newton-Kleinman iterations warm-started from ``P0`` (the previous control
  step's solution is an excellent start) until the gain changes by at most ``tol``, then
  certified; the reference is used instead when the start is not stabilising or the result
  cannot be certified.
* ``"fast"``: a registered structured solver (:func:`register_structured_solver`; the SCARA's
  compiled kernel registers itself for its SDC structures, n = 6 or 9, m = 3), else "newton".

One Newton-Kleinman loop in numpy (:func:`kleinman`) serves "newton" and the certification;
the compiled kernel has its own, the one loop of the compiled code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = [
    "solve_care",
    "care_residual",
    "lqr_gain",
    "is_controllable",
    "CareStats",
    "Certificate",
    "RiccatiError",
    "certify_care",
    "GAIN_TOL",
    "lyapunov_small",
    "kleinman",
    "register_structured_solver",
]

#: The forward-error bound of every path (the compiled kernel's too): a Newton step that
#: changes the gain by at most this, relative (Frobenius), ends the refinement.
GAIN_TOL = 1e-9

#: Newton refinement steps tried on a solver's answer before it is refused.
MAX_REFINE = 6


class RiccatiError(ValueError):
    """No CARE solution could be certified (its gain's estimated error stays above the bound,
    or it does not stabilise)."""


@dataclass(frozen=True)
class Certificate:
    """What :func:`certify_care` measured of an accepted P.

    gain_error : the relative change of K by the last Newton step (forward-error estimate)
    residual : relative Riccati residual (:func:`care_residual`)
    refinements : Newton steps taken
    closed_loop_abscissa : max real part of the eigenvalues of A - BK (< 0)
    """

    gain_error: float
    residual: float
    refinements: int
    closed_loop_abscissa: float


@dataclass
class CareStats:
    """Counters of a solver object: calls, Newton iterations, fallbacks to scipy."""

    calls: int = 0
    newton_iterations: int = 0
    fallbacks: int = 0


def care_residual(A, B, Q, R, P) -> float:
    """Relative residual of a CARE solution P: ``||A^T P + P A - P B R^-1 B^T P + Q||_F`` over
    ``||A^T P||_F + ||P B R^-1 B^T P||_F + ||Q||_F``."""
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


def kleinman(A, B, Q, R, P, *, gain_tol: float = GAIN_TOL, max_iter: int = MAX_REFINE, stats=None):
    """Newton-Kleinman from ``P`` (it must make A - BK stabilising): each step solves
    (A - BK)^T P+ + P+ (A - BK) = -(Q + K^T R K) with K = R^-1 B^T P, until a step changes the
    gain by at most ``gain_tol`` relative or ``max_iter`` steps are taken.

    Returns (P, K, the last step's relative gain change, steps, max Re eig(A - BK) before the
    last step); raises :class:`RiccatiError` when a step's A - BK is not stabilising.
    The one numpy loop of the Newton iteration (``solve_care``'s "newton", the certification)."""
    P = 0.5 * (np.asarray(P, float) + np.asarray(P, float).T)
    RinvBt = np.linalg.solve(R, B.T)
    K = RinvBt @ P
    rel, steps, absc = np.inf, 0, np.nan
    for steps in range(1, max_iter + 1):  # noqa: B007 - steps is read after the loop
        Ak = A - B @ K
        absc = float(np.max(np.linalg.eigvals(Ak).real))
        if not absc < 0:
            raise RiccatiError(f"CARE: the solution does not stabilise (max Re eig(A - BK) = {absc:.3g})")
        Pn = lyapunov_small(Ak, -(Q + K.T @ R @ K))
        Pn = 0.5 * (Pn + Pn.T)
        Kn = RinvBt @ Pn
        if stats is not None:
            stats.newton_iterations += 1
        nk = np.linalg.norm(Kn)
        rel = float(np.linalg.norm(Kn - K) / nk) if nk > 0 else float(np.linalg.norm(Kn - K))
        P, K = Pn, Kn
        if rel <= gain_tol:
            break
    return P, K, rel, steps, absc


def certify_care(
    A, B, Q, R, P, *, gain_tol: float = GAIN_TOL, max_refine: int = MAX_REFINE, where: str = ""
) -> tuple[np.ndarray, Certificate]:
    """Refine a CARE solution ``P`` by Newton-Kleinman steps (:func:`kleinman`) until the
    gain's next correction is at most ``gain_tol`` relative; return (P, certificate).

    The change of K a step makes estimates K's forward error to first order. Raises
    :class:`RiccatiError` (naming ``where``, the estimate reached and the closed-loop
    abscissa) when P does not stabilise, is not positive definite, or no step within
    ``max_refine`` reaches the bound.
    """
    A, B, Q, R = (np.asarray(x, float) for x in (A, B, Q, R))
    P = np.asarray(P, float)
    label = f"{where}: " if where else ""
    if P.shape != A.shape or not np.all(np.isfinite(P)):
        raise RiccatiError(f"{label}CARE: no finite {A.shape[0]} x {A.shape[0]} solution to certify")
    try:
        P, K, rel, steps, absc = kleinman(A, B, Q, R, P, gain_tol=gain_tol, max_iter=max_refine)
    except RiccatiError as e:
        raise RiccatiError(f"{label}{e}") from None
    if not rel <= gain_tol:
        raise RiccatiError(
            f"{label}CARE: no certified gain: after {steps} Newton refinements the gain still "
            f"changes by {rel:.2e} relative (bound {gain_tol:.0e}); the closed-loop Lyapunov "
            f"operator is too ill-conditioned here (max Re eig(A - BK) = {absc:.3g}, "
            f"||P|| = {np.linalg.norm(P):.3g})"
        )
    absc = float(np.max(np.linalg.eigvals(A - B @ K).real))
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise RiccatiError(f"{label}CARE: the solution is not positive definite") from None
    if not absc < 0:
        raise RiccatiError(f"{label}CARE: the solution does not stabilise (max Re eig(A - BK) = {absc:.3g})")
    return P, Certificate(rel, care_residual(A, B, Q, R, P), steps, absc)


#: Structured solvers for ``method="fast"``: ``solver(A, B, Q, R, P0, max_iter, stats)`` -> P
#: or None (None: not its structure, or it failed; the next one, then "newton", is tried).
_STRUCTURED: list = []


def register_structured_solver(solver) -> None:
    """Register a structured CARE solver for ``solve_care(method="fast")`` (the SCARA's kernel
    registers itself: :mod:`scara_mj.control.sdre_kernel`)."""
    if solver not in _STRUCTURED:
        _STRUCTURED.append(solver)


def solve_care(
    A,
    B,
    Q,
    R,
    *,
    method: str = "scipy",
    P0=None,
    tol: float = GAIN_TOL,
    max_iter: int = 20,
    stats: CareStats | None = None,
    where: str = "",
) -> np.ndarray:
    """Stabilising solution P of the CARE, shape (n, n), certified (:func:`certify_care`).

    Parameters
    ----------
    A : (n, n), B : (n, m), Q : (n, n) symmetric PSD, R : (m, m) symmetric PD
    method : {"scipy", "newton", "fast"}
    P0 : (n, n), optional
        Warm start for "newton" and "fast" (must make A - B R^-1 B^T P0 Hurwitz, else scipy
        is used).
    tol : float
        "newton": iterate until a step changes the gain by at most ``tol`` relative (the
        certification then refines to ``GAIN_TOL`` if ``tol`` is looser).
    max_iter : int
        Newton steps of "newton" and "fast" before the reference is used.
    stats : CareStats, optional
        Updated with the number of calls, iterations and fallbacks.
    where : str
        Named in the error when no solution can be certified (e.g. the state).

    Raises
    ------
    RiccatiError
        When neither the method nor scipy's solver, refined, gives a certified gain.
    """
    if method not in ("scipy", "newton", "fast"):
        raise ValueError(f"method = {method!r}: choose 'scipy', 'newton' or 'fast'")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < 1:
        raise ValueError(f"tol = {tol!r}: must lie in (0, 1) (a relative change of the gain)")
    if stats is not None:
        stats.calls += 1
    A, B, Q, R = (np.asarray(x, float) for x in (A, B, Q, R))
    P = None
    if method != "scipy" and P0 is not None:
        if method == "fast":
            P = next(
                (p for p in (solver(A, B, Q, R, P0, max_iter, stats) for solver in _STRUCTURED) if p is not None), None
            )
        if P is None:
            P = _newton(A, B, Q, R, P0, tol, max_iter, stats)
        if P is not None:
            try:
                return certify_care(A, B, Q, R, P, where=where)[0]
            except RiccatiError:
                pass
        if stats is not None:
            stats.fallbacks += 1
    return certify_care(A, B, Q, R, _scipy(A, B, Q, R), where=where)[0]


def _newton(A, B, Q, R, P0, tol, max_iter, stats):
    """:func:`kleinman` from P0; None if P0 (or a step) does not stabilise."""
    try:
        return kleinman(A, B, Q, R, P0, gain_tol=tol, max_iter=max_iter, stats=stats)[0]
    except RiccatiError:  # a warm start from a state too far away: the reference then
        return None


def lqr_gain(A, B, Q, R, **kwargs) -> tuple[np.ndarray, np.ndarray]:
    """(K, P) with K = R^-1 B^T P, P from :func:`solve_care`."""
    P = solve_care(A, B, Q, R, **kwargs)
    return np.linalg.solve(R, B.T @ P), P
