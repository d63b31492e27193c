"""DC motor actuators (the paper's "next step"): armature circuit, gear, friction, limits.

Per joint, a brushed DC motor through a gear of ratio N (and, for the quill, a lead screw
of lead ``lead`` m/rev, so N counts motor radians per metre):

    L di/dt = V - R i - Ke N qd                 (electrical, integrated by the plant)
    tau_joint = eta N Kt i                       (applied through the MuJoCo actuator)
    reflected inertia N^2 J  -> MJCF ``armature`` (and the analytic M)
    viscous friction N^2 b   -> joint ``damping``  (and the analytic passive forces)
    Coulomb friction N tau_c -> joint ``frictionloss`` (MuJoCo only)

Limits: ``|V|`` <= V_max (the driver's supply) and ``|i|`` <= I_max (the driver limits the voltage
so that the current cannot exceed it).

The preset :func:`pololu_37d_drives` uses the Pololu 37D Metal Gearmotors datasheet (rev 1.2,
12 V versions): stall current 5.5 A at 12 V, no-load current 0.2 A; 30:1: 330 rpm no-load,
140 kg mm stall torque; 1:1 (no gearbox): 10,000 rpm, 5 kg mm. R, Ke, Kt and eta are derived
from those figures; the datasheet gives neither inductance nor rotor inertia: L = 2 mH and
J = 1e-6 kg m^2 are ESTIMATES for a 37 mm motor, as are the lead-screw figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .params import ScaraParams

__all__ = ["Motor", "Drives", "pololu_37d_drives", "with_drives"]


@dataclass(frozen=True)
class Motor:
    """One motor and its transmission (SI units; N in motor rad per joint rad or per m)."""

    R: float  # armature resistance, ohm
    L: float  # armature inductance, H
    Kt: float  # torque constant, N m / A
    Ke: float  # back-EMF constant, V s / rad
    J: float  # rotor inertia, kg m^2
    N: float  # transmission ratio
    eta: float  # transmission efficiency, (0, 1]
    b: float  # viscous friction at the motor shaft, N m s / rad
    tau_c: float  # Coulomb friction at the motor shaft, N m
    V_max: float  # supply voltage, V
    I_max: float  # current limit, A
    name: str = ""

    def __post_init__(self):
        for f in ("R", "L", "Kt", "Ke", "J", "N", "V_max", "I_max"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"motor {self.name!r}: {f} = {v!r} must be > 0")
        if not 0 < self.eta <= 1:
            raise ValueError(f"motor {self.name!r}: eta = {self.eta!r} must lie in (0, 1]")
        for f in ("b", "tau_c"):
            if not getattr(self, f) >= 0:
                raise ValueError(f"motor {self.name!r}: {f} must be >= 0")

    @property
    def k_tau(self) -> float:
        """Joint force per ampere, eta N Kt."""
        return self.eta * self.N * self.Kt

    @property
    def k_emf(self) -> float:
        """Back-EMF per joint velocity, Ke N."""
        return self.Ke * self.N

    @property
    def tau_time(self) -> float:
        """Electrical time constant L / R, s."""
        return self.L / self.R


@dataclass(frozen=True)
class Drives:
    """Three DC motors with their gearheads and drivers, one per joint."""

    motors: tuple[Motor, Motor, Motor]
    source: str = ""

    def vec(self, attr: str) -> np.ndarray:
        """The motors' attribute ``attr`` as a (3,) array (joint order)."""
        return np.array([getattr(m, attr) for m in self.motors], float)


def _pololu_37d(
    ratio: float, no_load_rpm: float, stall_kgmm: float, name: str, *, extra_N: float = 1.0, extra_eta: float = 1.0
) -> Motor:
    V, I_stall, I_nl = 12.0, 5.5, 0.2
    R = V / I_stall
    w_nl = no_load_rpm * 2 * math.pi / 60.0  # output shaft, rad/s
    Ke_out = (V - R * I_nl) / w_nl  # V s/rad at the gearbox output
    Ke = Ke_out / ratio  # motor shaft (SI: Kt = Ke)
    tau_stall = stall_kgmm * 9.80665e-3  # N m at the output
    eta_gear = min(1.0, tau_stall / ((I_stall - I_nl) * Ke_out))
    tau_c = Ke * I_nl  # no-load current -> friction torque
    return Motor(
        R=R,
        L=2e-3,
        Kt=Ke,
        Ke=Ke,
        J=1e-6,
        N=ratio * extra_N,
        eta=eta_gear * extra_eta,
        b=0.0,
        tau_c=tau_c,
        V_max=V,
        I_max=I_stall,
        name=name,
    )


def pololu_37d_drives() -> Drives:
    """Joints 1 and 2: Pololu 37D 30:1 12 V gearmotors. Quill: a 37D motor without gearbox
    on an 8 mm-lead screw (N = 2 pi / 0.008 rad/m, screw efficiency 0.4, both estimates)."""
    lead = 0.008
    return Drives(
        (
            _pololu_37d(30.0, 330.0, 140.0, "Pololu 37D 30:1 (joint 1)"),
            _pololu_37d(30.0, 330.0, 140.0, "Pololu 37D 30:1 (joint 2)"),
            _pololu_37d(
                1.0, 10000.0, 5.0, "Pololu 37D 1:1 + 8 mm lead screw (quill)", extra_N=2 * math.pi / lead, extra_eta=0.4
            ),
        ),
        source="Pololu 37D Metal Gearmotors datasheet, rev 1.2 (12 V); L, J and the lead screw estimated",
    )


def with_drives(p: ScaraParams, drives: Drives) -> ScaraParams:
    """The arm with the motors' reflected inertia, friction and force limits (k_tau I_max)."""
    N, J, b, tc = drives.vec("N"), drives.vec("J"), drives.vec("b"), drives.vec("tau_c")
    return replace(
        p,
        armature=tuple(np.asarray(p.armature) + N**2 * J),
        damping=tuple(np.asarray(p.damping) + N**2 * b),
        frictionloss=tuple(np.asarray(p.frictionloss) + N * tc),
        force_limits=tuple(drives.vec("k_tau") * drives.vec("I_max")),
        name=f"{p.name}+motors",
    )
