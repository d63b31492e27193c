"""The joint-force regressor: Y theta is the project's inverse dynamics (numerically, every
preset and random parameter sets with tilted gravity) and the symbolic derivation's
(sympy, term by term)."""

from __future__ import annotations

import numpy as np
import pytest

from scara_mj.model import dynamics as dyn
from scara_mj.model.params import PRESETS, preset, random_params
from scara_mj.model.regressor import PARAMETERS, identifiable, parameters, regressor


@pytest.mark.parametrize("name", list(PRESETS))
def test_y_theta_is_the_inverse_dynamics_for_every_preset(name):
    p = preset(name).with_payload(0.07, 2e-5)
    rng = np.random.default_rng(1)
    q = rng.uniform(p.lower, p.upper, (50, 3))
    qd, qdd = rng.normal(size=(50, 3)), rng.normal(size=(50, 3)) * 3
    tau = regressor(q, qd, qdd, p.gravity) @ parameters(p)
    ref = np.array([dyn.inverse_dynamics(p, *x) for x in zip(q, qd, qdd)])
    np.testing.assert_allclose(tau, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_y_theta_with_tilted_gravity_and_random_parameters():
    rng = np.random.default_rng(2)
    for _ in range(20):
        p = random_params(rng).replace(frictionloss=(0.0, 0.0, 0.0))
        q, qd, qdd = rng.uniform(p.lower, p.upper), rng.normal(size=3), rng.normal(size=3)
        tau = regressor(q, qd, qdd, p.gravity) @ parameters(p)
        np.testing.assert_allclose(tau, dyn.inverse_dynamics(p, q, qd, qdd), rtol=1e-12, atol=1e-13)


def test_the_regressor_is_the_symbolic_derivation_term_by_term():
    sp = pytest.importorskip("sympy")
    from scara_mj.model.derive import derive
    from scara_mj.model.regressor import columns

    dv = derive()
    P = dv.params
    a = sp.symbols("qdd1 qdd2 qdd3", real=True)
    qdd = sp.Matrix(a)
    qd = sp.Matrix(dv.qd)
    tau = dv.M * qdd + dv.C * qd + dv.G - dv.passive
    m3 = P["m3"] + P["mp"]
    Iz3 = P["Iz3"] + P["Ip"]
    lc1, lc2 = P["c1"] * P["L1"], P["c2"] * P["L2"]
    L1, L2 = P["L1"], P["L2"]
    theta = {
        "ZZ1": P["I1"]
        + P["m1"] * lc1**2
        + P["I2"]
        + P["m2"] * (L1**2 + lc2**2)
        + Iz3
        + m3 * (L1**2 + L2**2)
        + P["ja1"],
        "MX2L1": (P["m2"] * lc2 + m3 * L2) * L1,
        "ZZ2": P["I2"] + P["m2"] * lc2**2 + Iz3 + m3 * L2**2,
        "JA2": P["ja2"],
        "M3A": m3 + P["ja3"],
        "M3": m3,
        "S1": P["m1"] * lc1 + (P["m2"] + m3) * L1,
        "S2": P["m2"] * lc2 + m3 * L2,
        "K1": P["k1"],
        "K2": P["k2"],
        "K3": P["k3"],
        "KQ1": P["k1"] * P["r1"],
        "KQ2": P["k2"] * P["r2"],
        "KQ3": P["k3"] * P["r3"],
        "D1": P["b1"],
        "D2": P["b2"],
        "D3": P["b3"],
        "FC1": 0,
        "FC2": 0,
        "FC3": 0,
    }
    cols = columns(sp, dv.q, dv.qd, a, (P["gx"], P["gy"], P["gz"]))
    for i in range(3):
        y_theta = sum(cols[name][i] * theta[name] for name in PARAMETERS)
        assert sp.simplify(sp.expand(sp.expand_trig(tau[i] - y_theta))) == 0, i


def test_identifiable_combinations():
    names, T = identifiable((0.0, 0.0, -9.81))
    # Gravity along z: S1 and S2 leave no trace, M3 only with KQ3 (a constant offset on the quill).
    assert "S1" not in names and "S2" not in names and not ("M3" in names and "KQ3" in names)
    assert len(names) == len(PARAMETERS) - 3
    p = preset("paper").with_payload(0.1)
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.uniform(p.lower, p.upper, (30, 3)), rng.normal(size=(30, 3)), rng.normal(size=(30, 3))
    Y = regressor(q, qd, qdd, p.gravity)
    idx = [PARAMETERS.index(n) for n in names]
    # The base set reproduces every force with the mapped parameters.
    np.testing.assert_allclose(Y[..., idx] @ (T @ parameters(p)), Y @ parameters(p), rtol=1e-10, atol=1e-12)
    tilted, _ = identifiable((1.0, 2.0, -9.0))
    assert "S1" in tilted and "S2" in tilted


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="qd: expected shape"):
        regressor(np.zeros((4, 3)), np.zeros((3, 3)), np.zeros((4, 3)))
