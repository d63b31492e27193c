"""The DC-motor study: the paper's pi/6 path and the pick-and-place task, with and without
the Pololu drives (one table, a figure per motor run)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..control.controllers import Controller, make_controller
from ..control.controllers.motor import CascadeController, VoltageSDREController
from ..model.drives import pololu_37d_drives, with_drives
from ..outputs.plots import fig_motor_run
from ..scenarios import scenario_path
from ..sim.log import compute_metrics, motor_metrics
from ..sim.scenario import load_scenario, run

__all__ = ["motor_study", "motors_within_limits"]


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
            ctrl: Controller
            if variant == "motors, cascade SDRE":
                ctrl = CascadeController(drives, "sdre")
            elif variant == "motors, voltage SDRE":
                ctrl = VoltageSDREController(drives)
            else:
                ctrl = make_controller("sdre")
            log = run(sc, controller=ctrl, drives=drives if motorised else None, progress=progress)
            plant = log.motor_plant
            params = with_drives(sc.params, drives) if motorised else sc.params
            m = compute_metrics(log, params)
            row = {
                "task": task,
                "variant": variant,
                "max_error": m["max_error_rad_rad_m"],
                "final_error": m["final_error_rad_rad_m"],
                "peak_force": m["peak_force_Nm_Nm_N"] if not motorised else None,
                "wall_s": log.meta["wall_time"],
            }
            if task == "pick_and_place":
                row["max_placement_error_mm"] = 1e3 * max(o["placement_error_m"] for o in log.meta["objects"])
            if motorised:
                mp = plant
                assert mp is not None  # a motorised run keeps its motor plant
                mm = motor_metrics(mp, 1.0 / sc.sim.control_rate)
                row.update(mm)
                row["peak_force"] = mm["peak_motor_force"]
                row["figure"] = [
                    str(p)
                    for p in fig_motor_run(
                        log.t,
                        mp.history,
                        mp.V_max,
                        mp.I_max,
                        out / f"motors_{task}_{'cascade' if 'cascade' in variant else 'voltage'}",
                        f"{task}: {variant} (Pololu 37D drives)",
                    )
                ]
            rows.append(row)
    return rows


def motors_within_limits(rows, slack: float = 1e-9) -> bool:
    """Whether every motorised run of :func:`motor_study` kept its peak voltages and
    currents within the motors' limits (to ``slack``)."""
    return all(
        max(np.subtract(r["peak_voltage_V"], r["voltage_limit_V"])) <= slack
        and max(np.subtract(r["peak_current_A"], r["current_limit_A"])) <= slack
        for r in rows
        if "peak_voltage_V" in r
    )
