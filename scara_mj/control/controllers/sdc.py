"""State-dependent coefficient (SDC) factorisation of the SCARA's tracking-error dynamics.

With the feedforward ``u_ff = M(q) qdd_ref + C(q, qd) qd_ref + G(q) - passive(q_ref, qd_ref)``
(M, C, G evaluated at the measured state), the error ``e = q - q_ref`` obeys exactly

    M(q) e'' = v - (C(q, qd) + D) e' - K_s e,      tau = u_ff + v,

so ``x = (e, e')`` satisfies ``x' = A(x) x + B(x) v`` with

    A = [[0, I], [-M^-1 K_s, -M^-1 (C + D)]],     B = [[0], [M^-1]]      (docs/design.md, SDRE).

The matrices are built from M and C in code (the paper's typed-in entries, eqs. 31-38,
are wrong: erratum 8).
"""

from __future__ import annotations

import numpy as np

from ...model.dynamics import AnalyticModel

__all__ = ["sdc_coupled", "sdc_paper", "with_integral", "controllability_ratio"]


def controllability_ratio(A, B) -> float:
    """The controllability measure of an SDC pair, the one ``ctrb_tol`` bounds in every path.

    An SDC pair has B = [0; B2] (the last m rows of B, m = its columns) under A = [[0, I], ...]:
    its controllability matrix contains ``[[0, B2], [B2, *]]``, so it is controllable exactly when
    B2 is non-singular. The measure is B2's Hadamard ratio, ``|det B2|`` over the product of its
    column norms, in [0, 1] (1: orthogonal columns; 0: singular). For the SCARA's B2 = M^-1
    it equals the Hadamard ratio of M's hinge block by columns (the compiled kernel computes
    it from M). A pair not of that form is refused by name."""
    A, B = np.asarray(A, float), np.asarray(B, float)
    n, m = B.shape
    if A.shape != (n, n) or n < 2 * m or np.any(B[: n - m]):
        raise ValueError(f"SDC pair: B must be [0; B2] with B2 its last {m} rows (shapes A {A.shape}, B {B.shape})")
    B2 = B[n - m :]
    norms = np.linalg.norm(B2, axis=0)
    if not np.all(norms > 0):
        return 0.0
    return float(abs(np.linalg.det(B2)) / np.prod(norms))


def sdc_coupled(model: AnalyticModel, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the full 6-state error dynamics, shapes (6, 6) and (6, 3)."""
    Minv = np.linalg.inv(model.M(q))
    CD = model.C(q, qd) + model.damping_matrix()
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = -Minv @ model.stiffness_matrix()
    A[3:, 3:] = -Minv @ CD
    B = np.zeros((6, 3))
    B[3:, :] = Minv
    return A, B


def sdc_paper(model: AnalyticModel, q, qd) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The paper's two loops: links 1-2 (4 states, eqs. 29-30 with the correct entries) and
    link 3 (2 states, eqs. 39-40: A = [[0, 1], [-k3/m3, -b3/m3]], B = [0, 1/m3])."""
    M = model.M(q)
    C = model.C(q, qd)
    Ks = model.stiffness_matrix()
    D = model.damping_matrix()
    M12inv = np.linalg.inv(M[:2, :2])
    A12 = np.zeros((4, 4))
    A12[:2, 2:] = np.eye(2)
    A12[2:, :2] = -M12inv @ Ks[:2, :2]
    A12[2:, 2:] = -M12inv @ (C[:2, :2] + D[:2, :2])
    B12 = np.zeros((4, 2))
    B12[2:, :] = M12inv
    m3 = M[2, 2]
    A3 = np.array([[0.0, 1.0], [-Ks[2, 2] / m3, -D[2, 2] / m3]])
    B3 = np.array([[0.0], [1.0 / m3]])
    return (A12, B12), (A3, B3)


def with_integral(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Augment (e, e') with z = integral of e: state (z, e, e'), z' = e."""
    n = A.shape[0]
    k = n // 2
    Aa = np.zeros((n + k, n + k))
    Aa[:k, k : 2 * k] = np.eye(k)
    Aa[k:, k:] = A
    Ba = np.vstack([np.zeros((k, B.shape[1])), B])
    return Aa, Ba
