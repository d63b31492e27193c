"""The industrial standard cycle (``scara-mj cycle``): 25 mm up, 305 mm across, 25 mm down
and back, with a payload, on the ``industrial`` preset; time-optimal against the
limit-scaled quintic on the same path, tracked by SDRE in MuJoCo; and the pose
repeatability in the manner of ISO 9283 over repeated cycles with sensor noise.

The cycle (as the SCARA trade quotes it: 1 in up, 12 in across, 1 in down, the same way
back, a rated payload, "rough positioning"): the tool starts on the pick point A, rises
``LIFT``, crosses to above B, ``ACROSS`` from A, descends onto B, and returns. A and B lie
symmetrically about the x axis at x = ``CYCLE_X``, at height ``CYCLE_Z``. The path is a
joint-space (point-to-point) move, as the vendors time it, its two corners rounded so that
the lower half of each vertical stroke stays vertical (blend 1 of :class:`BlendedPath`).

Estimates (documented in the README): the ``industrial`` preset's masses, inertias, force
limits and damping are this project's estimates (the manufacturer publishes lengths, ranges,
stroke and payload only), and so are the joint speed limits below.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_json
from ..control.controllers import make_controller
from ..control.time_optimal import LIMIT_NAMES, DriveLimits, timed_legs
from ..control.trajectory import Hold, PlanError, Trajectory
from ..model.kinematics import inverse_kinematics, tool_position
from ..model.params import ScaraParams, preset
from ..outputs.plots import fig_limit_profiles, fig_repeatability
from ..sim.choices import check_seed
from ..sim.core import Simulation
from ..sim.scenario import output_folder, plan_limit_metrics, record_limit_activity

__all__ = [
    "LIFT",
    "ACROSS",
    "CYCLE_X",
    "CYCLE_Z",
    "INDUSTRIAL_VELOCITY",
    "RATED_PAYLOAD",
    "VENDOR_CYCLE",
    "CYCLE_CONTROLLER",
    "cycle_points",
    "cycle_legs",
    "standard_cycle",
    "repeatability",
    "iso_repeatability",
]

LIFT = 0.025  # m, up and down
ACROSS = 0.305  # m, 12 in between A and B
CYCLE_X = 0.15  # m: A, B = (CYCLE_X, -+ACROSS/2): radius 0.214 m of the 0.25 m reach
CYCLE_Z = 0.08  # m above the table: d3 = 0.12 m of the 0.15 m stroke at A and B
#: Joint speed limits of the industrial preset (rad/s, rad/s, m/s): ESTIMATES of this project
#: for a 250 mm arm of this class (about 430 and 690 deg/s, 1.1 m/s on the quill).
INDUSTRIAL_VELOCITY = (7.5, 12.0, 1.1)
RATED_PAYLOAD = 1.0  # kg: the preset's rated payload (the manufacturer's figure)
#: What vendors quote for arms of this class (see the README for the source and conditions).
VENDOR_CYCLE = {
    "figure_s": (0.3, 0.4),
    "what": "standard cycle of 250 mm table-top SCARAs with 1-2 kg "
    "(catalogue figures; Assembly magazine: 'less than 0.4 second' for the class)",
}
#: SDRE weights for the industrial arm (the defaults suit the paper's light arm and leave a
#: final error on this heavier one that these all but remove: docs/guide/time_optimal.md).
CYCLE_CONTROLLER = ("sdre", {"q_weights": (1e5, 1e5, 1e7), "v_weights": (10.0, 10.0, 100.0)})
#: Sensor noise of the repeatability runs: one count of an 18-bit encoder on the hinges and
#: 1 um on the quill (standard deviations of the measured positions), and velocity noise.
SENSOR_NOISE = (2.4e-5, 2.4e-5, 1e-6)
VELOCITY_NOISE = (1e-3, 1e-3, 1e-4)


def cycle_points(params: ScaraParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Joint points A, above A, above B, B of the standard cycle (elbow up), (3,) each."""
    a = (CYCLE_X, -ACROSS / 2, CYCLE_Z)
    b = (CYCLE_X, ACROSS / 2, CYCLE_Z)
    try:
        qa = inverse_kinematics(params, a, elbow="up")
        qb = inverse_kinematics(params, b, elbow="up")
    except ValueError as e:
        raise PlanError(f"standard cycle: {e}") from None
    up = np.array([0.0, 0.0, LIFT])
    return qa, qa - up, qb - up, qb


def cycle_legs(params: ScaraParams, limits: DriveLimits, timing: str = "time_optimal", blend: float = 1.0):
    """The two legs A -> B and B -> A (the path stops at B, where it reverses), each one
    segment on the rounded path (``timing``: "time_optimal", or "quintic": the limit-scaled
    quintic on the same path)."""
    qa, qau, qbu, qb = cycle_points(params)
    return timed_legs(params, [qa, qau, qbu, qb, qbu, qau, qa], limits, blend=blend, timing=timing, label="cycle")


def _row_at(log, t: float) -> int:
    """The last log row at or before time t."""
    k = int(np.searchsorted(log.t, t + 1e-9, side="right")) - 1
    return min(max(k, 0), len(log) - 1)


def _simulate(params, traj, *, noise: bool, seed: int, duration: float):
    name, settings = CYCLE_CONTROLLER
    sim = Simulation(
        params,
        make_controller(name, **settings),
        traj,
        duration=duration,
        seed=seed,
        noise_std=SENSOR_NOISE if noise else (0, 0, 0),
        velocity_noise_std=VELOCITY_NOISE if noise else (0, 0, 0),
    )
    log = sim.run()
    record_limit_activity(log, traj)
    return log


def _tracking(params: ScaraParams, legs, settle: float = 0.3) -> tuple[dict, object]:
    """One cycle in MuJoCo under SDRE: tracking, forces against the limits, placement."""
    traj = Trajectory([legs[0], legs[1]])
    log = _simulate(params, traj, noise=False, seed=0, duration=traj.duration + settle)
    lim = np.asarray(params.force_limits)
    vlim = np.asarray(legs[0].limits.velocity or (math.inf,) * 3)
    e = log.q - log.q_ref
    tool_ref = np.array([tool_position(params, q) for q in log.q_ref])
    arrive = {}
    for label, t_end, q_target in (("B", legs[0].duration, legs[0].qf), ("A", traj.duration, legs[1].qf)):
        k = _row_at(log, t_end)
        arrive[label] = float(np.linalg.norm(log.tool[k] - tool_position(params, q_target)))
    m = {
        "max_joint_error_rad_rad_m": np.abs(e).max(axis=0).tolist(),
        "max_tool_error_mm": float(1e3 * np.linalg.norm(log.tool - tool_ref, axis=1).max()),
        "peak_force_over_limit": (np.abs(log.tau_cmd).max(axis=0) / lim).tolist(),
        "peak_velocity_over_limit": (np.abs(log.qd).max(axis=0) / vlim).tolist(),
        "saturated_fraction": float(np.mean(log.saturated)),
        "arrival_error_mm": {k: 1e3 * v for k, v in arrive.items()},
        "final_error_mm": float(1e3 * np.linalg.norm(log.tool[-1] - tool_position(params, legs[1].qf))),
        "plan_limits": plan_limit_metrics(log),
    }
    return m, log


def iso_repeatability(points) -> dict:
    """Pose repeatability of ISO 9283 (position part) from attained positions (n, 3), m:
    RP = l_mean + 3 S_l, l_j the distance of each from their barycentre, S_l the sample
    standard deviation of the l_j."""
    P = np.asarray(points, float)
    l = np.linalg.norm(P - P.mean(axis=0), axis=1)
    s = float(np.std(l, ddof=1)) if len(l) > 1 else 0.0
    return {
        "n": int(len(P)),
        "barycentre_m": P.mean(axis=0).tolist(),
        "l_mean_m": float(l.mean()),
        "S_l_m": s,
        "RP_m": float(l.mean() + 3 * s),
    }


def repeatability_cycles_check(cycles) -> None:
    """Refuse a cycle count outside [2, 1000] (ISO 9283 asks for 30)."""
    if isinstance(cycles, bool) or not isinstance(cycles, int) or not 2 <= cycles <= 1000:
        raise ValueError(f"cycles = {cycles!r}: must be an integer in [2, 1000]")


def repeatability(
    params: ScaraParams, legs, cycles: int = 30, seed: int = 0, dwell: float = 0.2
) -> tuple[dict, np.ndarray]:
    """``cycles`` cycles back to back with sensor noise (seeded), a ``dwell`` at B and at A;
    the attained tool position at B at the end of each dwell (after the approach from the
    same direction each time, as ISO 9283 asks); RP of those positions and of A's."""
    repeatability_cycles_check(cycles)
    segs = []
    for _ in range(cycles):
        segs += [legs[0], Hold(legs[0].qf, dwell, label="dwell B"), legs[1], Hold(legs[1].qf, dwell, label="dwell A")]
    traj = Trajectory(segs)
    log = _simulate(params, traj, noise=True, seed=seed, duration=traj.duration)
    T = legs[0].duration + legs[1].duration + 2 * dwell
    at_b = [log.tool[_row_at(log, c * T + legs[0].duration + dwell - 1e-3)] for c in range(cycles)]
    at_a = [log.tool[_row_at(log, (c + 1) * T - 1e-3)] for c in range(cycles)]
    return {
        "B": iso_repeatability(at_b),
        "A": iso_repeatability(at_a),
        "cycles": cycles,
        "seed": seed,
        "dwell_s": dwell,
        "noise_std_rad_rad_m": list(SENSOR_NOISE),
        "velocity_noise_std": list(VELOCITY_NOISE),
    }, np.asarray(at_b)


def _check_payloads(payloads: Sequence[float]) -> list[float]:
    out = []
    for i, m in enumerate(payloads):
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(m) or not 0 <= m <= 3.0:
            raise ValueError(
                f"payloads[{i}] = {m!r}: must be a number of kg in [0, 3] (rated {RATED_PAYLOAD:g}, max 3)"
            )
        out.append(float(m))
    if not out:
        raise ValueError("payloads: give at least one")
    return out


def standard_cycle(
    out: str | Path | None = "renders/cycle",
    *,
    payloads: Sequence[float] = (0.0, 0.25, 0.5, 0.75, 1.0),
    cycles: int = 30,
    seed: int = 0,
    margin: float = 0.2,
    velocity_limits: Sequence[float] = INDUSTRIAL_VELOCITY,
    progress=print,
) -> dict:
    """The standard cycle on the ``industrial`` preset for each payload: time-optimal and
    limit-scaled quintic cycle times, MuJoCo tracking of the time-optimal one; at the rated
    payload the limit-profile figure and the repeatability. Writes ``cycle.json``,
    ``cycle_profiles.png/svg`` and ``repeatability.png/svg`` to ``out`` (None: nothing)."""
    if out is None:
        return _compute(payloads, cycles, seed, margin, velocity_limits, progress)[0]
    with output_folder(out) as folder:
        result, log, p, at_b = _compute(payloads, cycles, seed, margin, velocity_limits, progress)
        rated, rep = result["repeatability"]["payload_kg"], result["repeatability"]
        atomic_write_json(folder / "cycle.json", result)
        fig_limit_profiles(
            log,
            p,
            folder / "cycle_profiles",
            np.array(result["velocity_limits"]),
            margin,
            title=f"standard cycle, industrial preset, {rated:g} kg: time-optimal under SDRE in MuJoCo",
        )
        fig_repeatability(
            at_b,
            rep["B"],
            folder / "repeatability",
            title=f"attained positions at B, {cycles} cycles, {rated:g} kg, seed {seed}",
        )
    return result


def _compute(payloads, cycles, seed, margin, velocity_limits, progress):
    payloads = _check_payloads(payloads)
    seed = check_seed(seed)
    limits = DriveLimits(velocity=tuple(velocity_limits), margin=margin)
    repeatability_cycles_check(cycles)
    base = preset("industrial")
    rows, logs = [], {}
    for m in payloads:
        p = base.with_payload(m)
        opt = cycle_legs(p, limits, "time_optimal")
        qnt = cycle_legs(p, limits, "quintic")
        t_opt = sum(s.duration for s in opt)
        t_q = sum(s.duration for s in qnt)
        track, log = _tracking(p, opt)
        logs[m] = log
        rows.append(
            {
                "payload_kg": m,
                "cycle_time_optimal_s": t_opt,
                "cycle_time_quintic_s": t_q,
                "quintic_over_optimal": t_q / t_opt,
                "plan_active_fraction": float(np.mean([s.active_fraction for s in opt])),
                "plan_tightened": float(min(s.tightened for s in opt)),
                "tracking": track,
            }
        )
        if progress:
            progress(
                f"payload {m:g} kg: cycle {t_opt:.3f} s time-optimal, {t_q:.3f} s quintic "
                f"(x{t_q / t_opt:.2f}); tracking max {track['max_tool_error_mm']:.2f} mm, "
                f"peak force {max(track['peak_force_over_limit']):.0%} of the limit"
            )
    rated = max(payloads)
    p = base.with_payload(rated)
    rep, at_b = repeatability(p, cycle_legs(p, limits, "time_optimal"), cycles=cycles, seed=seed)
    if progress:
        progress(
            f"repeatability over {cycles} cycles at {rated:g} kg (seed {seed}): RP at B "
            f"{rep['B']['RP_m'] * 1e6:.2f} um, at A {rep['A']['RP_m'] * 1e6:.2f} um"
        )
    result = {
        "preset": "industrial",
        "lift_m": LIFT,
        "across_m": ACROSS,
        "points_xyz_m": {"A": [CYCLE_X, -ACROSS / 2, CYCLE_Z], "B": [CYCLE_X, ACROSS / 2, CYCLE_Z]},
        "velocity_limits": list(limits.velocity),
        "force_limits": list(base.force_limits),
        "margin": margin,
        "controller": {"name": CYCLE_CONTROLLER[0], **{k: list(v) for k, v in CYCLE_CONTROLLER[1].items()}},
        "limit_names": list(LIMIT_NAMES),
        "vendor": VENDOR_CYCLE,
        "payloads": rows,
        "repeatability": {**rep, "payload_kg": rated},
    }
    result["verdict"] = cycle_verdict(result)
    return result, logs[rated], p, at_b


def cycle_verdict(result: dict) -> dict:
    """The cycle's acceptance check: under tracking, no saturated step and every peak force
    within its limit, at every payload. ``{"passed": bool, "text": str}``."""
    ok = all(
        row["tracking"]["saturated_fraction"] == 0.0 and max(row["tracking"]["peak_force_over_limit"]) <= 1.0
        for row in result["payloads"]
    )
    return {"passed": ok, "text": f"forces within the limits under tracking, every payload: {'yes' if ok else 'NO'}"}
