"""Identifying the base parameters from logged positions and forces (weighted least squares).

1. Velocities and accelerations from the positions by a zero-phase filter: a 4th-order
   Butterworth low-pass run forwards and backwards (``scipy.signal.filtfilt``: no phase
   lag) at ``cutoff_hz``, then central differences. The forces are filtered the same way
   (parallel filtering: the same delay and attenuation on both sides of tau = Y theta).
2. The regressor (:mod:`scara_mj.model.regressor`) on the identifiable combinations under the
   log's gravity, one row every half period of the cutoff (the filtered noise is correlated
   over that time).
3. Least squares per joint residual scale: an ordinary fit, then each joint's rows weighted by
   1 / sigma_j (its residual's standard deviation), refitted; the covariance
   (Wᵀ W)^-1 gives each base parameter's standard deviation.

A log that does not excite every base parameter (rank-deficient regressor), one too short
for the filter, or one with non-finite samples is refused with what is missing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .regressor import PARAMETERS, identifiable, parameters, regressor

__all__ = ["Identification", "identify", "derivatives"]


@dataclass(frozen=True)
class Identification:
    """names: the base parameters; estimate, std: their values and standard deviations;
    mapping: (len(names), 20) theta -> base (:func:`scara_mj.model.regressor.identifiable`);
    residual_rms: per joint, of the weighted fit (N m, N m, N); condition: of the
    column-scaled regressor; samples: rows used per joint."""

    names: list[str]
    estimate: np.ndarray
    std: np.ndarray
    mapping: np.ndarray
    residual_rms: np.ndarray
    condition: float
    samples: int

    def truth(self, params) -> np.ndarray:
        """The base parameters of a known model (for a check)."""
        return self.mapping @ parameters(params)

    def predict(self, q, qd, qdd, gravity) -> np.ndarray:
        """Forces (n, 3) the identified model gives on a trajectory."""
        idx = [PARAMETERS.index(n) for n in self.names]
        return regressor(q, qd, qdd, gravity)[..., idx] @ self.estimate


def derivatives(t, q, cutoff_hz: float = 20.0):
    """(filtered q, qd, qdd) from positions sampled at times ``t`` (uniform), zero phase."""
    from scipy.signal import butter, filtfilt

    t, q = np.asarray(t, float), np.asarray(q, float)
    dt = float(t[1] - t[0])
    fs = 1.0 / dt
    if not 0 < cutoff_hz < 0.5 * fs:
        raise ValueError(f"cutoff_hz = {cutoff_hz}: must lie in (0, {0.5 * fs:g}) Hz (half the sampling rate)")
    b, a = butter(4, cutoff_hz / (0.5 * fs))
    qf = filtfilt(b, a, q, axis=0)
    qd = np.gradient(qf, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    return qf, qd, qdd, (b, a)


def identify(t, q, tau, gravity=(0.0, 0.0, -9.81), *, cutoff_hz: float = 20.0, decimate: int | None = None,
             trim_s: float = 0.2) -> Identification:
    """Base parameters from a log: times ``t`` (n,), positions ``q`` (n, 3), applied joint
    forces ``tau`` (n, 3). ``trim_s`` seconds are dropped at both ends (filter transients).
    ``decimate`` defaults to one row per half period of the cutoff (fs / (2 cutoff)): the
    filtered noise is correlated over that time, and rows closer together would make the
    standard deviations too small."""
    from scipy.signal import filtfilt

    t, q, tau = (np.asarray(x, float) for x in (t, q, tau))
    n = len(t)
    if q.shape != (n, 3) or tau.shape != (n, 3):
        raise ValueError(f"log: t ({n},), q and tau (n, 3) expected, got {q.shape} and {tau.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and np.all(np.isfinite(tau))):
        bad = int(np.argmax(~(np.isfinite(q).all(1) & np.isfinite(tau).all(1) & np.isfinite(t))))
        raise ValueError(f"log: non-finite samples (the first at row {bad}); remove or fill them first")
    if n < 200:
        raise ValueError(f"log: {n} samples are too few (at least 200, a few seconds of motion)")
    qf, qd, qdd, (b, a) = derivatives(t, q, cutoff_hz)
    tf = filtfilt(b, a, tau, axis=0)
    dt = float(t[1] - t[0])
    k0 = int(round(trim_s / dt))
    if decimate is None:
        decimate = int(round(1.0 / (dt * 2.0 * cutoff_hz)))
    rows = slice(k0, n - k0, max(1, int(decimate)))
    names, T = identifiable(gravity)
    idx = [PARAMETERS.index(nm) for nm in names]
    Y = regressor(qf[rows], qd[rows], qdd[rows], gravity)[..., idx]      # (m, 3, p)
    y = tf[rows]
    m, p = Y.shape[0], len(idx)
    A = Y.reshape(-1, p)
    scale = np.linalg.norm(A, axis=0)
    if np.any(scale == 0):
        missing = [names[j] for j in np.nonzero(scale == 0)[0]]
        raise ValueError(f"log: the motion does not excite {', '.join(missing)} (their regressor columns are 0)")
    s = np.linalg.svd(A / scale, compute_uv=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
    if not cond < 1e8:
        raise ValueError(f"log: not exciting enough: the regressor is rank deficient (condition {cond:.1e}); "
                         "record an exciting trajectory (scenario 'excitation')")
    theta = np.linalg.lstsq(A, y.reshape(-1), rcond=None)[0]
    res = (y - Y @ theta)
    sigma = np.maximum(res.std(axis=0), 1e-12)
    w = np.tile(1.0 / sigma, m)
    Aw, yw = A * w[:, None], y.reshape(-1) * w
    theta = np.linalg.lstsq(Aw, yw, rcond=None)[0]
    rw = yw - Aw @ theta
    dof = max(1, Aw.shape[0] - p)
    cov = np.linalg.inv(Aw.T @ Aw) * float(rw @ rw) / dof
    res = (y - Y @ theta)
    return Identification(names, theta, np.sqrt(np.diag(cov)), T, np.sqrt(np.mean(res**2, axis=0)), cond, m)
