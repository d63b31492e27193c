"""The bench's ``identification`` part: identifying the shipped excitation log against
simulating it."""

from __future__ import annotations

import time

import numpy as np

from ...scenarios import scenario_path

__all__ = ["bench_identification"]


def bench_identification(repeat: int = 3) -> dict:
    """Identification of the shipped excitation log (20 s at 1 kHz, a robot with MuJoCo
    Coulomb friction, sensors emulated at 0.2 % force noise): the best of ``repeat`` wall
    times of ``identify`` + ``make_consistent`` + ``to_params``, against simulating that log
    (the same run, same process). The comparison with ``mujoco.sysid`` on the same log takes
    minutes and an extra: ``python scripts/sysid_comparison.py`` (``pip install ".[sysid]"``)."""
    from ...model.identify import emulate_sensors, identify, make_consistent, to_params
    from ...sim.scenario import load_scenario, run
    from ..identification import robot_with_friction

    sc = load_scenario(scenario_path("excitation"))
    p = sc.params
    truth = robot_with_friction("paper")
    t0 = time.perf_counter()
    log = run(sc.with_plant(truth))
    sim_s = time.perf_counter() - t0
    q, tau = emulate_sensors(p, log.q, log.tau, force_noise=0.002, seed=0)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        ident = identify(log.t, q, tau, p.gravity)
        to_params(make_consistent(ident, p), p)
        best = min(best, time.perf_counter() - t0)
    diag = ident.diagnostics
    assert diag is not None  # identify always diagnoses its fit
    return {
        "log_s": float(log.t[-1]),
        "identify_wall_s": best,
        "simulate_log_wall_s": sim_s,
        "identify_over_simulate": best / sim_s,
        "rows_left_out_near_reversal": diag.excluded_share.tolist(),
        "calibrated": diag.calibrated,
        "sysid_comparison": "python scripts/sysid_comparison.py",
    }
