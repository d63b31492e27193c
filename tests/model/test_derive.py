"""Three-way agreement: the symbolic derivation (sympy, from the DH table), the hand-written
closed form (scara_mj.model.dynamics) and MuJoCo. Each is computed independently, so changing any
one of them alone makes this fail. Tolerance: 1e-12 relative (2-norm / Frobenius)."""

import builtins

import mujoco
import numpy as np
import pytest

sp = pytest.importorskip("sympy")  # the test extra installs sympy; CI runs this file

from scara_mj.apps import cli  # noqa: E402
from scara_mj.control.controllers.sdc import sdc_coupled  # noqa: E402
from scara_mj.model import dynamics as dyn  # noqa: E402
from scara_mj.model import kinematics as kin
from scara_mj.model.derive import derive, lambdified, param_values  # noqa: E402
from scara_mj.model.dynamics import AnalyticModel  # noqa: E402
from scara_mj.model.mjcf import build_model  # noqa: E402
from scara_mj.model.params import preset, random_params  # noqa: E402
from scara_mj.model.validate import sample_state  # noqa: E402

TOL = 1e-12


def rel(a, b):
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    nb = np.linalg.norm(b)
    return np.linalg.norm(a - b) / nb if nb > 0 else np.linalg.norm(a - b)


@pytest.mark.parametrize("seed", range(6))
def test_symbolic_closed_form_and_mujoco_agree(seed):
    rng = np.random.default_rng(100 + seed)
    p = random_params(rng) if seed else preset("paper").with_payload(0.2, 1e-4)
    f, pv = lambdified(), param_values(p)
    m = build_model(p)
    d = mujoco.MjData(m)
    Mmj = np.zeros((3, 3))
    for _ in range(60):
        q, qd, _, _ = sample_state(p, rng)
        d.qpos[:], d.qvel[:] = q, qd
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, Mmj)
        M_sym, C_sym = f["M"](q, qd, pv), f["C"](q, qd, pv)
        G_sym, pas_sym = f["G"](q, qd, pv).ravel(), f["passive"](q, qd, pv).ravel()
        bias_sym = C_sym @ qd + G_sym
        M_cf, bias_cf = dyn.mass_matrix(p, q), dyn.bias_force(p, q, qd)
        for a, b in ((M_sym, M_cf), (M_sym, Mmj), (M_cf, Mmj)):
            assert rel(a, b) <= TOL
        for a, b in ((bias_sym, bias_cf), (bias_sym, d.qfrc_bias), (bias_cf, d.qfrc_bias)):
            assert rel(a, b) <= TOL
        assert rel(C_sym, dyn.coriolis_matrix(p, q, qd)) <= TOL
        for a, b in ((pas_sym, dyn.passive_force(p, q, qd)), (pas_sym, d.qfrc_passive)):
            assert rel(a, b) <= TOL
        T = f["T_tool"](q, qd, pv)
        assert rel(T, kin.forward_kinematics(p, q)) <= TOL
        assert rel(T[:3, 3], d.site_xpos[0]) <= TOL


def test_symbolic_sdc_matches_the_controllers_sdc():
    rng = np.random.default_rng(9)
    p = random_params(rng)
    f, pv, model = lambdified(), param_values(p), AnalyticModel(p)
    for _ in range(40):
        q, qd, _, _ = sample_state(p, rng)
        A, B = sdc_coupled(model, q, qd)
        assert rel(f["A"](q, qd, pv), A) <= 1e-11
        assert rel(f["B"](q, qd, pv), B) <= 1e-11


def test_derived_M_C_G_equal_design_formulas_term_by_term():
    dv = derive()
    P = dv.params
    t2 = dv.q[1]
    w1, w2 = dv.qd[0], dv.qd[1]
    L1, L2, c1, c2 = P["L1"], P["L2"], P["c1"], P["c2"]
    m1, m2, I1, I2 = P["m1"], P["m2"], P["I1"], P["I2"]
    m3, Iz3 = P["m3"] + P["mp"], P["Iz3"] + P["Ip"]  # payload adds to m3 and Izz3
    c = sp.cos(t2)
    design_M = {
        (0, 0): I1
        + m1 * (c1 * L1) ** 2
        + I2
        + m2 * (L1**2 + (c2 * L2) ** 2 + 2 * L1 * c2 * L2 * c)
        + Iz3
        + m3 * (L1**2 + L2**2 + 2 * L1 * L2 * c),
        (0, 1): I2 + m2 * ((c2 * L2) ** 2 + L1 * c2 * L2 * c) + Iz3 + m3 * (L2**2 + L1 * L2 * c),
        (1, 1): I2 + m2 * (c2 * L2) ** 2 + Iz3 + m3 * L2**2,
        (2, 2): m3,
        (0, 2): 0,
        (1, 2): 0,
    }
    no_motor = {P["ja1"]: 0, P["ja2"]: 0, P["ja3"]: 0}
    for (i, j), e in design_M.items():
        assert sp.simplify(dv.M[i, j].subs(no_motor) - e) == 0
        assert sp.simplify(dv.M[j, i].subs(no_motor) - e) == 0
    # reflected rotor inertia adds to the diagonal only
    for i in range(3):
        for j in range(3):
            assert sp.simplify(sp.diff(dv.M[i, j], P[f"ja{i + 1}"])) == (1 if i == j else 0)
    h = (m2 * L1 * c2 * L2 + m3 * L1 * L2) * sp.sin(t2)
    design_C = sp.Matrix([[-h * w2, -h * (w1 + w2), 0], [h * w1, 0, 0], [0, 0, 0]])
    assert sp.simplify(dv.C - design_C) == sp.zeros(3, 3)
    # default gravity (0, 0, -g0): G = (0, 0, -m3 g0)
    g0 = sp.Symbol("g0", positive=True)
    G_vert = dv.G.subs({P["gx"]: 0, P["gy"]: 0, P["gz"]: -g0})
    assert sp.simplify(G_vert - sp.Matrix([0, 0, -m3 * g0])) == sp.zeros(3, 1)


def test_derive_command_prints_latex_and_code(capsys):
    assert cli.main(["derive", "--latex"]) == 0
    out = capsys.readouterr().out
    assert "M_{11}" in out and "C_{12}" in out and "G_{3}" in out and "\\cos" in out
    assert cli.main(["derive", "--code"]) == 0
    assert "M[0, 0] =" in capsys.readouterr().out


def test_derive_without_sympy_names_the_extra(monkeypatch, capsys):
    real = builtins.__import__

    def fake(name, *a, **k):
        if name == "sympy" or name.startswith("sympy."):
            raise ImportError("No module named 'sympy'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    assert cli.main(["derive"]) == 2
    assert "scara-mj[derive]" in capsys.readouterr().err


def test_errata_page_is_generated_and_every_row_measured():
    from pathlib import Path

    from scara_mj.studies.errata import errata_markdown, measured_rows

    root = Path(__file__).resolve().parents[2]
    assert (root / "docs" / "errata.md").read_text() == errata_markdown()
    rows = measured_rows()
    assert {r[0] for r in rows} == {str(i) for i in range(1, 11)}
    for r in rows:
        err = r[4]
        assert err.startswith("inf") or float(err) > 0.01, r  # a real, measured discrepancy
