"""DC motor actuators (the paper's "next step"): armature circuit, gear, friction, limits.

Per joint, a brushed DC motor through a gear of ratio N (and, for the quill, a lead screw
of lead ``lead`` m/rev, so N counts motor radians per metre):

    L di/dt = V - R i - Ke N qd                 (electrical, integrated by the plant)
    tau_joint = eta N Kt i                       (applied through the MuJoCo actuator)
    reflected inertia N^2 J  -> MJCF ``armature`` (and the analytic M)
    viscous friction N^2 b   -> joint ``damping``  (and the analytic passive forces)
    Coulomb friction N tau_c -> joint ``frictionloss`` (MuJoCo only)

Limits: |V| <= V_max (the driver's supply) and |i| <= I_max (the driver limits the voltage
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

__all__ = ["Motor", "Drives", "pololu_37d_drives", "with_drives", "MotorPlant", "CascadeController",
           "VoltageSDREController", "motor_metrics"]


@dataclass(frozen=True)
class Motor:
    """One motor and its transmission (SI units; N in motor rad per joint rad or per m)."""

    R: float            # armature resistance, ohm
    L: float            # armature inductance, H
    Kt: float           # torque constant, N m / A
    Ke: float           # back-EMF constant, V s / rad
    J: float            # rotor inertia, kg m^2
    N: float            # transmission ratio
    eta: float          # transmission efficiency, (0, 1]
    b: float            # viscous friction at the motor shaft, N m s / rad
    tau_c: float        # Coulomb friction at the motor shaft, N m
    V_max: float        # supply voltage, V
    I_max: float        # current limit, A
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
    motors: tuple[Motor, Motor, Motor]
    source: str = ""

    def vec(self, attr: str) -> np.ndarray:
        return np.array([getattr(m, attr) for m in self.motors], float)


def _pololu_37d(ratio: float, no_load_rpm: float, stall_kgmm: float, name: str, *, extra_N: float = 1.0,
                extra_eta: float = 1.0) -> Motor:
    V, I_stall, I_nl = 12.0, 5.5, 0.2
    R = V / I_stall
    w_nl = no_load_rpm * 2 * math.pi / 60.0              # output shaft, rad/s
    Ke_out = (V - R * I_nl) / w_nl                        # V s/rad at the gearbox output
    Ke = Ke_out / ratio                                   # motor shaft (SI: Kt = Ke)
    tau_stall = stall_kgmm * 9.80665e-3                   # N m at the output
    eta_gear = min(1.0, tau_stall / ((I_stall - I_nl) * Ke_out))
    tau_c = Ke * I_nl                                     # no-load current -> friction torque
    return Motor(R=R, L=2e-3, Kt=Ke, Ke=Ke, J=1e-6, N=ratio * extra_N, eta=eta_gear * extra_eta, b=0.0,
                 tau_c=tau_c, V_max=V, I_max=I_stall, name=name)


def pololu_37d_drives() -> Drives:
    """Joints 1 and 2: Pololu 37D 30:1 12 V gearmotors. Quill: a 37D motor without gearbox
    on an 8 mm-lead screw (N = 2 pi / 0.008 rad/m, screw efficiency 0.4, both estimates)."""
    lead = 0.008
    return Drives((
        _pololu_37d(30.0, 330.0, 140.0, "Pololu 37D 30:1 (joint 1)"),
        _pololu_37d(30.0, 330.0, 140.0, "Pololu 37D 30:1 (joint 2)"),
        _pololu_37d(1.0, 10000.0, 5.0, "Pololu 37D 1:1 + 8 mm lead screw (quill)", extra_N=2 * math.pi / lead,
                    extra_eta=0.4),
    ), source="Pololu 37D Metal Gearmotors datasheet, rev 1.2 (12 V); L, J and the lead screw estimated")


def with_drives(p: ScaraParams, drives: Drives) -> ScaraParams:
    """The arm with the motors' reflected inertia, friction and force limits (k_tau I_max)."""
    N, J, b, tc = drives.vec("N"), drives.vec("J"), drives.vec("b"), drives.vec("tau_c")
    return replace(p, armature=tuple(np.asarray(p.armature) + N**2 * J),
                   damping=tuple(np.asarray(p.damping) + N**2 * b),
                   frictionloss=tuple(np.asarray(p.frictionloss) + N * tc),
                   force_limits=tuple(drives.vec("k_tau") * drives.vec("I_max")),
                   name=f"{p.name}+motors")


class MotorPlant:
    """The MuJoCo arm driven by three DC motors: the input is the voltage (3,).

    Each physics substep h integrates the armature current exactly for the voltage and the
    joint velocity held over h (i -> i_ss + (i - i_ss) exp(-h R / L)), and applies the
    mean motor force over h through the actuators. The driver saturates |V| at V_max and
    limits the voltage so that the steady current stays within I_max.
    """

    kind = "mujoco+motors"

    def __init__(self, params: ScaraParams, drives: Drives, physics_rate: float = 2000.0, integrator: str = "RK4",
                 model=None):
        from .sim import MujocoPlant

        self.drives = drives
        self.params = params
        self.inner = MujocoPlant(params, physics_rate=physics_rate, integrator=integrator, model=model)
        self.m, self.d, self.site = self.inner.m, self.inner.d, self.inner.site
        self.physics_rate = physics_rate
        self.R, self.Lh = drives.vec("R"), drives.vec("L")
        self.k_tau, self.k_emf = drives.vec("k_tau"), drives.vec("k_emf")
        self.V_max, self.I_max = drives.vec("V_max"), drives.vec("I_max")
        self.input_limits = self.V_max
        self.i = np.zeros(3)
        self.history: dict[str, list] = {"current": [], "voltage": [], "torque": [], "power": []}

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)):
        self.inner.reset(q0, qd0)
        self.i = np.zeros(3)
        for v in self.history.values():
            v.clear()

    def sensors(self) -> dict:
        return {"current": self.i.copy()}

    def step(self, V, dt):
        import mujoco

        n = int(round(dt * self.physics_rate))
        h = 1.0 / self.physics_rate
        V = np.clip(np.asarray(V, float), -self.V_max, self.V_max)
        a = np.exp(-h * self.R / self.Lh)
        avg = (1.0 - a) / (h * self.R / self.Lh)
        i_sum = np.zeros(3)
        V_used = np.zeros(3)
        for _ in range(n):
            emf = self.k_emf * self.d.qvel[:3]
            # driver current limit: keep the steady current within +-I_max
            Vk = np.clip(V, emf - self.R * self.I_max, emf + self.R * self.I_max)
            i_ss = (Vk - emf) / self.R
            i_mean = i_ss + (self.i - i_ss) * avg
            self.i = i_ss + (self.i - i_ss) * a
            self.d.ctrl[:3] = self.k_tau * i_mean
            mujoco.mj_step(self.m, self.d)
            i_sum += i_mean
            V_used += Vk
        i_mean = i_sum / n
        self.history["current"].append(self.i.copy())
        self.history["voltage"].append(V_used / n)
        self.history["torque"].append(self.k_tau * i_mean)
        self.history["power"].append(V_used / n * i_mean)

    @property
    def time(self):
        return self.inner.time

    def state(self):
        return self.inner.state()

    def tool(self):
        return self.inner.tool()

    def full_qpos(self):
        return self.inner.full_qpos()


class CascadeController:
    """Torque controller (any registered one, e.g. SDRE) -> current reference -> current loop
    -> voltage: V = R i_ref + Ke N qd + k_i (i_ref - i) + L di_ref/dt (the motor model inverted,
    plus proportional current feedback). Needs the plant's current (``observe``)."""

    name = "cascade"

    def __init__(self, drives: Drives, torque_controller="sdre", current_gain: float = 0.5, **settings):
        from .controllers import make_controller

        self.drives = drives
        self.inner = make_controller(torque_controller, **settings)
        self.name = f"cascade({getattr(self.inner, 'name', type(self.inner).__name__)})"
        self.kc = float(current_gain)
        self.R, self.Lh = drives.vec("R"), drives.vec("L")
        self.k_tau, self.k_emf, self.I_max = drives.vec("k_tau"), drives.vec("k_emf"), drives.vec("I_max")

    def reset(self, model, dt):
        self.inner.reset(model, dt)
        self.dt = dt
        self.i_meas = np.zeros(3)
        self.i_ref_prev = None

    def update_model(self, model):
        if hasattr(self.inner, "update_model"):
            self.inner.update_model(model)

    def set_goal(self, q):
        if hasattr(self.inner, "set_goal"):
            self.inner.set_goal(q)

    def observe(self, sensors: dict):
        self.i_meas = np.asarray(sensors["current"], float)

    def diagnostics(self):
        return self.inner.diagnostics() if hasattr(self.inner, "diagnostics") else {}

    def __call__(self, t, q, qd, ref):
        tau = np.asarray(self.inner(t, q, qd, ref), float)
        i_ref = np.clip(tau / self.k_tau, -self.I_max, self.I_max)
        di = np.zeros(3) if self.i_ref_prev is None else (i_ref - self.i_ref_prev) / self.dt
        self.i_ref_prev = i_ref
        return self.R * i_ref + self.k_emf * np.asarray(qd, float) + self.kc * (i_ref - self.i_meas) + self.Lh * di


class VoltageSDREController:
    """SDRE on the augmented state (e, e', i - i_ff) with the voltage as the input.

        M e'' = k_tau (i - i_ff) - (C + D) e' - K_s e,     L i' = V - R i - k_emf qd

    so x' = A(x) x + B v with A = [[0, I, 0], [-M^-1 K_s, -M^-1 (C + D), M^-1 k_tau],
    [0, -L^-1 k_emf, -L^-1 R]], B = [0; 0; L^-1], v = V - V_ff, V_ff = R i_ff + k_emf qd,
    i_ff = u_ff / k_tau (the torque feedforward of DESIGN section 3). CARE by warm-started
    Newton-Kleinman (9 states), checked, scipy fallback."""

    name = "sdre_voltage"

    def __init__(self, drives: Drives, q_weights=(9.0, 9.0, 1.0e4), v_weights=(0.01, 0.01, 1.0),
                 i_weights=(0.01, 0.01, 0.01), r_weights=(0.01, 0.01, 0.01)):
        self.drives = drives
        self.Q = np.diag(np.concatenate([q_weights, v_weights, i_weights]).astype(float))
        self.Rw = np.diag(np.asarray(r_weights, float))
        self.R, self.Lh = drives.vec("R"), drives.vec("L")
        self.k_tau, self.k_emf, self.I_max = drives.vec("k_tau"), drives.vec("k_emf"), drives.vec("I_max")

    def reset(self, model, dt):
        from .riccati import CareStats

        self.model, self.dt = model, dt
        self.P = None
        self.stats = CareStats()
        self.i_meas = np.zeros(3)

    def update_model(self, model):
        self.model = model

    def observe(self, sensors):
        self.i_meas = np.asarray(sensors["current"], float)

    def diagnostics(self):
        return {"care_fallbacks": float(self.stats.fallbacks)}

    def __call__(self, t, q, qd, ref):
        from .controllers.sdre import feedforward_torque
        from .riccati import solve_care

        q, qd = np.asarray(q, float), np.asarray(qd, float)
        m = self.model
        Minv = np.linalg.inv(m.M(q))
        A = np.zeros((9, 9))
        A[:3, 3:6] = np.eye(3)
        A[3:6, :3] = -Minv @ m.stiffness_matrix()
        A[3:6, 3:6] = -Minv @ (m.C(q, qd) + m.damping_matrix())
        A[3:6, 6:] = Minv * self.k_tau
        A[6:, 3:6] = -np.diag(self.k_emf / self.Lh)
        A[6:, 6:] = -np.diag(self.R / self.Lh)
        B = np.zeros((9, 3))
        B[6:, :] = np.diag(1.0 / self.Lh)
        self.P = solve_care(A, B, self.Q, self.Rw, method="newton", P0=self.P, stats=self.stats)
        K = np.linalg.solve(self.Rw, B.T @ self.P)
        i_ff = np.clip(feedforward_torque(m, q, qd, ref) / self.k_tau, -self.I_max, self.I_max)
        x = np.concatenate([q - ref.q, qd - ref.qd, self.i_meas - i_ff])
        return self.R * i_ff + self.k_emf * qd - K @ x


def motor_metrics(plant: MotorPlant, dt: float) -> dict:
    """Peak |V|, |i|, |tau|, electrical power and energy per joint along the run."""
    H = {k: np.array(v) for k, v in plant.history.items()}
    return {"peak_voltage_V": np.abs(H["voltage"]).max(axis=0).tolist(),
            "peak_current_A": np.abs(H["current"]).max(axis=0).tolist(),
            "rms_current_A": np.sqrt(np.mean(H["current"] ** 2, axis=0)).tolist(),
            "peak_motor_force": np.abs(H["torque"]).max(axis=0).tolist(),
            "peak_power_W": np.abs(H["power"]).max(axis=0).tolist(),
            "electrical_energy_J": (np.sum(np.abs(H["power"]), axis=0) * dt).tolist(),
            "voltage_limit_V": plant.V_max.tolist(), "current_limit_A": plant.I_max.tolist()}


def _motor_figure(log, plant, stem, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import save_figure

    H = {k: np.array(v) for k, v in plant.history.items()}
    t = log.t[: len(H["current"])]
    fig, axes = plt.subplots(4, 3, figsize=(12, 9), sharex=True)
    labels = (("voltage", "V", "voltage [V]"), ("current", "A", "current [A]"),
              ("torque", "", "motor force at the joint [N m, N m, N]"), ("power", "W", "electrical power [W]"))
    for r, (key, _, ylabel) in enumerate(labels):
        for j in range(3):
            ax = axes[r, j]
            ax.plot(t, H[key][:, j], lw=1)
            if key == "voltage":
                ax.axhline(plant.V_max[j], color="tab:red", ls=":", lw=1)
                ax.axhline(-plant.V_max[j], color="tab:red", ls=":", lw=1)
            if key == "current":
                ax.axhline(plant.I_max[j], color="tab:red", ls=":", lw=1)
                ax.axhline(-plant.I_max[j], color="tab:red", ls=":", lw=1)
            ax.set_ylabel(ylabel if j == 0 else "")
            ax.grid(alpha=0.3)
            if r == 0:
                ax.set_title(f"joint {j + 1}")
            if r == 3:
                ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, stem)


def motor_study(out, *, progress: bool = False) -> list[dict]:
    """The paper's pi/6 path and the pick-and-place task, without motors (torque SDRE) and
    with the Pololu drives (cascade SDRE, voltage SDRE): one table, a figure per motor run."""
    from pathlib import Path

    from .controllers import make_controller
    from .pickplace import run_pick_and_place
    from .scenario import load_scenario
    from .sim import compute_metrics, simulate

    out = Path(out)
    drives = pololu_37d_drives()
    base = Path(__file__).resolve().parent / "scenarios"
    rows = []
    for task in ("paper_path", "pick_and_place"):
        sc = load_scenario(base / f"{task}.toml")
        for variant in ("torque (no motors)", "motors, cascade SDRE", "motors, voltage SDRE"):
            motorised = variant != "torque (no motors)"
            if variant == "motors, cascade SDRE":
                ctrl = CascadeController(drives, "sdre")
            elif variant == "motors, voltage SDRE":
                ctrl = VoltageSDREController(drives)
            else:
                ctrl = make_controller("sdre")
            if task == "pick_and_place":
                log = run_pick_and_place(sc, controller=ctrl, drives=drives if motorised else None, progress=progress)
                plant = getattr(log, "motor_plant", None)
                params = with_drives(sc.params, drives) if motorised else sc.params
            else:
                traj, q0 = sc.build()
                params = with_drives(sc.params, drives) if motorised else sc.params
                from .sim import MujocoPlant

                plant = MotorPlant(params, drives) if motorised else MujocoPlant(params)
                log = simulate(params, ctrl, traj, duration=sc.sim.duration, plant=plant, q0=q0, progress=progress)
            m = compute_metrics(log, params)
            row = {"task": task, "variant": variant, "max_error": m["max_error"], "final_error": m["final_error"],
                   "peak_force": m["peak_force"] if not motorised else None, "wall_s": log.meta["wall_time"]}
            if task == "pick_and_place":
                row["max_placement_error_mm"] = 1e3 * max(o["placement_error_m"] for o in log.meta["objects"])
            if motorised:
                mp = plant
                mm = motor_metrics(mp, 1.0 / sc.sim.control_rate)
                row.update(mm)
                row["peak_force"] = mm["peak_motor_force"]
                row["figure"] = [str(p) for p in _motor_figure(
                    log, mp, out / f"motors_{task}_{'cascade' if 'cascade' in variant else 'voltage'}",
                    f"{task}: {variant} (Pololu 37D drives)")]
            rows.append(row)
    return rows


def format_motor_table(rows) -> str:
    head = (f"{'task':<16}{'variant':<24}{'max err th1':>12}{'max err d3':>12}{'peak |V|':>22}{'peak |i| [A]':>22}"
            f"{'E_el [J]':>20}{'place err':>10}")
    lines = [head, "-" * len(head)]
    for r in rows:
        v = "/".join(f"{x:.2f}" for x in r["peak_voltage_V"]) if "peak_voltage_V" in r else "-"
        i = "/".join(f"{x:.2f}" for x in r["peak_current_A"]) if "peak_current_A" in r else "-"
        e = "/".join(f"{x:.2f}" for x in r["electrical_energy_J"]) if "electrical_energy_J" in r else "-"
        pe = f"{r['max_placement_error_mm']:.3f}" if "max_placement_error_mm" in r else "-"
        lines.append(f"{r['task']:<16}{r['variant']:<24}{r['max_error'][0]:12.2e}{r['max_error'][2]:12.2e}"
                     f"{v:>22}{i:>22}{e:>20}{pe:>10}")
    return "\n".join(lines)
