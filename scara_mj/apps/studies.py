"""Studies that run several scenarios and summarise them: the DC-motor study (the paper's
pi/6 path and the pick-and-place task, with and without the Pololu drives)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..control.controllers import make_controller
from ..control.controllers.motor import CascadeController, VoltageSDREController
from ..model.drives import pololu_37d_drives, with_drives
from ..outputs.plots import plt, save_figure
from ..scenarios import scenario_path
from ..sim import runner
from ..sim.log import compute_metrics, motor_metrics
from ..sim.scenario import load_scenario

__all__ = ["motor_study", "motors_within_limits"]


def _motor_figure(log, plant, stem, title):
    H = {k: np.array(v) for k, v in plant.history.items()}
    t = log.t[: len(H["current"])]
    fig, axes = plt.subplots(4, 3, figsize=(12, 9), sharex=True)
    # Short labels, units per column where they differ (the quill's force is in N).
    labels = (("voltage", "V", "voltage [V]"), ("current", "A", "current [A]"),
              ("torque", "", "joint force"), ("power", "W", "power [W]"))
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
            unit = (" [N]" if j == 2 else " [N m]") if key == "torque" else ""
            ax.set_ylabel((ylabel + unit) if (j == 0 or key == "torque") else "", fontsize=9)
            ax.grid(alpha=0.3)
            if r == 0:
                ax.set_title(f"joint {j + 1}")
            if r == 3:
                ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.align_ylabels(axes[:, 0])
    fig.tight_layout()
    return save_figure(fig, stem)


def motor_study(out, *, progress: bool = False) -> list[dict]:
    """The paper's pi/6 path and the pick-and-place task, without motors (torque SDRE) and
    with the Pololu drives (cascade SDRE, voltage SDRE): one table, a figure per motor run."""
    out = Path(out)
    drives = pololu_37d_drives()
    rows = []
    for task in ("paper_path", "pick_and_place"):
        sc = load_scenario(scenario_path(task))
        for variant in ("torque (no motors)", "motors, cascade SDRE", "motors, voltage SDRE"):
            motorised = variant != "torque (no motors)"
            if variant == "motors, cascade SDRE":
                ctrl = CascadeController(drives, "sdre")
            elif variant == "motors, voltage SDRE":
                ctrl = VoltageSDREController(drives)
            else:
                ctrl = make_controller("sdre")
            log = runner.run(sc, controller=ctrl, drives=drives if motorised else None, progress=progress)
            plant = getattr(log, "motor_plant", None)
            params = with_drives(sc.params, drives) if motorised else sc.params
            m = compute_metrics(log, params)
            row = {"task": task, "variant": variant, "max_error": m["max_error_rad_rad_m"], "final_error": m["final_error_rad_rad_m"],
                   "peak_force": m["peak_force_Nm_Nm_N"] if not motorised else None, "wall_s": log.meta["wall_time"]}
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


def motors_within_limits(rows, slack: float = 1e-9) -> bool:
    """Whether every motorised run of :func:`motor_study` kept its peak voltages and
    currents within the motors' limits (to ``slack``)."""
    return all(max(np.subtract(r["peak_voltage_V"], r["voltage_limit_V"])) <= slack
               and max(np.subtract(r["peak_current_A"], r["current_limit_A"])) <= slack
               for r in rows if "peak_voltage_V" in r)
