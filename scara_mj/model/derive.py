"""Symbolic derivation of the SCARA's dynamics from its DH table (sympy, the ``derive`` extra).

Steps, as a textbook (and the paper) would do them, but by machine:

1. DH chain ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with rows
   ``(a, alpha, d, theta) = (L1, 0, d1, t1), (L2, pi, 0, t2), (0, 0, d3, 0)``. The paper
   puts alpha = pi on row 3; on row 2 it makes the slide axis point down, so d3 is
   positive downwards and the tool transform is the paper's eq. 1 (with a proper
   rotation block, erratum 10).
2. COM positions from partial transforms (link i's COM at c_i L_i along its x axis; the
   quill's at L3/2 above the tool point; the payload at the tool point) and the angular
   velocities (every body turns about the vertical: w1 = t1', w2 = w3 = t1' + t2').
3. The Lagrangian L = T - V with T = sum 1/2 (m v^2 + I w^2), V = -sum m g . p (g a
   symbolic vector), plus the spring potential 1/2 sum k (q - q_ref)^2 and the Rayleigh
   dissipation 1/2 sum b qd^2 for the passive forces.
4. M = d^2 T / d qd^2, C from the Christoffel symbols of M, G = dV_gravity / dq, and the
   SDC pair A(x), B(x) of the tracking-error dynamics (docs/design.md, SDRE).

Nothing here uses :mod:`scara_mj.model.dynamics`: the two are compared in the tests (and with
MuJoCo), so that a change to either alone fails.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

__all__ = ["require_sympy", "derive", "Derivation", "lambdified", "param_values", "latex_report", "code_report"]


def require_sympy():
    """The ``sympy`` module, or ImportError saying how to install it (the ``derive`` extra)."""
    try:
        import sympy
    except ImportError:
        raise ImportError("the symbolic derivation needs sympy: pip install 'scara-mj[derive]'") from None
    return sympy


@dataclass
class Derivation:
    """What :func:`derive` returns: the symbols and the sympy matrices M, C, G, passive forces, the SDC
    pair."""

    q: tuple
    qd: tuple
    params: dict  # name -> sympy Symbol
    T_tool: Any  # 4x4 tool transform (sympy matrices: typed Any)
    M: Any  # 3x3
    C: Any  # 3x3
    G: Any  # 3x1
    passive: Any  # 3x1
    lagrangian: Any
    A: Any  # 6x6
    B: Any  # 6x3
    det_M12: Any  # determinant of the hinge block (the paper's gamma1)


def _dh(sp, a, alpha, d, theta):
    ct, st, ca, sa = sp.cos(theta), sp.sin(theta), sp.cos(alpha), sp.sin(alpha)
    return sp.Matrix([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])


@lru_cache(maxsize=1)
def derive() -> Derivation:
    """M(q), C(q, qd), G(q) and the passive forces derived symbolically from the DH table by Euler-Lagrange
    (sympy), with the SDC pair."""
    sp = require_sympy()
    t1, t2, d3 = sp.symbols("theta1 theta2 d3", real=True)
    w1, w2, v3 = sp.symbols("thetadot1 thetadot2 ddot3", real=True)
    names = "L1 L2 L3 d1 m1 m2 m3 mp c1 c2 I1 I2 Iz3 Ip gx gy gz k1 k2 k3 r1 r2 r3 b1 b2 b3 ja1 ja2 ja3"
    P = {n: sp.Symbol(n, real=True) for n in names.split()}
    L1, L2, L3, d1 = P["L1"], P["L2"], P["L3"], P["d1"]
    q, qd = sp.Matrix([t1, t2, d3]), sp.Matrix([w1, w2, v3])

    A1 = _dh(sp, L1, 0, d1, t1)
    A2 = _dh(sp, L2, sp.pi, 0, t2)
    A3 = _dh(sp, 0, 0, d3, 0)
    T_tool = sp.simplify(A1 * A2 * A3)

    def point(T, local):
        return (T * sp.Matrix([local[0], local[1], local[2], 1]))[:3, 0]

    # COMs: link 1 at c1 L1 along x1 (partial transform: stop before Tx(L1)).
    p1 = point(_dh(sp, 0, 0, d1, t1), (P["c1"] * L1, 0, 0))
    p2 = point(A1 * _dh(sp, 0, 0, 0, t2), (P["c2"] * L2, 0, 0))
    tool = point(T_tool, (0, 0, 0))
    p3 = point(T_tool, (0, 0, -L3 / 2))  # tool z points down: -L3/2 is above
    pp = tool
    bodies = [  # (mass, COM, vertical angular velocity, vertical inertia)
        (P["m1"], p1, w1, P["I1"]),
        (P["m2"], p2, w1 + w2, P["I2"]),
        (P["m3"], p3, w1 + w2, P["Iz3"]),
        (P["mp"], pp, w1 + w2, P["Ip"]),
    ]
    g = sp.Matrix([P["gx"], P["gy"], P["gz"]])
    # Reflected rotor inertias (DC motors through their gears): 1/2 ja_i qd_i^2 each.
    T_kin = sum(sp.Rational(1, 2) * P[f"ja{i + 1}"] * qd[i] ** 2 for i in range(3))
    V_grav = 0
    for m, p, w, Izz in bodies:
        v = p.jacobian(q) * qd
        T_kin += sp.Rational(1, 2) * m * (v.T * v)[0, 0] + sp.Rational(1, 2) * Izz * w**2
        V_grav += -m * (g.T * p)[0, 0]
    K = [P["k1"], P["k2"], P["k3"]]
    qref = [P["r1"], P["r2"], P["r3"]]
    Dm = [P["b1"], P["b2"], P["b3"]]
    V_spring = sum(sp.Rational(1, 2) * K[i] * (q[i] - qref[i]) ** 2 for i in range(3))
    Rayleigh = sum(sp.Rational(1, 2) * Dm[i] * qd[i] ** 2 for i in range(3))
    lagrangian = T_kin - V_grav - V_spring

    M = sp.hessian(T_kin, qd).applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
    n = 3
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sp.trigsimp(
                sp.expand(
                    sum(
                        sp.Rational(1, 2)
                        * (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j]) - sp.diff(M[i, j], q[k]))
                        * qd[i]
                        for i in range(n)
                    )
                )
            )
    G = sp.Matrix([sp.trigsimp(sp.expand(sp.diff(V_grav, q[i]))) for i in range(n)])
    passive = sp.Matrix([-sp.diff(V_spring, q[i]) - sp.diff(Rayleigh, qd[i]) for i in range(n)])

    # SDC of the tracking-error dynamics, built from M and C (never typed in: erratum 8).
    M12 = M[:2, :2]
    det12 = sp.factor(sp.trigsimp(sp.expand(M12.det())))
    Minv = sp.zeros(3, 3)
    Minv[:2, :2] = sp.Matrix([[M12[1, 1], -M12[0, 1]], [-M12[1, 0], M12[0, 0]]]) / det12
    Minv[2, 2] = 1 / M[2, 2]
    Ks, D = sp.diag(*K), sp.diag(*Dm)
    A = sp.zeros(6, 6)
    A[:3, 3:] = sp.eye(3)
    A[3:, :3] = -Minv * Ks
    A[3:, 3:] = -Minv * (C + D)
    B = sp.zeros(6, 3)
    B[3:, :] = Minv
    return Derivation((t1, t2, d3), (w1, w2, v3), P, T_tool, M, C, G, passive, lagrangian, A, B, det12)


def param_values(p) -> dict:
    """Numbers for the derivation's symbols from a :class:`~scara_mj.model.params.ScaraParams`."""
    return {
        "L1": p.link1_length,
        "L2": p.link2_length,
        "L3": p.quill_length,
        "d1": p.base_height,
        "m1": p.link1_mass,
        "m2": p.link2_mass,
        "m3": p.quill_mass,
        "mp": p.payload_mass,
        "c1": p.link1_com,
        "c2": p.link2_com,
        "I1": p.link1_inertia,
        "I2": p.link2_inertia,
        "Iz3": p.quill_inertia,
        "Ip": p.payload_inertia,
        "gx": p.gravity[0],
        "gy": p.gravity[1],
        "gz": p.gravity[2],
        "k1": p.stiffness[0],
        "k2": p.stiffness[1],
        "k3": p.stiffness[2],
        "r1": p.spring_ref[0],
        "r2": p.spring_ref[1],
        "r3": p.spring_ref[2],
        "b1": p.damping[0],
        "b2": p.damping[1],
        "b3": p.damping[2],
        "ja1": p.armature[0],
        "ja2": p.armature[1],
        "ja3": p.armature[2],
    }


@lru_cache(maxsize=1)
def lambdified():
    """numpy functions ``f(q, qd, params_dict) -> array`` for M, C, G, passive, A, B, T_tool."""
    sp = require_sympy()
    dv = derive()
    syms = list(dv.q) + list(dv.qd) + list(dv.params.values())
    names = list(dv.params)
    out = {}
    for key in ("M", "C", "G", "passive", "A", "B", "T_tool"):
        f = sp.lambdify(syms, getattr(dv, key), "numpy")

        def call(q, qd, pv, _f=f):
            import numpy as np

            return np.array(_f(*q, *qd, *[pv[n] for n in names]), dtype=float)

        out[key] = call
    return out


def _collect(sp, e, dv):
    P = dv.params
    return sp.collect(sp.expand(e), [P["m1"], P["m2"], P["m3"], P["mp"], P["I1"], P["I2"], P["Iz3"], P["Ip"]])


def latex_report() -> str:
    """The derived M, C, G as LaTeX lines (``scara-mj derive --latex``)."""
    sp = require_sympy()
    dv = derive()
    lines = ["% scara-mj derive --latex: M(q), C(q, qd), G(q) from the DH table by Euler-Lagrange (sympy)"]
    for i in range(3):
        for j in range(i, 3):
            lines.append(f"M_{{{i + 1}{j + 1}}} = {sp.latex(_collect(sp, dv.M[i, j], dv))}")
    for i in range(3):
        for j in range(3):
            if dv.C[i, j] != 0:
                lines.append(f"C_{{{i + 1}{j + 1}}} = {sp.latex(sp.factor(dv.C[i, j]))}")
    for i in range(3):
        lines.append(
            f"G_{{{i + 1}}} = "
            f"{sp.latex(sp.collect(sp.expand(dv.G[i]), [dv.params['gx'], dv.params['gy'], dv.params['gz']]))}"
        )
    lines.append(f"\\gamma_1 = \\det M_{{1:2,1:2}} = {sp.latex(dv.det_M12)}")
    return "\n".join(lines)


def code_report() -> str:
    """The derived M, C, G as Python expressions (``scara-mj derive --code``)."""
    sp = require_sympy()
    dv = derive()
    lines = ["# scara-mj derive --code: the derived model as Python (numpy) expressions", "import math", ""]
    for name, mat in (("M", dv.M), ("C", dv.C), ("G", dv.G), ("passive", dv.passive)):
        for idx in range(len(mat)):
            e = mat[idx]
            if e != 0:
                i, j = divmod(idx, mat.shape[1])
                lab = f"{name}[{i}, {j}]" if mat.shape[1] > 1 else f"{name}[{i}]"
                lines.append(f"{lab} = {sp.pycode(_collect(sp, e, dv) if name == 'M' else e)}")
    return "\n".join(lines)
