"""Riccati gains that are right or refused: every CARE path against an extended-precision
reference (the stable invariant subspace of the Hamiltonian in 50-digit arithmetic, mpmath)
and against closed-form solutions, on hard problems built on purpose.

The bound: a returned gain K = R^-1 B^T P lies within ``10 GAIN_TOL`` (relative, Frobenius)
of the true stabilising solution's gain (the certificate estimates the error to first
order, a factor of ten covers the second order), or the solver raises RiccatiError (the
SDRE kernel returns a non-OK status). Never a wrong gain passed on as right.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
import scipy.linalg as sla

from scara_mj.control.controllers import SDREController
from scara_mj.control.controllers.sdc import sdc_coupled, with_integral
from scara_mj.control.riccati import GAIN_TOL, RiccatiError, certify_care, solve_care
from scara_mj.control.sdre_kernel import OK, SdreWorkspace, sdre_step
from scara_mj.model.dynamics import AnalyticModel
from scara_mj.model.params import preset

BOUND = 10 * GAIN_TOL


def care_mp(A, B, Q, R, dps: int = 50) -> np.ndarray:
    """The stabilising CARE solution from the Hamiltonian's stable invariant subspace,
    computed in ``dps``-digit arithmetic (independent of every solver under test)."""
    with mpmath.workdps(dps):
        n = A.shape[0]
        Am, Bm, Qm, Rm = (mpmath.matrix(np.asarray(x, float).tolist()) for x in (A, B, Q, R))
        G = Bm * mpmath.inverse(Rm) * Bm.T
        H = mpmath.zeros(2 * n, 2 * n)
        for i in range(n):
            for j in range(n):
                H[i, j], H[i, n + j] = Am[i, j], -G[i, j]
                H[n + i, j], H[n + i, n + j] = -Qm[i, j], -Am[j, i]
        E, V = mpmath.eig(H)
        stable = [k for k in range(2 * n) if mpmath.re(E[k]) < 0]
        assert len(stable) == n, "the Hamiltonian has eigenvalues on the imaginary axis"
        U1 = mpmath.matrix(n, n)
        U2 = mpmath.matrix(n, n)
        for c, k in enumerate(stable):
            for i in range(n):
                U1[i, c], U2[i, c] = V[i, k], V[n + i, k]
        X = U2 * mpmath.inverse(U1)
        return np.array([[float(mpmath.re(X[i, j])) for j in range(n)] for i in range(n)])


def gain(B, R, P):
    return np.linalg.solve(R, B.T @ P)


def rel_gain_error(B, R, P, P_ref):
    K, K_ref = gain(B, R, P), gain(B, R, P_ref)
    return float(np.linalg.norm(K - K_ref) / np.linalg.norm(K_ref))


def _sdc_case(params, q, qd, qw=(9.0, 9.0, 1e4), vw=(0.01, 0.01, 1.0), rw=(1.0, 1.0, 1.0), integral=False):
    m = AnalyticModel(params)
    A, B = sdc_coupled(m, np.asarray(q, float), np.asarray(qd, float))
    Q = np.diag(list(qw) + list(vw))
    if integral:
        A, B = with_integral(A, B)
        Q = np.diag([2000.0, 2000.0, 2e5] + list(qw) + list(vw))
    return A, B, Q, np.diag(rw)


P0 = preset("paper")
STIFF = P0.replace(stiffness=(40.0, 40.0, 400.0), damping=(0.0, 0.0, 0.0))
VERY_STIFF = P0.replace(stiffness=(4000.0, 4000.0, 40000.0), damping=(0.0, 0.0, 0.0))
SPRINGS = P0.replace(stiffness=(2.0, 2.0, 50.0))
IND = preset("industrial")
CHEAP = dict(qw=(1.0, 1.0, 1.0), vw=(1e-2, 1e-2, 1e-2))

# The hard family, each (params, q, qd, weights): stiff undamped springs; cheap control
# (R >> Q) with springs on every joint; the case the issue measured (industrial,
# Q = 1e-6 I, R = 1e8 I); a nearly singular elbow; a large spread of weights.
CASES = {
    "stiff undamped springs": (STIFF, [0.3, 0.9, 0.1], [1.0, -0.5, 0.1], {}),
    "stiff undamped, integral": (STIFF, [0.3, 0.9, 0.1], [1.0, -0.5, 0.1], {"integral": True}),
    "very stiff undamped, R = 1e4 I": (VERY_STIFF, [0.3, 0.9, 0.1], [1.0, -0.5, 0.1], dict(CHEAP, rw=(1e4,) * 3)),
    "stiff undamped, R = 1e6 I": (
        STIFF.replace(stiffness=(40.0, 40.0, 400.0)),
        [0.3, 0.9, 0.1],
        [1.0, -0.5, 0.1],
        dict(CHEAP, rw=(1e6,) * 3),
    ),
    "cheap control, springs": (
        SPRINGS,
        [0.1, 1.2, 0.05],
        [0.3, 0.2, 0.0],
        dict(qw=(1e-2,) * 3, vw=(1e-4,) * 3, rw=(1e6,) * 3),
    ),
    "industrial Q = 1e-6 I, R = 1e8 I": (
        IND,
        [0.2, 1.0, 0.05],
        [0.0, 0.0, 0.0],
        dict(qw=(1e-6,) * 3, vw=(1e-6,) * 3, rw=(1e8,) * 3),
    ),
    "near the elbow singularity": (P0, [0.0, 1e-3, 0.1], [2.0, -1.0, 0.0], {}),
    "spread of scales": (
        P0,
        [0.4, 0.7, 0.1],
        [0.5, 0.5, 0.0],
        dict(qw=(1e4, 1e-4, 1e6), vw=(1e-6, 1e2, 1e-3), rw=(1e-3, 1e3, 1.0)),
    ),
}
HARD = {name: _sdc_case(p, q, qd, **kw) for name, (p, q, qd, kw) in CASES.items()}
REFERENCE = {}


def _ref(name):
    if name not in REFERENCE:
        REFERENCE[name] = care_mp(*HARD[name])
    return REFERENCE[name]


def _warm_start(name):
    """scipy's solution at a nearby state (theta2 + 0.005 rad): what the SDRE controller
    starts Newton from at the next control step."""
    p, q, qd, kw = CASES[name]
    A, B, Q, R = _sdc_case(p, np.add(q, [0.0, 0.005, 0.0]), qd, **kw)
    return sla.solve_continuous_are(A, B, Q, R)


def test_the_reference_solves_the_care_in_extended_precision():
    # Independent check of the reference itself: the residual in 50 digits is tiny.
    A, B, Q, R = HARD["stiff undamped springs"]
    P = _ref("stiff undamped springs")
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T) @ P + Q
    assert np.linalg.norm(res) <= 1e-9 * (np.linalg.norm(A.T @ P) + np.linalg.norm(Q))
    assert np.max(np.linalg.eigvals(A - B @ gain(B, R, P)).real) < 0


@pytest.mark.parametrize("name", sorted(HARD))
@pytest.mark.parametrize("method", ["scipy", "newton", "fast"])
def test_every_solve_care_path_is_right_or_refuses(name, method):
    A, B, Q, R = HARD[name]
    P_ref = _ref(name)
    P_start = _warm_start(name)
    try:
        P = solve_care(A, B, Q, R, method=method, P0=P_start)
    except RiccatiError as e:
        assert "no certified gain" in str(e) or "does not stabilise" in str(e)
        return
    assert rel_gain_error(B, R, P, P_ref) <= BOUND


def test_the_issue_case_is_refined_not_returned_wrong():
    # scipy alone is 1e-3 off here (measured by the issue); refined, the gain is right.
    A, B, Q, R = HARD["industrial Q = 1e-6 I, R = 1e8 I"]
    P_ref = _ref("industrial Q = 1e-6 I, R = 1e8 I")
    P, cert = certify_care(A, B, Q, R, sla.solve_continuous_are(A, B, Q, R))
    assert rel_gain_error(B, R, P, P_ref) <= BOUND
    assert cert.gain_error <= GAIN_TOL and cert.closed_loop_abscissa < 0


def test_the_residual_alone_would_have_passed_a_wrong_gain():
    # What the kernel accepted before: Newton from the warm start until the relative residual
    # is <= 1e-12. Here that P's gain is far outside the bound: the test family can see the
    # failure the certificate exists for.
    from scara_mj.control.riccati import care_residual, lyapunov_small

    name = "very stiff undamped, R = 1e4 I"
    A, B, Q, R = HARD[name]
    P = _warm_start(name)
    for _ in range(8):
        if care_residual(A, B, Q, R, P) <= 1e-12:
            break
        K = gain(B, R, P)
        P = lyapunov_small(A - B @ K, -(Q + K.T @ R @ K))
        P = 0.5 * (P + P.T)
    assert care_residual(A, B, Q, R, P) <= 1e-12
    assert rel_gain_error(B, R, P, _ref(name)) > 100 * BOUND


@pytest.mark.parametrize("name", sorted(HARD))
def test_the_sdre_kernel_is_right_or_refuses(name):
    A, B, Q, R = HARD[name]
    P_ref = _ref(name)
    params, q, qd, _ = CASES[name]
    w = SdreWorkspace(Q, R)
    start = _warm_start(name)
    w.P[:] = start
    w.has_P[0] = True
    st, _, _ = sdre_step(
        AnalyticModel(params).constants, q[1], qd[0], qd[1], w.buf, w.L, w.x, True, w.qmin, 1e-9, 1e-12, 8
    )
    np.testing.assert_allclose(w.A, A, rtol=1e-13, atol=1e-13 * np.abs(A).max())  # the same problem
    if st == OK:
        assert rel_gain_error(B, R, w.P, P_ref) <= BOUND
    else:
        np.testing.assert_array_equal(w.P, start)  # refused: the warm start is kept


def test_the_sdre_controller_on_stiff_springs_is_right_along_a_path():
    # Along a path on the stiff undamped arm: every gain the controller returns (kernel or
    # certified fallback) agrees with the extended-precision one at that state.
    m = AnalyticModel(STIFF)
    c = SDREController()
    c.reset(m, 1e-3)
    rng = np.random.default_rng(2)
    q, qd = np.array([0.3, 0.9, 0.1]), np.array([1.0, -0.5, 0.1])
    for k in range(6):
        q = q + 0.01 * rng.normal(size=3)
        K = c.gain(q, qd)
        A, B = sdc_coupled(m, q, qd)
        P_ref = care_mp(A, B, c.work.Q, c.work.R)
        K_ref = gain(B, c.work.R, P_ref)
        assert np.linalg.norm(K - K_ref) / np.linalg.norm(K_ref) <= BOUND, k


# ---- closed forms (CAREX-style families) ---------------------------------------------------
def _double_integrator(q1, q2, r):
    """A = [[0, 1], [0, 0]], B = [0; 1], Q = diag(q1, q2), R = r: P = [[a, b], [b, c]] with
    b = sqrt(q1 r), c = sqrt(r (q2 + 2 b)), a = b c / r (CAREX example 1 is q = (1, 2), r = 1:
    P = [[2, 1], [1, 2]])."""
    b = math.sqrt(q1 * r)
    c = math.sqrt(r * (q2 + 2 * b))
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    return A, B, np.diag([q1, q2]), np.array([[r]]), np.array([[b * c / r, b], [b, c]])


def _diagonal(a, b, q, r):
    """Decoupled scalar CAREs: p_i = r_i (a_i + sqrt(a_i^2 + b_i^2 q_i / r_i)) / b_i^2."""
    a, b, q, r = (np.asarray(x, float) for x in (a, b, q, r))
    p = r * (a + np.sqrt(a * a + b * b * q / r)) / (b * b)
    return np.diag(a), np.diag(b), np.diag(q), np.diag(r), np.diag(p)


CLOSED = {
    "CAREX 1": _double_integrator(1.0, 2.0, 1.0),
    "double integrator, cheap control": _double_integrator(1e-4, 1e-6, 1e6),
    "double integrator, expensive state": _double_integrator(1e6, 1e3, 1e-4),
    "diagonal, spread of scales": _diagonal([-1e-3, 2.0, 1e3], [1.0, 1e-3, 1e2], [1e-6, 1.0, 1e6], [1e4, 1e-2, 1.0]),
    "diagonal, nearly uncontrollable unstable mode": _diagonal(
        [0.5, -1.0, 0.1], [1e-5, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0]
    ),
}


def test_carex_example_1_is_the_published_solution():
    *_, P = CLOSED["CAREX 1"]
    np.testing.assert_array_equal(P, [[2.0, 1.0], [1.0, 2.0]])


@pytest.mark.parametrize("name", sorted(CLOSED))
@pytest.mark.parametrize("method", ["scipy", "newton"])
def test_closed_form_solutions(name, method):
    A, B, Q, R, P_true = CLOSED[name]
    try:
        P = solve_care(A, B, Q, R, method=method, P0=1.001 * P_true)
    except RiccatiError:
        pytest.fail(f"{name}: a well-posed closed-form case was refused")
    assert rel_gain_error(B, R, P, P_true) <= BOUND


def test_hurwitz_check_by_lyapunov_when_the_certificate_does_not_apply():
    # Q with a zero eigenvalue: the certificate ||Res|| < min eig Q can never hold, so the
    # kernel proves A - BK Hurwitz by solving a Lyapunov equation; the gain must still be
    # scipy's, and an unstable closed loop must be refused.
    from scara_mj.control import sdre_kernel as sk

    m = AnalyticModel(P0)
    q, qd = np.array([0.3, 0.9, 0.1]), np.array([0.5, -0.2, 0.0])
    A, B = sdc_coupled(m, q, qd)
    Q, R = np.diag([9.0, 9.0, 1e4, 0.0, 0.01, 1.0]), np.eye(3)
    w = SdreWorkspace(Q, R)
    assert w.qmin == 0.0
    w.P[:] = sla.solve_continuous_are(A, B, Q + 1e-3 * np.eye(6), R)
    w.has_P[0] = True
    st, _, _ = sdre_step(m.constants, q[1], qd[0], qd[1], w.buf, w.L, w.x, True, w.qmin, 1e-9, 1e-12, 8)
    assert st == OK
    assert rel_gain_error(B, R, w.P, sla.solve_continuous_are(A, B, Q, R)) <= BOUND
    n = 6
    w.buf[sk._AK][:, :] = A - B @ gain(B, R, w.P)
    assert sk._hurwitz_by_lyapunov(w.buf, w.L, w.x, n)
    w.buf[sk._AK][:, :] = A  # the open loop of the paper arm,
    w.buf[sk._AK][3:, 3:] += 5.0 * np.eye(3)  # pushed unstable on purpose
    assert not sk._hurwitz_by_lyapunov(w.buf, w.L, w.x, n)
