"""Generate docs/errata.md: the paper's errors, what the code does instead, and a table
of measured discrepancies (the paper's equations as printed, from
:mod:`scara_mj.model.paper_equations`, against the project's model) at a sample state.

    scara-mj errata [--write docs/errata.md]

The page is generated, never edited by hand; a test keeps the committed file equal to
this output.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..control.controllers.pd import PDGravityController
from ..control.controllers.sdc import sdc_coupled
from ..model import dynamics as dyn
from ..model import paper_equations as pe
from ..model.dynamics import AnalyticModel
from ..model.kinematics import forward_kinematics
from ..model.params import preset
from ..outputs.plots import fig_paper_gravity

__all__ = ["errata_markdown", "measured_rows", "gravity_figure", "STATE"]

# The sample state: a generic pose (at the paper's fixed-point target theta1 + theta2 =
# pi/2, which zeroes G2 of eq. 22 by accident) with some velocity.
STATE = (np.array([0.4, 0.7, 0.15]), np.array([0.5, -0.3, 0.1]))

STATIC = "# Errata in the reference paper, and what scara_mj does instead\n\nPaper: *Path Planning and SDRE control for a Pick and place SCARA Robot*.\nEach item: what the paper says, why it is wrong, what the code does.\n\n| # | Paper | Problem | scara_mj |\n|---|---|---|---|\n| 1 | G(q), eq. 22, has `g cos(theta1)` terms on the hinges | That is an arm in a vertical plane. A SCARA's hinge axes are vertical: with gravity along -z the hinges feel none of it. | Gravity is a vector (`ScaraParams.gravity`); `G = -sum_k m_k J_ck^T g` in closed form (`dynamics.gravity_vector`). Default `(0, 0, -9.81)` gives `G = (0, 0, -m3 g)`; a tilted or wall mount loads the hinges. |\n| 2 | M12, eq. 19: `m2 L1 Lc2 cos(t2) + m2 I2` | `m2 I2` is kg^2 m^2: dimensionally wrong. | `I2` (and the full M12 of docs/design.md, Conventions). |\n| 3 | M11, eq. 20: `(L1^2 + L2^2) m2` | Link 2's COM is at `c2 L2`, not at `L2`; and `2 m2 L1 L2 cos t2` should be `2 m2 L1 c2 L2 cos t2`. | `m2 (L1^2 + (c2 L2)^2 + 2 L1 c2 L2 cos t2)`. |\n| 4 | Link 3 decoupled from links 1-2 | The quill (and payload) rides at the tip of link 2: its mass adds `m3 (L1^2 + L2^2 + 2 L1 L2 cos t2)` to M11, `m3 (L2^2 + L1 L2 cos t2)` to M12, `m3 L2^2` to M22, and its axial inertia `Izz3` to all three. | Full 3x3 M(q) (`dynamics.mass_matrix`); payload mass adds to m3. |\n| 5 | k3 \"friction constant\" (Table 3) | It enters eqs. 23 and 39 as a spring `k3 z3`. | Two separate parameters: `stiffness` (MJCF `stiffness`/`springref`) and viscous `damping`. Preset `paper` uses k3 = 0.15 N/m as a spring on d3 (eq. 23); preset `realistic` uses damping instead. |\n| 6 | `Lc = 0.5 m` | Off the 0.15 m link. | Read as the fraction 0.5 (`link1_com`, `link2_com` are fractions in [0, 1]). |\n| 7 | `I = (1/3) m L^2` | That is a rod about its END; M(q) uses it about the COM. | Preset `paper` keeps (1/3) m L^2 about the COM (a stockier link) as the paper's M(q) does; preset `thin_rod` uses (1/12) m L^2. |\n| 8 | SDC entries eqs. 31-38 | Do not follow from eqs. 19-21 (gamma1, which should be det M, is garbled; B21 = `Lc2^2 m2 + I2/gamma1` misplaces the division). | A(x), B(x) are built in code from M and C (docs/design.md, SDRE), never typed in. |\n| 9 | Eq. 25 `u^T Q(x) x`; eq. 44 sums over j; step 4 missing | The effort term is `u^T R u`; the control at each step is `u = -K (x - x_ref)`. | Cost `x^T Q x + u^T R u`; law `u = u_ff - K(x)(x - x_ref)`. |\n| 10 | Eq. 1, rotation block `[[c12, -s12, 0], [s12, c12, 0], [0, 0, -1]]` | Its determinant is -1: not a rotation matrix. With alpha3 = pi the tool frame is `Rz(t1 + t2) Rx(pi) = [[c12, s12, 0], [s12, -c12, 0], [0, 0, -1]]`. | `kinematics.forward_kinematics` returns the proper rotation; a test checks it against MuJoCo's `site_xmat` and det = +1. |\n"


def _rel(a: float, b: float) -> str:
    if b == 0.0:
        return "inf (the correct value is 0)" if a != 0.0 else "0"
    return f"{abs(a - b) / abs(b):.3g}"


def _g(x: float) -> str:
    return f"{float(x) + 0.0:.6g}"  # + 0.0 turns -0.0 into 0.0


def measured_rows() -> list[tuple[str, str, str, str, str]]:
    """(erratum, quantity, paper as printed, correct (scara_mj), relative error)."""
    p = preset("paper")
    s = pe.paper_symbols(p)
    q, qd = STATE
    t1, t2, d3 = q
    w1, w2, v3 = qd
    M = dyn.mass_matrix(p, q)
    G = dyn.gravity_vector(p, q)
    rows: list[tuple[str, str, str, str, str]] = []

    def add(n, what, paper, correct, paper_text="{}", correct_text="{}", error=None):
        err = error if error is not None else _rel(paper, correct)
        rows.append((n, what, paper_text.format(_g(paper)), correct_text.format(_g(correct)), err))

    Gp = pe.G_eq22(s, t1, t2)
    add("1", "G1 (eq. 22) [N m]", Gp[0], G[0])
    add("1", "G2 (eq. 22) [N m]", Gp[1], G[1])
    Mp = pe.M_eq19_20(s, t2)
    add("2", "M12 (eq. 19) [kg m^2]", Mp[0, 1], M[0, 1])
    add("2", "the term `m2 I2` of M12 vs `I2` [kg m^2]", s.m2 * s.I2, s.I2)
    add("3", "M11 (eq. 20) [kg m^2]", Mp[0, 0], M[0, 0])
    noquill = dyn.mass_matrix(p.replace(quill_mass=1e-12, quill_inertia=1e-15), q)[:2, :2]
    e4 = np.linalg.norm(noquill - M[:2, :2]) / np.linalg.norm(M[:2, :2])
    add(
        "4",
        "hinge block of M without the quill (link 3 decoupled), Frobenius",
        noquill[1, 1],
        M[1, 1],
        "M22 = {}",
        "M22 = {}",
        error=f"{e4:.3g}",
    )
    add("5", "passive force on d3: k3 as friction (Table 3) vs as spring (eq. 23) [N]", -s.k3 * v3, -s.k3 * d3)
    lit = pe.PaperSymbols(**{**s.__dict__, "Lc2": 0.5})
    add(
        "6",
        "M22 with Lc2 = 0.5 m literally [kg m^2]",
        pe.M_eq19_20(lit, t2)[1, 1],
        pe.M_eq19_20(s, t2)[1, 1],
        correct_text="{} (Lc2 = 0.075 m)",
    )
    thin = dyn.mass_matrix(preset("thin_rod"), q)
    add(
        "7",
        "M22: (1/3) m L^2 about the COM (preset paper) vs thin rod (1/12) [kg m^2]",
        M[1, 1],
        thin[1, 1],
        correct_text="{} (thin_rod)",
    )
    sdc_p = pe.sdc_eq31_38(s, t2, w1, w2)
    A, B = sdc_coupled(AnalyticModel(p), q, qd)
    correct = {
        "gamma1": float(np.linalg.det(M[:2, :2])),
        "B21": B[3, 0],
        "B22": B[3, 1],
        "B41": B[4, 0],
        "B42": B[4, 1],
        "A22": A[3, 3],
        "A24": A[3, 4],
        "A42": A[4, 3],
        "A44": A[4, 4],
    }
    for k in ("gamma1", "B21", "B22", "B42", "A22", "A24", "A42", "A44"):
        add("8", f"{k} (eqs. 31-38)", sdc_p[k], correct[k])
    i = 1000
    add(
        "9",
        f"eq. 44 summed over j = 1..i: u after i = {i} steps (1 s at 1 kHz), per unit of the LQR u",
        float(i),
        1.0,
        correct_text="1",
    )
    add(
        "10",
        "det of the rotation block of eq. 1",
        float(np.linalg.det(pe.R_eq1(t1, t2))),
        float(np.linalg.det(forward_kinematics(p, q)[:3, :3])),
    )
    return rows


def errata_markdown(figure: str | None = "paper_gravity.png") -> str:
    """The errata page (docs/errata.md) with the measured table; ``figure``: the name of the gravity figure
    it shows."""
    q, qd = STATE
    lines = [
        STATIC.rstrip(),
        "",
        "## Measured discrepancies",
        "",
        "Generated by `scara-mj errata --write docs/errata.md` (do not edit by hand). The paper's",
        "equations are typed in as printed (`scara_mj/paper_equations.py`, used only here) and",
        "evaluated for the `paper` preset (Lc read as the fraction 0.5 of L, g = 9.81 m/s^2) at",
        f"q = ({q[0]:.6g}, {q[1]:.6g}, {q[2]:.6g}), qd = ({qd[0]:.6g}, {qd[1]:.6g}, {qd[2]:.6g});",
        '"correct" is the project\'s model (closed form, checked against MuJoCo and the symbolic',
        "derivation). Relative error = |paper - correct| / |correct|.",
        "",
        "| erratum | quantity | paper (as printed) | correct (scara_mj) | relative error |",
        "|---|---|---|---|---|",
    ]
    for r in measured_rows():
        lines.append("| " + " | ".join(r) + " |")
    if figure:
        lines += [
            "",
            "What the paper's G(q) (eq. 22) would do to a horizontal SCARA: torques on hinges that",
            "gravity cannot load, and the position error a PD controller would keep if it used eq. 22",
            "as its gravity compensation:",
            "",
            f"![paper gravity](figures/{figure})",
        ]
    return "\n".join(lines) + "\n"


def gravity_figure(path: str | Path) -> list[Path]:
    """The paper's G(q) on a horizontal SCARA, and the PD steady-state error it would cause
    (computed here, drawn by :func:`scara_mj.outputs.plots.fig_paper_gravity`)."""
    p = preset("paper")
    s = pe.paper_symbols(p)
    kp = PDGravityController().kp
    th1 = np.linspace(-math.pi, math.pi, 361)
    curves = {t2: np.array([pe.G_eq22(s, a, t2) for a in th1]) for t2 in (0.0, math.pi / 6, math.pi / 2)}
    return fig_paper_gravity(th1, curves, float(kp[0]), Path(path).with_suffix(""))
