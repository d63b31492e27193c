"""The bench's ``planning`` part: time-optimal planning of a standard-cycle leg against
toppra's own torque constraint and the limit-scaled quintic."""

from __future__ import annotations

import statistics
import time

import numpy as np

from ...model.params import preset

__all__ = ["bench_planning"]


def bench_planning(repeat: int = 3) -> dict:
    """Time-optimal planning of one standard-cycle leg (industrial preset, 1 kg): our TOPP-RA
    set-up (vectorised force coefficients, damping iterations, dense check) against one
    solve with toppra's own JointTorqueConstraint (inverse dynamics called per grid point,
    no damping: the form it supports) on the same grid, and the limit-scaled quintic's
    bisection on the same path."""
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    from ...control.time_optimal import DriveLimits, TimeOptimal, min_path_quintic
    from ...model import dynamics as dyn
    from ..cycle import INDUSTRIAL_VELOCITY, cycle_legs

    p = preset("industrial").with_payload(1.0)
    lim = DriveLimits(velocity=INDUSTRIAL_VELOCITY)
    leg = cycle_legs(p, lim)[0]
    path = leg.path

    def ours():
        return TimeOptimal(p, path, lim, label="bench")

    def quintic():
        return min_path_quintic(p, path, lim, label="bench")

    rigid = p.replace(damping=(0.0, 0.0, 0.0))
    f = 0.8 * np.asarray(p.force_limits)
    v = 0.8 * np.asarray(INDUSTRIAL_VELOCITY)

    def toppra_own():
        tc = constraint.JointTorqueConstraint(
            lambda q, qd, qdd: dyn.inverse_dynamics(rigid, q, qd, qdd),
            np.vstack([-f, f]).T,
            np.zeros(3),
            discretization_scheme=constraint.DiscretizationType.Interpolation,
        )
        vc = constraint.JointVelocityConstraint(np.vstack([-v, v]).T)
        return algo.TOPPRA([vc, tc], path, gridpoints=leg.grid, solver_wrapper="seidel").compute_parameterization(0, 0)

    times = {}
    for name, fn in (("ours", ours), ("toppra_joint_torque_one_solve", toppra_own), ("quintic_bisection", quintic)):
        fn()
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            out = fn()
            ts.append(time.perf_counter() - t0)
        times[name] = statistics.median(ts) * 1e3
        if name == "ours":
            solves = out.solves
    return {
        "plan_ms": times["ours"],
        "solves": solves,
        "ms_per_solve": times["ours"] / solves,
        "toppra_joint_torque_one_solve_ms": times["toppra_joint_torque_one_solve"],
        "quintic_bisection_ms": times["quintic_bisection"],
        "toppra_own_over_our_solve": times["toppra_joint_torque_one_solve"] / (times["ours"] / solves),
        "grid_points": int(len(leg.grid)),
        "leg_duration_s": leg.duration,
    }
