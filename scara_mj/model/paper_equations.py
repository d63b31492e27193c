"""The paper's equations typed in AS PUBLISHED, errors included.

Used ONLY to measure the errata (``scara-mj errata``, docs/errata.md); no simulation,
controller or test of the model uses them. Symbols as in the paper: ``Lc1``, ``Lc2`` are
COM distances (m), ``I1``, ``I2`` the link inertias, ``g`` > 0 the gravity magnitude,
states ``t1, t2`` (rad), ``w1, w2`` (rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PaperSymbols", "paper_symbols", "M_eq19_20", "C_eq21", "G_eq22", "tau3_eq23", "sdc_eq31_38", "R_eq1"]


@dataclass(frozen=True)
class PaperSymbols:
    """The paper's symbols (Table 3) as it uses them, from a parameter set."""

    L1: float
    L2: float
    m1: float
    m2: float
    m3: float
    Lc1: float
    Lc2: float
    I1: float
    I2: float
    k3: float
    g: float


def paper_symbols(p) -> PaperSymbols:
    """The paper's symbols for a ScaraParams (Lc read as c L, as the project reads it)."""
    return PaperSymbols(
        p.link1_length,
        p.link2_length,
        p.link1_mass,
        p.link2_mass,
        p.quill_mass,
        p.link1_com * p.link1_length,
        p.link2_com * p.link2_length,
        p.link1_inertia,
        p.link2_inertia,
        p.stiffness[2],
        float(np.linalg.norm(p.gravity)),
    )


def M_eq19_20(s: PaperSymbols, t2: float) -> np.ndarray:
    """Eqs. (19)-(20): the 2x2 inertia matrix of links 1-2, as printed."""
    c2 = math.cos(t2)
    M11 = 2 * s.m2 * s.L1 * s.L2 * c2 + (s.L1**2 + s.L2**2) * s.m2 + s.m1 * s.Lc1**2 + s.I1 + s.I2
    M12 = s.m2 * s.L1 * s.Lc2 * c2 + s.m2 * s.I2
    M22 = s.m2 * s.Lc2**2 + s.I2
    return np.array([[M11, M12], [M12, M22]])


def C_eq21(s: PaperSymbols, t2: float, w1: float, w2: float) -> np.ndarray:
    """Eq. (21), as printed."""
    h = s.m2 * s.L1 * s.Lc2 * math.sin(t2)
    return np.array([[-h * w2, -h * (w1 + w2)], [h * w1, 0.0]])


def G_eq22(s: PaperSymbols, t1: float, t2: float) -> np.ndarray:
    """Eq. (22), as printed (an arm in a vertical plane)."""
    G1 = s.g * (
        (math.cos(t2) * s.m2 * s.L2 + s.m2 * s.L1 + s.m1 * s.Lc1) * math.cos(t1)
        - s.m2 * s.Lc2 * math.sin(t1) * math.sin(t2)
    )
    G2 = s.g * s.m2 * s.Lc2 * (math.cos(t1) * math.cos(t2) - math.sin(t1) * math.sin(t2))
    return np.array([G1, G2])


def tau3_eq23(s: PaperSymbols, z3: float, z3dd: float) -> float:
    """Eq. (23): m3 z3'' + k3 z3 - m3 g = tau3 (k3 enters as a spring)."""
    return s.m3 * z3dd + s.k3 * z3 - s.m3 * s.g


def sdc_eq31_38(s: PaperSymbols, t2: float, w1: float, w2: float) -> dict[str, float]:
    """Eqs. (31)-(38): the SDC entries and gamma1, as printed."""
    L1, L2, Lc1, Lc2, m1, m2, I1, I2 = s.L1, s.L2, s.Lc1, s.Lc2, s.m1, s.m2, s.I1, s.I2
    st, ct = math.sin(t2), math.cos(t2)
    g1 = (
        I2 * ((2 * Lc2**2 + L1**2) * m2 + Lc1**2 * m1 + I2 + I1 - I2 * m2**2)
        + 2 * m2 * L1 * L2 * ct * (L2 - m2 * Lc2)
        - m2**2 * L1**2 * L2**2 * ct**2
        + Lc2**2 * m1 * (2 * m2 * L1 * (L2 - Lc2) * ct + (L1**2 - 2 * I2) * m2 + Lc1**2 * m1 + I1)
    )
    A22 = L1 * (m2 * L1 * Lc2 * st * w1 + ((w1 + 2 * w2) * Lc2**2 + I2 * w1) * m2 + 2 * I2 * w2) * m2 * Lc2 * st / g1
    A24 = w2 * st * m2 * L1 * Lc2 * (Lc2**2 * m2 + I2) / g1
    A42 = (-2 * w2 * L1 * Lc2 * st * m2**2 * (L1 * Lc2 * ct + Lc2**2 + I2) / g1) + (
        -2 * m2 * L1 * L2 * ct + (Lc2**2 + L1**2) * m2 + Lc1**2 * m2 + I2 + I1
    ) * w1 * st * m2 * L1 * Lc2 / g1
    A44 = -(m2**2) * L1 * Lc2 * st * w2 * (L1 * Lc2 * ct - Lc2**2 + I2) / g1
    B21 = Lc2**2 * m2 + I2 / g1
    B22 = -m2 * (L1 * Lc2 * ct + Lc2**2 + I2) / g1
    B42 = 2 * m2 * L1 * L2 * ct + (Lc2**2 + L1**2) * m2 + Lc1**2 * m1 + I2 + I2 / g1
    return {
        "A22": A22,
        "A24": A24,
        "A42": A42,
        "A44": A44,
        "B21": B21,
        "B22": B22,
        "B41": B22,
        "B42": B42,
        "gamma1": g1,
    }


def R_eq1(t1: float, t2: float) -> np.ndarray:
    """The rotation block of eq. (1), as printed."""
    c, s = math.cos(t1 + t2), math.sin(t1 + t2)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, -1.0]])
