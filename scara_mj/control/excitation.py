"""Exciting trajectories for identification: finite Fourier series per joint (Swevers et al.'s
form), periodic, starting and ending at rest, their coefficients chosen to minimise the
condition number of the stacked regressor.

    q_i(t) = q0_i + sum_k  a_ik / (k w_i) sin(k w_i t) - b_ik / (k w_i) (cos(k w_i t) - 1)

for k = 1..N, w_i = m_i 2 pi / period (``multiples`` m_i, 1 by default: a joint may run at a
multiple of the base frequency, e.g. the light quill, whose stroke bounds its amplitude, at
higher frequencies for larger accelerations). The last harmonic is fixed by the others so that
qd(0) = sum_k a_ik = 0 and qdd(0) = sum_k k wf b_ik = 0: every period starts and ends at rest
at q0, so cycles can follow each other and a run starts from rest.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.params import ScaraParams
from ..model.regressor import PARAMETERS, identifiable, parameters, regressor
from .trajectory import PlanError, Segment

__all__ = ["FourierExcitation", "optimize_excitation", "excitation_condition", "relative_std_bound"]


def _close(a, b):
    """The last harmonic from the others: sum_k a_k = 0 and sum_k k b_k = 0 per joint."""
    a, b = np.array(a, float), np.array(b, float)
    n = a.shape[1]
    a[:, -1] = -a[:, :-1].sum(axis=1)
    b[:, -1] = -(b[:, :-1] * np.arange(1, n)).sum(axis=1) / n
    return a, b


class FourierExcitation(Segment):
    """``cycles`` periods of the Fourier series above. ``a``, ``b``: (3, N) coefficients in
    rad/s (m/s for the quill); their last column is recomputed (rest at both ends)."""

    def __init__(self, q0, a, b, period: float, cycles: int = 1, label: str = "excitation", multiples=(1, 1, 1)):
        self.q0 = np.asarray(q0, float)
        mult = list(multiples) if isinstance(multiples, (list, tuple, np.ndarray)) else []
        if len(mult) != 3 or not all(
            isinstance(m, (int, np.integer)) and not isinstance(m, bool) and 1 <= m <= 100 for m in mult
        ):
            raise PlanError(
                f"{label}: multiples = {multiples!r}: expected 3 integers in [1, 100] (joint i uses "
                "harmonics k x multiples[i] of 1 / period)"
            )
        self.multiples = np.array(mult, float)
        a, b = np.asarray(a, float), np.asarray(b, float)
        if self.q0.shape != (3,) or a.ndim != 2 or a.shape[0] != 3 or a.shape != b.shape or a.shape[1] < 2:
            raise PlanError(
                f"{label}: q0 must have 3 entries and a, b be 3 rows of the same length >= 2, "
                f"got {self.q0.shape}, {a.shape}, {b.shape}"
            )
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(np.isfinite(self.q0))):
            raise PlanError(f"{label}: coefficients and q0 must be finite")
        if not (isinstance(period, (int, float)) and 0 < period <= 1e4):
            raise PlanError(f"{label}: period = {period!r}: must lie in (0, 1e4] s")
        if isinstance(cycles, bool) or not isinstance(cycles, int) or not 1 <= cycles <= 1000:
            raise PlanError(f"{label}: cycles = {cycles!r}: must be an integer in [1, 1000]")
        self.a, self.b = _close(a, b)
        self.period, self.cycles, self.label = float(period), int(cycles), label
        self.duration = self.period * self.cycles
        self.wf = 2 * math.pi / self.period

    def sample(self, tau):
        """(q, qd, qdd) at local time ``tau``, each (3,)."""
        q, qd, qdd = self.sample_many(np.array([tau]))
        return q[0], qd[0], qdd[0]

    def sample_many(self, taus):
        """``sample`` at many local times, (n, 3) each (vectorised)."""
        t = np.clip(np.asarray(taus, float), 0.0, self.duration)[:, None, None]
        k = np.arange(1, self.a.shape[1] + 1)[None, None, :]
        w = k * self.wf * self.multiples[None, :, None]
        s, c = np.sin(w * t), np.cos(w * t)
        q = self.q0 + np.sum(self.a / w * s - self.b / w * (c - 1.0), axis=2)
        qd = np.sum(self.a * c + self.b * s, axis=2)
        qdd = np.sum(-self.a * w * s + self.b * w * c, axis=2)
        return q, qd, qdd


def excitation_condition(params: ScaraParams, traj: FourierExcitation, samples: int = 400) -> float:
    """Condition number of the regressor stacked over ``samples`` instants of one period,
    on the identifiable columns under the parameters' gravity, each column scaled to unit
    norm (parameters in different units weigh alike)."""
    t = np.linspace(0.0, traj.period, samples, endpoint=False)
    q, qd, qdd = traj.sample_many(t)
    names, _ = identifiable(params.gravity)
    idx = [PARAMETERS.index(n) for n in names]
    W = regressor(q, qd, qdd, params.gravity)[..., idx].reshape(-1, len(idx))
    W = W / np.maximum(np.linalg.norm(W, axis=0), 1e-300)
    s = np.linalg.svd(W, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def relative_std_bound(
    params: ScaraParams, traj: FourierExcitation, force_noise, rate: float = 1000.0, samples: int = 2000
) -> dict[str, float]:
    """The Cramer-Rao bound on the relative standard deviation of each base parameter (with
    a non-zero value in ``params``) that a least-squares fit of the whole run ``traj`` can
    reach when the forces carry white noise of standard deviation ``force_noise`` (3,),
    sampled at ``rate`` Hz: sqrt(diag((Y^T S^-1 Y)^-1)) / ``|theta|`` with Y stacked over the run.
    (``samples`` instants stand for the run's rate x duration: the information scales with
    their number.)"""
    t = np.linspace(0.0, traj.duration, samples, endpoint=False)
    q, qd, qdd = traj.sample_many(t)
    names, T = identifiable(params.gravity)
    idx = [PARAMETERS.index(n) for n in names]
    sig = np.asarray(force_noise, float)
    Y = regressor(q, qd, qdd, params.gravity)[..., idx] / sig[None, :, None]
    A = Y.reshape(-1, len(idx))
    info = A.T @ A * (rate * traj.duration / samples)
    cov = np.linalg.pinv(info)
    theta = T @ parameters(params)
    return {
        n: float(math.sqrt(max(cov[j, j], 0.0)) / abs(theta[j])) for j, n in enumerate(names) if abs(theta[j]) > 1e-12
    }


def optimize_excitation(
    params: ScaraParams,
    *,
    q0=None,
    harmonics: int = 5,
    period: float = 10.0,
    v_max=(1.5, 1.5, 0.2),
    a_max=(4.0, 4.0, 1.0),
    margin: float = 0.05,
    seed: int = 0,
    max_iter: int = 4000,
    multiples=(1, 1, 1),
    start: FourierExcitation | None = None,
    free=(0, 1, 2),
    force_noise=None,
    cycles: int = 1,
) -> tuple[FourierExcitation, float]:
    """Coefficients minimising :func:`excitation_condition` with the joints inside their
    ranges (less ``margin`` of each range) and ``|qd|`` <= v_max, ``|qdd|`` <= a_max (penalties);
    returns (trajectory, its condition number). Deterministic for a given ``seed``.

    ``start``: coefficients to begin from (its joints not in ``free`` stay as they are);
    ``force_noise`` (3,): also minimise the largest :func:`relative_std_bound` over ``cycles``
    periods (the condition number is blind to amplitude: it does not see that a parameter's
    effect is small against the noise)."""
    from scipy.optimize import minimize

    lo, hi = np.asarray(params.lower, float), np.asarray(params.upper, float)
    span = hi - lo
    lo_m, hi_m = lo + margin * span, hi - margin * span
    q0 = (start.q0 if start is not None else 0.5 * (lo + hi)) if q0 is None else np.asarray(q0, float)
    v_max, a_max = np.asarray(v_max, float), np.asarray(a_max, float)
    n = int(harmonics) if start is None else start.a.shape[1]
    free = list(free)
    rng = np.random.default_rng(seed)
    base_a = np.zeros((3, n)) if start is None else start.a.copy()
    base_b = np.zeros((3, n)) if start is None else start.b.copy()
    x0 = (
        rng.normal(0.0, 0.1, 2 * len(free) * (n - 1)) * np.repeat(v_max[free], 2 * (n - 1))
        if start is None
        else np.stack([base_a[free, :-1], base_b[free, :-1]], axis=1).reshape(-1)
    )
    t = np.linspace(0.0, period, 400 if max(multiples) > 1 else 200, endpoint=False)

    def build(x, cyc=1):
        z = x.reshape(len(free), 2, n - 1)
        a, b = base_a.copy(), base_b.copy()
        a[free, :-1], b[free, :-1] = z[:, 0], z[:, 1]
        return FourierExcitation(q0, a, b, period, cyc, multiples=tuple(int(m) for m in multiples))

    def cost(x):
        tr = build(x)
        q, qd, qdd = tr.sample_many(t)
        pen = (
            np.sum(np.maximum(0, q - hi_m) ** 2 + np.maximum(0, lo_m - q) ** 2) / span.mean() ** 2
            + np.sum(np.maximum(0, np.abs(qd) - v_max) ** 2)
            + np.sum(np.maximum(0, np.abs(qdd) - a_max) ** 2)
        )
        c = math.log(excitation_condition(params, tr, samples=len(t)))
        if force_noise is not None:
            c += math.log(max(relative_std_bound(params, build(x, cycles), force_noise, samples=len(t)).values()))
        return c + 1e3 * pen

    res = minimize(cost, x0, method="Powell", options={"maxfev": max_iter, "xtol": 1e-4, "ftol": 1e-6})
    tr = build(res.x)
    q, qd, qdd = tr.sample_many(np.linspace(0.0, period, 4000))
    if np.any(q < lo - 1e-9) or np.any(q > hi + 1e-9):
        raise PlanError("excitation: the optimiser left a joint range; widen the margin or lower v_max")
    return tr, excitation_condition(params, tr)
