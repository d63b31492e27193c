#!/usr/bin/env python3
"""How far the faster physics set-ups are from converged physics, on the paper's
pick-and-place under SDRE (control 1 kHz): max joint and tool deviation from RK4 at 20 kHz,
and the real-time factor of each. Prints a table and writes renders/physics_accuracy.json.
About a minute on 2 cores (the 20 kHz reference is most of it)."""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from scara_mj.atomic import atomic_write_text
from scara_mj.sim.scenario import load_scenario, run
from scara_mj.sim.worlds.pickplace import world_from_scenario

SETUPS = [
    ("RK4", 2000.0, False),
    ("implicitfast", 2000.0, True),
    ("implicitfast", 2000.0, False),
    ("implicitfast", 1000.0, True),
    ("implicitfast", 10000.0, True),
]


def main(out="renders/physics_accuracy.json") -> int:
    sc = load_scenario(Path(__file__).resolve().parents[1] / "scara_mj" / "scenarios" / "pick_and_place.toml")
    w = world_from_scenario(sc)
    ref = run(sc, world=dataclasses.replace(w, physics_rate=20000.0))
    rows, logs = [], {}
    print(f"{'physics':<34}{'max |q - q_ref| (rad, rad, m)':<36}{'tool [mm]':>10}{'real time':>11}")
    for integ, rate, sleep in SETUPS:
        log = run(sc, world=dataclasses.replace(w, integrator=integ, physics_rate=rate, sleep=sleep))
        dq = np.abs(log.q - ref.q).max(axis=0)
        dtool = float(np.abs(log.tool - ref.tool).max())
        row = {
            "integrator": integ,
            "physics_rate": rate,
            "sleep": sleep,
            "max_joint_deviation": dq.tolist(),
            "max_tool_deviation_m": dtool,
            "real_time_factor": log.meta["real_time_factor"],
            "engine": log.meta["engine"],
            "placed": all(o["placed"] for o in log.meta["objects"]),
        }
        rows.append(row)
        logs[(integ, rate, sleep)] = log
        label = f"{integ} {rate:.0f} Hz{' + sleeping' if sleep else ''}"
        print(
            f"{label:<34}{', '.join(f'{x:.1e}' for x in dq):<36}{1e3 * dtool:>10.2e}{row['real_time_factor']:>10.1f}x"
        )
    # What sleeping alone changes: the same integrator and rate, awake vs sleeping.
    a, b = logs[("implicitfast", 2000.0, False)], logs[("implicitfast", 2000.0, True)]
    dq_sleep = np.abs(a.q - b.q).max(axis=0).tolist()
    nobj = len(a.meta["objects"])
    dz = [
        abs(a.meta["objects"][i]["final_position"][2] - b.meta["objects"][i]["final_position"][2]) for i in range(nobj)
    ]
    print(
        f"sleeping alone (implicitfast 2000 Hz): max joint difference {', '.join(f'{x:.1e}' for x in dq_sleep)}; "
        f"box final heights differ by at most {1e6 * max(dz):.2f} um"
    )
    atomic_write_text(
        out,
        json.dumps(
            {
                "reference": "RK4 at 20 kHz",
                "rows": rows,
                "sleep_vs_awake_max_joint_difference": dq_sleep,
                "sleep_vs_awake_max_box_height_difference_m": max(dz),
            },
            indent=2,
        )
        + "\n",
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
