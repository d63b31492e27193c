"""The bench's ``sdre_gain`` part: the SDRE gain, the fast kernel against scipy's CARE solver."""

from __future__ import annotations

import statistics
import time

import numpy as np

from ...control.controllers import SDREController
from ...control.controllers.sdc import sdc_coupled
from ...control.riccati import care_residual
from ...control.sdre_kernel import SdreWorkspace, sdc_constants, sdre_gains_along, warm_up
from ...model.dynamics import AnalyticModel
from ...scenarios import scenario_path
from ...sim.scenario import load_scenario, scenario_world
from .common import per_call_us, summary

__all__ = ["bench_gain"]


def _states_along_path(n: int):
    """(q, qd) samples along the paper's pick-and-place plan (real trajectory states)."""
    sc = load_scenario(scenario_path("pick_and_place"))
    plan = scenario_world(sc).plan()
    ts = np.linspace(0.0, plan.duration, n)
    q, qd, _ = plan.sample_many(ts)
    return sc, q, qd


def _gains_in_one_compiled_call(model, Q, R, q, qd, P0) -> dict:
    """The SDRE kernel as the compiled loop calls it: the gains along the states (q, qd)
    (n, 3) in one compiled call (no Python between steps), warm-started from ``P0`` at the
    first state; the median of 5 repeats, us a gain, and its Newton steps."""
    n = len(q)
    w = SdreWorkspace(Q, R)
    cst = sdc_constants(model)
    t2, w1, w2 = (np.ascontiguousarray(a) for a in (q[:, 1], qd[:, 0], qd[:, 1]))
    Kseq, sts, its = np.zeros((n, 3, 6)), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)

    def seq_once():
        w.set_P(P0)
        return sdre_gains_along(cst, t2, w1, w2, w.buf, w.L, w.x, w.qmin, 1e-9, 1e-12, 8, Kseq, sts, its)

    seq_once()  # compile / load from the cache
    seq_times = []
    for _ in range(5):
        t0 = time.perf_counter()
        stopped = seq_once()
        seq_times.append((time.perf_counter() - t0) / n * 1e6)
    return {
        "mean_us_per_gain": float(statistics.median(seq_times)),
        "repeats": 5,
        "completed": int(stopped),
        "of": n,
        "mean_newton_iterations": float(its[:stopped].mean()),
    }


def bench_gain(n: int = 1500) -> dict:
    """The SDRE gain: the compiled kernel per Python call and in one compiled sequence against scipy's
    solve_continuous_are (and python-control's lqr), along the pick-and-place plan's states; residuals and
    gain errors."""
    import scipy.linalg as sla

    warm_up()
    sc, Q_, QD = _states_along_path(n)
    model = AnalyticModel(sc.params)
    ctrl = SDREController(solver="fast")
    ctrl.reset(model, 1e-3)
    Q, R = ctrl.work.Q, ctrl.work.R
    pairs = [sdc_coupled(model, Q_[i], QD[i]) for i in range(n)]
    # Fast: the whole SDRE step (SDC, controllability, warm-started Newton, checks), in
    # trajectory order so the warm start is the previous step's P, as in the loop.
    Ks_fast = []

    def fast(i):
        Ks_fast.append(ctrl.gain(Q_[i], QD[i]))

    t_fast = per_call_us(fast, n)
    # Reference: scipy's solver on the same (A, B) (SDC built outside the timed call).
    Ps = []

    def ref(i):
        Ps.append(sla.solve_continuous_are(pairs[i][0], pairs[i][1], Q, R))

    t_scipy = per_call_us(ref, n)
    gain_err = []
    for i in range(n):
        A, B = pairs[i]
        Kref = np.linalg.solve(R, B.T @ Ps[i])
        gain_err.append(np.linalg.norm(Ks_fast[i] - Kref) / np.linalg.norm(Kref))
    # The residual of every fast P (a second, untimed pass over the same states).
    ctrl2 = SDREController(solver="fast")
    ctrl2.reset(model, 1e-3)
    worst_res = 0.0
    for i in range(n):
        ctrl2.gain(Q_[i], QD[i])
        worst_res = max(worst_res, care_residual(*pairs[i], Q, R, ctrl2.P))
    out_seq = _gains_in_one_compiled_call(model, Q, R, Q_, QD, Ps[0])
    out = {
        "fast": summary(t_fast),
        "fast_in_compiled_sequence": out_seq,
        "scipy_solve_continuous_are": summary(t_scipy),
        "ratio_median": float(np.median(t_scipy) / np.median(t_fast)),
        "ratio_median_compiled_sequence": float(np.median(t_scipy) / out_seq["mean_us_per_gain"]),
        "max_relative_residual_fast": float(worst_res),
        "max_gain_rel_error_vs_scipy": float(max(gain_err)),
        "fallbacks_to_scipy": int(ctrl2.stats.fallbacks),
        "calls": int(ctrl2.stats.calls),
    }
    try:
        import control  # noqa: F401

        def pyctrl(i):
            control.lqr(pairs[i][0], pairs[i][1], Q, R)

        out["python_control_lqr"] = summary(per_call_us(pyctrl, min(n, 300)))
    except ImportError:
        out["python_control_lqr"] = "not installed"
    return out
