"""The compiled SDRE kernel against scipy, on real trajectory states and on hard cases.

Checks on every solve: relative Riccati residual <= 1e-9, P symmetric positive definite,
A - BK Hurwitz, gain within 1e-8 relative of scipy's. Where the fast path cannot meet them
it must fall back to scipy (and count it), never return a wrong P."""

import numpy as np
import pytest
import scipy.linalg as sla

from scara_mj.control.controllers import SDREController
from scara_mj.control.controllers.sdc import sdc_coupled
from scara_mj.control.riccati import care_residual
from scara_mj.control.sdre_kernel import sdc_kernel
from scara_mj.model.dynamics import AnalyticModel
from scara_mj.model.params import preset, random_params
from scara_mj.sim.scenario import load_scenario, run
from scara_mj.sim.worlds.pickplace import world_from_scenario

P = preset("paper")


def _check_against_scipy(ctrl, model, qs, qds):
    for q, qd in zip(qs, qds):
        K = ctrl.gain(q, qd)
        A, B = sdc_coupled(model, q, qd)
        Pf = ctrl.P
        Q, R = ctrl.work.Q, ctrl.work.R
        Pref = sla.solve_continuous_are(A, B, Q, R)
        Kref = np.linalg.solve(R, B.T @ Pref)
        assert care_residual(A, B, Q, R, Pf) <= 1e-9
        assert np.abs(Pf - Pf.T).max() <= 1e-10 * np.abs(Pf).max()
        assert np.linalg.eigvalsh(Pf).min() > 0
        assert np.linalg.eigvals(A - B @ K).real.max() < 0
        assert np.linalg.norm(K - Kref) <= 1e-8 * np.linalg.norm(Kref)


def test_kernel_matches_scipy_along_the_pick_and_place_plan():
    sc = load_scenario("scenarios/pick_and_place.toml")
    plan = world_from_scenario(sc).plan()
    qs, qds, _ = plan.sample_many(np.linspace(0, plan.duration, 300))
    model = AnalyticModel(P)
    c = SDREController(solver="fast")
    c.reset(model, 1e-3)
    assert c.uses_kernel
    _check_against_scipy(c, model, qs, qds)
    assert c.stats.fallbacks == 0  # the warm start works on real paths


def test_kernel_sdc_equals_python_sdc():
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = random_params(rng)
        m = AnalyticModel(p)
        q, qd = rng.uniform(p.lower, p.upper), rng.normal(size=3) * 3
        A, B = np.zeros((6, 6)), np.zeros((6, 3))
        sdc_kernel(m.constants, q[1], qd[0], qd[1], A, B)
        A2, B2 = sdc_coupled(m, q, qd)
        np.testing.assert_allclose(A, A2, rtol=1e-13, atol=1e-13 * np.abs(A2).max())
        np.testing.assert_allclose(B, B2, rtol=1e-13, atol=0)


@pytest.mark.parametrize("case", ["large_velocity", "tiny_R", "huge_R", "jumps", "random_params"])
def test_hard_cases_fall_back_or_pass_the_checks(case):
    rng = np.random.default_rng(1)
    p = random_params(rng) if case == "random_params" else P
    model = AnalyticModel(p)
    kw = {}
    if case == "tiny_R":
        kw = dict(r_weights=(1e-8, 1e-8, 1e-8))
    elif case == "huge_R":
        kw = dict(r_weights=(1e6, 1e6, 1e6), q_weights=(1e-4, 1e-4, 1e-4))
    c = SDREController(solver="fast", **kw)
    c.reset(model, 1e-3)
    n = 60
    qs = rng.uniform(p.lower, p.upper, (n, 3))
    qds = rng.normal(size=(n, 3)) * (100.0 if case == "large_velocity" else 2.0)
    if case == "jumps":  # far-apart states: the warm start is poor
        qds *= 20
    _check_against_scipy(c, model, qs, qds)
    assert c.stats.calls == n


@pytest.mark.parametrize("integral", [False, True])
def test_kernel_controllability_test_falls_back_to_last_pair(integral):
    # det(M12) / (M11 M22) = 1 - M12^2 / (M11 M22) varies with theta2; a ctrb_tol between
    # its values at two states marks one of them uncontrollable on purpose.
    model = AnalyticModel(P)
    M = lambda t2: model.M([0, t2, 0])
    ratio = lambda t2: np.linalg.det(M(t2)[:2, :2]) / (M(t2)[0, 0] * M(t2)[1, 1])
    tol = 0.5 * (ratio(0.0) + ratio(2.5))
    c = SDREController(solver="fast", ctrb_tol=tol, integral=integral)
    c.reset(model, 1e-3)
    good, bad = (2.5, 0.0) if ratio(2.5) > ratio(0.0) else (0.0, 2.5)
    K1 = c.gain(np.array([0.2, good, 0.1]), np.zeros(3))
    K2 = c.gain(np.array([0.2, bad, 0.1]), np.zeros(3))
    assert c.fallbacks == 1 and c.uncontrollable_steps == 1
    np.testing.assert_allclose(K2, K1, rtol=1e-9)  # the last controllable pair was reused


def test_fused_model_terms_equal_closed_form():
    rng = np.random.default_rng(3)
    for _ in range(30):
        p = random_params(rng)
        m = AnalyticModel(p)
        q, qd = rng.uniform(p.lower, p.upper), rng.normal(size=3)
        M, C, G, pas = m.terms(q, qd)
        np.testing.assert_array_equal(M, m.M(q))
        np.testing.assert_array_equal(C, m.C(q, qd))
        np.testing.assert_allclose(G, m.G(q), rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(pas, m.passive(q, qd), rtol=1e-15, atol=1e-15)
        M2, bias = m.mass_and_bias(q, qd)
        np.testing.assert_allclose(bias, m.bias(q, qd), rtol=1e-14, atol=1e-14)


def test_solve_care_fast_method_matches_scipy_and_falls_back():
    from scara_mj.control.riccati import CareStats, solve_care

    sc = load_scenario("scenarios/pick_and_place.toml")
    plan = world_from_scenario(sc).plan()
    qs, qds, _ = plan.sample_many(np.linspace(0, plan.duration, 80))
    model = AnalyticModel(P)
    Q, R = np.diag([9.0, 9.0, 1e4, 0.01, 0.01, 1.0]), np.eye(3)
    stats = CareStats()
    Pw = None
    for q, qd in zip(qs, qds):
        A, B = sdc_coupled(model, q, qd)
        Pf = solve_care(A, B, Q, R, method="fast", P0=Pw, stats=stats)
        Pref = sla.solve_continuous_are(A, B, Q, R)
        assert care_residual(A, B, Q, R, Pf) <= 1e-9
        np.testing.assert_allclose(B.T @ Pf, B.T @ Pref, rtol=0, atol=1e-8 * np.abs(B.T @ Pref).max())
        Pw = Pf
    assert stats.calls == 80 and stats.fallbacks == 0 and stats.newton_iterations > 0
    # A warm start that is far off (P0 = 0: K = 0, A not Hurwitz) must give scipy's P, counted.
    stats = CareStats()
    Pf = solve_care(A, B, Q, R, method="fast", P0=np.zeros((6, 6)), stats=stats)
    np.testing.assert_allclose(Pf, Pref, rtol=1e-9, atol=0)
    assert stats.fallbacks == 1
    # With the integral states (9 x 9) the kernel runs too.
    from scara_mj.control.controllers.sdc import with_integral

    A9, B9 = with_integral(A, B)
    from scara_mj.control.sdre_kernel import sdc_structured  # the structure is the kernel's business

    assert sdc_structured(A9, B9) and sdc_structured(A, B) and not sdc_structured(A9[:6, :6] + 1.0, B)
    Q9 = np.diag([2000.0, 2000.0, 2e5, 9.0, 9.0, 1e4, 0.01, 0.01, 1.0])
    P9ref = sla.solve_continuous_are(A9, B9, Q9, R)
    stats = CareStats()
    P9 = solve_care(A9, B9, Q9, R, method="fast", P0=P9ref * (1 + 1e-6), stats=stats)
    assert stats.fallbacks == 0 and stats.newton_iterations >= 1
    np.testing.assert_allclose(B9.T @ P9, B9.T @ P9ref, rtol=0, atol=1e-8 * np.abs(B9.T @ P9ref).max())
    # Another structure runs the numpy Newton; the method name is checked.
    A4 = np.array([[0.0, 1.0], [-2.0, -0.3]])
    B4 = np.array([[0.0], [1.0]])
    P4 = solve_care(
        A4, B4, np.eye(2), np.eye(1), method="fast", P0=sla.solve_continuous_are(A4, B4, np.eye(2), 2 * np.eye(1))
    )
    np.testing.assert_allclose(P4, sla.solve_continuous_are(A4, B4, np.eye(2), np.eye(1)), rtol=1e-9)
    with pytest.raises(ValueError, match="method = 'kernel'"):
        solve_care(A4, B4, np.eye(2), np.eye(1), method="kernel")


def test_every_gain_along_a_closed_loop_run_is_certified():
    # The measured states of a closed-loop pick-and-place run (1 kHz, the states the
    # compiled loop saw), solved in sequence by the kernel as in the loop: every accepted
    # gain checked against scipy.
    from scara_mj.control.sdre_kernel import SdreWorkspace, sdc_constants, sdre_gains_along

    sc = load_scenario("scenarios/pick_and_place_fast.toml")
    log = run(sc, duration=3.0)
    qs, qds = log.q, log.qd
    model = AnalyticModel(P)
    cst = sdc_constants(model)
    Q, R = np.diag([9.0, 9.0, 1e4, 0.01, 0.01, 1.0]), np.eye(3)
    w = SdreWorkspace(Q, R)
    A0, B0 = sdc_coupled(model, qs[0], qds[0])
    w.P[:] = sla.solve_continuous_are(A0, B0, Q, R)
    n = len(qs)
    K, st, it = np.zeros((n, 3, 6)), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    done = sdre_gains_along(
        cst, qs[:, 1].copy(), qds[:, 0].copy(), qds[:, 1].copy(), w.buf, w.L, w.x, w.qmin, 1e-9, 1e-12, 8, K, st, it
    )
    assert done == n == 3000
    for i in range(0, n, 3):  # every third state: 1000 scipy solves
        A, B = sdc_coupled(model, qs[i], qds[i])
        Pref = sla.solve_continuous_are(A, B, Q, R)
        Kref = B.T @ Pref
        assert np.linalg.norm(K[i] - Kref) <= 1e-8 * np.linalg.norm(Kref), i
        assert np.linalg.eigvals(A - B @ K[i]).real.max() < 0


@pytest.mark.parametrize("case", ["plan", "large_velocity", "random_params"])
def test_integral_kernel_matches_scipy(case):
    # The 9-state SDC (z, e, e') through the compiled kernel: residual, SPD, Hurwitz and the
    # gain against scipy on the augmented pair, on every solve.
    from scara_mj.control.controllers.sdc import with_integral

    rng = np.random.default_rng(2)
    p = random_params(rng) if case == "random_params" else P
    model = AnalyticModel(p)
    c = SDREController(solver="fast", integral=True)
    c.reset(model, 1e-3)
    assert c.uses_kernel and c.work.n == 9
    if case == "plan":
        plan = world_from_scenario(load_scenario("scenarios/pick_and_place.toml")).plan()
        qs, qds, _ = plan.sample_many(np.linspace(0, plan.duration, 200))
    else:
        qs = rng.uniform(p.lower, p.upper, (60, 3))
        qds = rng.normal(size=(60, 3)) * (100.0 if case == "large_velocity" else 2.0)
    for q, qd in zip(qs, qds):
        K = c.gain(q, qd)
        A, B = with_integral(*sdc_coupled(model, q, qd))
        Pf = c.P
        Q, R = c.work.Q, c.work.R
        Pref = sla.solve_continuous_are(A, B, Q, R)
        Kref = np.linalg.solve(R, B.T @ Pref)
        assert care_residual(A, B, Q, R, Pf) <= 1e-9
        assert np.linalg.eigvalsh(0.5 * (Pf + Pf.T)).min() > 0
        assert np.linalg.eigvals(A - B @ K).real.max() < 0
        assert np.linalg.norm(K - Kref) <= 1e-8 * np.linalg.norm(Kref)
    if case == "plan":
        assert c.stats.fallbacks == 0


def test_ctrb_tol_means_one_measure_in_the_kernel_and_in_numpy():
    """The kernel tests det and column norms of M's hinge block; the numpy path the Hadamard
    ratio of the input block B2 = M^-1 of the SDC pair: the same number (to rounding)."""
    from scara_mj.control.controllers.sdc import controllability_ratio, with_integral
    from scara_mj.control.sdre_kernel import sdc_kernel

    rng = np.random.default_rng(11)
    for _ in range(50):
        p = random_params(rng)
        m = AnalyticModel(p)
        q = np.array([0.0, rng.uniform(-2.5, 2.5), 0.1])
        qd = rng.normal(size=3)
        A, B = np.zeros((6, 6)), np.zeros((6, 3))
        det, norms = sdc_kernel(m.constants, q[1], qd[0], qd[1], A, B)
        r = controllability_ratio(*sdc_coupled(m, q, qd))
        assert abs(det / norms - r) <= 1e-12 * r
        assert abs(controllability_ratio(*with_integral(*sdc_coupled(m, q, qd))) - r) <= 1e-12 * r
    with pytest.raises(ValueError, match="B must be"):
        controllability_ratio(np.eye(6), np.ones((6, 3)))


def test_solve_care_tol_is_the_newton_stop_and_riccati_knows_no_kernel():
    import ast as _ast
    from pathlib import Path

    from scara_mj.control import riccati
    from scara_mj.control.riccati import GAIN_TOL, CareStats, certify_care, solve_care

    m = AnalyticModel(preset("paper"))
    A, B = sdc_coupled(m, np.array([0.0, 0.7, 0.1]), np.array([0.5, -0.2, 0.0]))
    Q, R = np.diag([9.0, 9.0, 1e4, 0.01, 0.01, 1.0]), np.eye(3)
    Pref = sla.solve_continuous_are(A, B, Q, R)
    loose, tight = CareStats(), CareStats()
    P_loose = solve_care(A, B, Q, R, method="newton", P0=Pref * 1.3, tol=1e-3, stats=loose)
    P_tight = solve_care(A, B, Q, R, method="newton", P0=Pref * 1.3, tol=1e-12, stats=tight)
    assert loose.newton_iterations < tight.newton_iterations  # tol stops the iteration
    for P in (P_loose, P_tight):  # and both are certified
        assert certify_care(A, B, Q, R, P)[1].gain_error <= GAIN_TOL
    with pytest.raises(ValueError, match="tol = 2"):
        solve_care(A, B, Q, R, method="newton", P0=Pref, tol=2)
    tree = _ast.parse(Path(riccati.__file__).read_text())
    imported = {n.module for n in _ast.walk(tree) if isinstance(n, _ast.ImportFrom)}
    assert not any(mod and "sdre_kernel" in mod for mod in imported)  # generic below specific


@pytest.mark.parametrize("noise", [0.0, 2e-4])
def test_extrapolated_warm_start_certifies_on_smooth_and_on_noisy_states(noise):
    """The warm start is the polynomial extrapolation of the last solutions (up to the cubic,
    the order that predicted the last one best): on a smooth 1 kHz sequence of states one
    Newton step certifies almost every gain; on a noisy one (the sweep's sensor noise, up to
    2e-4 rad and rad/s) the order falls back and the gains are still those of scipy. Truth:
    scipy's solve_continuous_are at every fourth state, gain within 1e-8 relative."""
    from scara_mj.control.sdre_kernel import SdreWorkspace, sdc_constants, sdre_gains_along

    sc = load_scenario("scenarios/pick_and_place.toml")
    plan = world_from_scenario(sc).plan()
    qs, qds, _ = plan.sample_many(np.arange(0.5, 1.1, 1e-3))  # the first lift, 600 steps of 1 ms
    rng = np.random.default_rng(7)
    qs, qds = qs + rng.normal(0.0, noise, qs.shape), qds + rng.normal(0.0, noise, qds.shape)
    model = AnalyticModel(P)
    cst = sdc_constants(model)
    Q, R = np.diag([9.0, 9.0, 1e4, 0.01, 0.01, 1.0]), np.eye(3)
    w = SdreWorkspace(Q, R)
    A0, B0 = sdc_coupled(model, qs[0], qds[0])
    w.set_P(sla.solve_continuous_are(A0, B0, Q, R))
    n = len(qs)
    K, st, it = np.zeros((n, 3, 6)), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    done = sdre_gains_along(
        cst, qs[:, 1].copy(), qds[:, 0].copy(), qds[:, 1].copy(), w.buf, w.L, w.x, w.qmin, 1e-9, 1e-12, 8, K, st, it
    )
    assert done == n and not st.any()
    if noise == 0.0:
        assert it[10:].mean() <= 1.05, it[10:].mean()  # a cubic start: one Newton step
    else:
        assert it[10:].mean() >= 1.5  # the noise leaves no smooth sequence to extrapolate
    for i in range(0, n, 4):
        A, B = sdc_coupled(model, qs[i], qds[i])
        Pref = sla.solve_continuous_are(A, B, Q, R)
        Kref = B.T @ Pref
        assert np.linalg.norm(K[i] - Kref) <= 1e-8 * np.linalg.norm(Kref), i


@pytest.mark.parametrize("n", [6, 9])
def test_python_called_kernel_equals_the_compiled_callers_kernel(n):
    # Two compilations of one kernel: sdre_step called from Python (the size a run-time
    # value) and the C function compiled callers use (sdre_gain_into; the size a constant,
    # the loops unrolled). Along the plan, from the same warm start, every status, gain and
    # byte of the workspace (P, the extrapolation's history) must agree.
    from scara_mj.control.controllers.sdc import with_integral
    from scara_mj.control.sdre_kernel import SdreWorkspace, sdc_constants, sdre_gain_into, sdre_step

    plan = world_from_scenario(load_scenario("scenarios/pick_and_place.toml")).plan()
    qs, qds, _ = plan.sample_many(np.linspace(0, plan.duration, 300))
    model = AnalyticModel(P)
    cst = sdc_constants(model)
    Q = np.diag(np.arange(1.0, n + 1.0))
    R = np.diag([0.5, 1.0, 2.0])
    a, b = SdreWorkspace(Q, R), SdreWorkspace(Q, R)
    A0, B0 = sdc_coupled(model, qs[0], qds[0])
    if n == 9:
        A0, B0 = with_integral(A0, B0)
    P0 = sla.solve_continuous_are(A0, B0, Q, R)
    a.set_P(P0)
    b.set_P(P0)
    cfg, counts, K = np.array([b.qmin, 1e-9, 1e-12, 8.0]), np.zeros(5, dtype=np.int64), np.zeros((3, n))
    ok = 0
    for q, qd in zip(qs, qds):
        st_a, _, _ = sdre_step(cst, q[1], qd[0], qd[1], a.buf, a.L, a.x, True, a.qmin, 1e-9, 1e-12, 8)
        st_b = sdre_gain_into(q, qd, K, cst, b.buf, b.L, b.x, b.has_P, cfg, counts)
        assert st_a == st_b
        assert a.buf.tobytes() == b.buf.tobytes()
        ok += st_a == 0
    assert ok == len(qs)


def test_a_workspace_unpickled_in_a_new_process_runs_the_kernel():
    # The kernel's C functions are installed per process when a workspace is made; one that
    # arrives pickled (not made there) installs them as it is unpickled, and gives the gain
    # it gives here.
    import os
    import pickle
    import subprocess
    import sys

    from scara_mj.control.sdre_kernel import SdreWorkspace, sdc_constants, sdre_gain_into

    model = AnalyticModel(P)
    cst = sdc_constants(model)
    w = SdreWorkspace(np.diag(np.arange(1.0, 10.0)), np.eye(3))
    q, qd = np.array([0.1, 0.7, 0.0]), np.array([0.3, -0.2, 0.0])
    from scara_mj.control.controllers.sdc import with_integral

    w.set_P(sla.solve_continuous_are(*with_integral(*sdc_coupled(model, q, qd)), w.Q, w.R))
    blob = pickle.dumps((w, cst, q, qd))
    cfg = np.array([w.qmin, 1e-9, 1e-12, 8.0])
    K = np.zeros((3, 9))
    assert sdre_gain_into(q, qd, K, cst, w.buf, w.L, w.x, w.has_P, cfg, np.zeros(5, dtype=np.int64)) == 0
    code = (
        "import pickle, sys, numpy as np\n"
        "from scara_mj.control.sdre_kernel import sdre_gain_into\n"
        "w, cst, q, qd = pickle.loads(sys.stdin.buffer.read())\n"
        "K = np.zeros((3, 9))\n"
        "cfg = np.array([w.qmin, 1e-9, 1e-12, 8.0])\n"
        "st = sdre_gain_into(q, qd, K, cst, w.buf, w.L, w.x, w.has_P, cfg, np.zeros(5, dtype=np.int64))\n"
        "sys.stdout.buffer.write(pickle.dumps((int(st), K)))\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    out = subprocess.run([sys.executable, "-c", code], input=blob, capture_output=True, env=env, check=True)
    st, K_there = pickle.loads(out.stdout)
    assert st == 0
    assert K_there.tobytes() == K.tobytes()
