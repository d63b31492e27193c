"""The bench's ``model_eval`` part: the analytic mass matrix and bias against MuJoCo's."""

from __future__ import annotations

import mujoco
import numpy as np

from ...model.dynamics import AnalyticModel
from ...model.mjcf import build_model
from ...model.params import preset
from .common import per_call_us, summary

__all__ = ["bench_model"]


def bench_model(n: int = 3000) -> dict:
    """The analytic M and bias (per function and fused kernel) against MuJoCo's fwdPosition + fullM + rne
    from Python."""
    p = preset("paper")
    model = AnalyticModel(p)
    m = build_model(p)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    qs = rng.uniform(p.lower, p.upper, (n, 3))
    qds = rng.normal(size=(n, 3))
    Mout = np.zeros((3, 3))
    bias = np.zeros(3)

    def analytic(i):
        model.M(qs[i])
        model.bias(qs[i], qds[i])

    def mj(i):
        d.qpos[:] = qs[i]
        d.qvel[:] = qds[i]
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fullM(m, d, Mout)
        mujoco.mj_rne(m, d, 0, bias)

    def fused(i):
        model.mass_and_bias(qs[i], qds[i])

    model.mass_and_bias(qs[0], qds[0])  # compile / load from cache outside the timing
    ta, tf, tm = per_call_us(analytic, n), per_call_us(fused, n), per_call_us(mj, n)
    return {
        "analytic_M_plus_bias": summary(ta),
        "analytic_fused_terms": summary(tf),
        "mujoco_fwdPosition_fullM_rne": summary(tm),
        "ratio_mujoco_over_analytic": float(np.median(tm) / np.median(ta)),
        "ratio_mujoco_over_fused": float(np.median(tm) / np.median(tf)),
    }
