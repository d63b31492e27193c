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

4. Physical parameters (:func:`to_params`): the base parameters determine some physical
   parameters only in combination (the link masses and their first moments, the quill's
   inertia and the link inertias share terms); the combinations are split as in a *prior*
   parameter set (the geometry and the splits the log cannot tell: link masses m1, m2, COM c1,
   quill inertia, armature of joint 1, the spring reference of the quill, the payload). If
   the plain fit gives an inconsistent model (a negative mass, inertia, damping, friction or
   spring, a COM off its link, a spring rest position outside the joint's reach), it is
   refitted by weighted least squares under those conditions as constraints (SLSQP, in
   variables scaled by the standard deviations): :func:`make_consistent`. A consistent
   model's MJCF satisfies MuJoCo's inertia triangle inequality (its link inertias are
   (0.05 I, I, I) and the quill's (side, side, Izz) with side >= Izz / 2).

A log that does not excite every base parameter (rank-deficient regressor), one too short
for the filter, or one with non-finite samples is refused with what is missing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..schema import Bounds
from .params import ScaraParams
from .regressor import OFF_AXIS_PARAMETERS, PARAMETERS, identifiable, parameters, regressor
from .sampling import check_time_axis

__all__ = [
    "Identification",
    "identify",
    "prepare",
    "derivatives",
    "to_params",
    "consistency",
    "make_consistent",
    "emulate_sensors",
    "OptionError",
    "OPTION_RANGES",
    "check_option",
    "sampling_rate",
]


#: The largest condition number of the column-scaled regressor a log may have: far above the
#: shipped excitation's and far below a settling fixed point's (docs/guide/identification.md).
MAX_CONDITION = 1e4


class OptionError(ValueError):
    """An option of the identification outside its range, in one line: ``option`` (its
    Python name), ``value``, ``why`` (what it must be). :meth:`named` says the same with the
    option spelled as the caller's user wrote it (``--cutoff-hz`` on the command line)."""

    def __init__(self, option: str, value: Any, why: str):
        self.option, self.value, self.why = option, value, why
        super().__init__(self.named(option))

    def named(self, name: str) -> str:
        """The message with the option called ``name``."""
        shown = f"{self.value:g}" if isinstance(self.value, float) else repr(self.value)
        return f"{name} = {shown}: {self.why}"


#: Each number option of the identification: (an integer?, its range, unit, what it is).
OPTION_RANGES: dict[str, tuple[bool, Bounds, str, str]] = {
    "cutoff_hz": (False, Bounds(0.0, low_open=True), "Hz", ""),
    "trim_s": (False, Bounds(0.0), "s", "dropped at each end"),
    "decimate": (True, Bounds(1.0), "", "one row every this many samples"),
    "slow_fraction": (False, Bounds(0.0, 1.0, True, True), "", "a fraction of the RMS speed"),
    "slow_window_s": (False, Bounds(0.0, 2.0), "s", ""),
    "lags": (True, Bounds(1.0, 200.0), "", ""),
    "encoder_bits": (True, Bounds(8.0, 32.0), "", "bits a turn"),
    "quill_step": (False, Bounds(0.0, 0.01, True, True), "m", ""),
    "force_noise": (False, Bounds(0.0, 0.5, high_open=True), "", "a fraction of the force limits"),
    "seed": (True, Bounds(0.0), "", ""),
}
REVERSALS = ("auto", "exclude", "keep")
#: The options that take one of a few words: (the words, how a message offers them).
_CHOICES = {
    "hold": (
        ("zoh", "sample"),
        "choose 'zoh' (each force held until the next row, as a controller applies it) or 'sample' "
        "(forces sampled at the row's time)",
    ),
    "reversals": (REVERSALS, f"choose one of {', '.join(map(repr, REVERSALS))}"),
}


def check_option(name: str, value: Any, *, fs: float | None = None, log: str = "the log") -> Any:
    """``value`` of the option ``name`` checked against its range (:data:`OPTION_RANGES`,
    ``hold`` and ``reversals`` against their choices) and returned; ``cutoff_hz`` must also
    lie below the Nyquist frequency ``fs / 2`` of ``log`` when its sampling rate ``fs``
    (Hz) is given.

    Raises
    ------
    OptionError
        Naming the option, the value and the range.
    """
    if name in _CHOICES:
        words, offer = _CHOICES[name]
        if not isinstance(value, str) or value not in words:
            raise OptionError(name, value, offer)
        return value
    integer, b, unit, what = OPTION_RANGES[name]
    rng = f"{b.text} {unit}".strip()
    if name == "cutoff_hz" and fs is not None:
        rng += f" and below the Nyquist frequency {0.5 * fs:g} Hz of {log}"
    verb = "must be an integer" if integer else "must lie" if rng.startswith("in ") else "must be"
    why = f"{verb} {rng}" + (f" ({what})" if what else "")
    if integer:
        ok = (
            isinstance(value, (int, np.integer))
            and not isinstance(value, (bool, np.bool_))
            and b.contains(float(value))
        )
    else:
        ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))
        ok = ok and math.isfinite(value) and b.contains(float(value))
    if ok and name == "cutoff_hz" and fs is not None and not value < 0.5 * fs:
        ok = False
    if not ok:
        raise OptionError(name, value, why)
    return value


def sampling_rate(t) -> float | None:
    """1 / (t[1] - t[0]) of a log's times (Hz); None when they cannot tell one."""
    try:
        t = np.asarray(t, float)
    except (TypeError, ValueError):
        return None
    if t.ndim != 1 or len(t) < 2 or not np.isfinite(t[:2]).all() or not t[1] > t[0]:
        return None
    return float(1.0 / (t[1] - t[0]))


@dataclass(frozen=True)
class Identification:
    """names: the base parameters; estimate, std: their values and standard deviations;
    mapping: (len(names), 20, or 23 with the off-axis columns) theta -> base
    (:func:`scara_mj.model.regressor.identifiable`);
    residual_rms: per joint, of the weighted fit (N m, N m, N); condition: of the
    column-scaled regressor; samples: rows used per joint."""

    names: list[str]
    estimate: np.ndarray
    std: np.ndarray
    mapping: np.ndarray
    residual_rms: np.ndarray
    condition: float
    samples: int
    gravity: tuple = (0.0, 0.0, -9.81)
    constrained: tuple = ()  # the consistency conditions active in a constrained refit
    system: tuple | None = field(default=None, repr=False, compare=False)  # (A, y, weights) of the fit
    std_classical: np.ndarray | None = None  # sigma^2 (AᵀA)^-1: valid only when the residual is white noise
    diagnostics: FitDiagnostics | None = field(default=None, compare=False)

    @property
    def off_axis(self) -> bool:
        """Whether the fit has the columns of centres of mass off the links' axes."""
        return self.mapping.shape[1] > len(PARAMETERS)

    def truth(self, params) -> np.ndarray:
        """The base parameters of a known model (for a check)."""
        return self.mapping @ parameters(params, off_axis=self.off_axis)

    def predict(self, q, qd, qdd, gravity) -> np.ndarray:
        """Forces (n, 3) the identified model gives on a trajectory."""
        all_names = PARAMETERS + OFF_AXIS_PARAMETERS
        idx = [all_names.index(n) for n in self.names]
        return regressor(q, qd, qdd, gravity, off_axis=self.off_axis)[..., idx] @ self.estimate


def derivatives(t, q, cutoff_hz: float = 20.0):
    """(filtered q, qd, qdd) from positions sampled at times ``t`` (uniform), zero phase."""
    from scipy.signal import butter, filtfilt

    t, q = np.asarray(t, float), np.asarray(q, float)
    dt = float(t[1] - t[0])
    fs = 1.0 / dt
    check_option("cutoff_hz", cutoff_hz, fs=fs)
    b, a = butter(4, cutoff_hz / (0.5 * fs))
    qf = filtfilt(b, a, q, axis=0)
    qd = np.gradient(qf, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    return qf, qd, qdd, (b, a)


def _aligned(t, q, tau, hold: str):
    """Checked arrays, the forces aligned with the rows they act about (``hold``)."""
    t, q, tau = (np.asarray(x, float) for x in (t, q, tau))
    n = len(t)
    if t.ndim != 1 or q.shape != (n, 3) or tau.shape != (n, 3):
        raise ValueError(f"log: t ({n},), q and tau (n, 3) expected, got {q.shape} and {tau.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and np.all(np.isfinite(tau))):
        bad = int(np.argmax(~(np.isfinite(q).all(1) & np.isfinite(tau).all(1) & np.isfinite(t))))
        raise ValueError(f"log: non-finite samples (the first at row {bad}); remove or fill them first")
    if n < 200:
        raise ValueError(f"log: {n} samples are too few (at least 200, a few seconds of motion)")
    check_time_axis(t, "log")
    check_option("hold", hold)
    if hold == "zoh":
        # tau_k acts over [t_k, t_k+1): the force about t_k is the mean of the two held values
        # (without this, the half-step lag reads as viscous damping: M w^2 dt / 2 per joint).
        tau = np.vstack([tau[:1], 0.5 * (tau[1:] + tau[:-1])])
    return t, q, tau


def _check_rows(t, cutoff_hz, decimate, trim_s) -> None:
    """The options choosing a fit's rows, checked before any work."""
    check_option("cutoff_hz", cutoff_hz, fs=sampling_rate(t))
    if decimate is not None:
        check_option("decimate", decimate)
    check_option("trim_s", trim_s)


def _rows(t, n: int, trim_s: float, cutoff_hz: float, decimate: int | None) -> slice:
    dt = float(t[1] - t[0])
    k0 = int(round(trim_s / dt))
    if n - 2 * k0 < 2:
        raise OptionError("trim_s", trim_s, f"must be >= 0 s and below half the log's duration ({0.5 * n * dt:g} s)")
    if decimate is None:
        decimate = int(round(1.0 / (dt * 2.0 * cutoff_hz)))
    return slice(k0, n - k0, max(1, int(decimate)))


def prepare(t, q, tau, *, cutoff_hz: float = 20.0, decimate: int | None = None, trim_s: float = 0.2, hold: str = "zoh"):
    """The rows a fit uses: (t, q, qd, qdd, tau) at every ``decimate``-th sample after the
    checks, the zero-order-hold alignment and the zero-phase filtering described above,
    ``trim_s`` dropped at both ends (filter transients)."""
    from scipy.signal import filtfilt

    _check_rows(t, cutoff_hz, decimate, trim_s)
    t, q, tau = _aligned(t, q, tau, hold)
    qf, qd, qdd, (b, a) = derivatives(t, q, cutoff_hz)
    tf = filtfilt(b, a, tau, axis=0)
    rows = _rows(t, len(t), trim_s, cutoff_hz, decimate)
    return t[rows], qf[rows], qd[rows], qdd[rows], tf[rows]


def slow_rows(qd, dt: float, slow_fraction: float, window_s: float) -> np.ndarray:
    """(n, 3) bool: the samples of each joint within ``window_s`` of a moment its speed is
    below ``slow_fraction`` x its RMS speed (velocity reversals and rests), for velocities
    ``qd`` (n, 3) sampled every ``dt`` s. There the sign(qd) law of dry friction is not what
    acts (stiction, MuJoCo's soft friction constraint, Stribeck), and the zero-phase filter
    spreads that difference over about 2 / cutoff_hz either side."""
    from scipy.ndimage import binary_dilation

    qd = np.asarray(qd, float)
    slow = np.abs(qd) < slow_fraction * np.sqrt(np.mean(qd**2, axis=0))
    k = int(round(window_s / dt))
    if k == 0:
        return slow
    grow = np.ones(2 * k + 1, bool)
    return np.stack([binary_dilation(slow[:, j], grow) for j in range(qd.shape[1])], axis=1)


@dataclass(frozen=True)
class FitDiagnostics:
    """What the residual of a fit says about the model (per joint, arrays of shape (3,)).

    normalised residuals e = r / sigma_j over the rows used, sigma_j the joint's residual
    standard deviation:

    autocorrelation: e's lag-1 autocorrelation (rows one filter half-period apart);
    ljung_box_p: the Ljung-Box test's p-value over ``lags`` lags (small: the residual is
    not white; also the case for sensor noise that the filter colours, e.g. encoder
    quantisation differentiated twice, which alternates in sign from row to row);
    variance_ratio: Var(sum of ``block`` consecutive e) / (``block`` Var(e)): 1 for white
    noise, below 1 for noise the filter colours, above 1 when the residual drifts slowly
    with the motion, which is what a missing or misshapen model term does (a finding above
    the larger of :data:`VARIANCE_RATIO` and 1 + 5 sd, with sd = sqrt(2 (2k - 1)(k - 1) /
    (3 k n)) its standard deviation under white noise over n rows: 0.08 for k = 8 and
    n = 1500 rows, 0.2 for 200);
    speed_bins: (3, 4) RMS of e in the quartiles of |qd| (slowest first): 1 everywhere when
    the residual does not depend on speed (a finding when the largest exceeds the smallest
    by the larger of :data:`SPEED_RATIO` and 1 + 6 / sqrt(n / 2), n / 4 rows a quartile);
    reversal_ratio: the fit on every row's residual RMS near velocity reversal (the rows of
    :func:`slow_rows`) over its RMS elsewhere: about 1 when sign(qd) friction (or none)
    describes the plant there;
    excluded_share: the share of each joint's rows left out near velocity reversal;
    excluded_rms: RMS of the final fit's residual on the rows near reversal, over sigma_j
    (how far the model is from the plant there, whether the rows were used or not);
    findings: one sentence per problem found, naming the joint and the region;
    calibrated: no finding: the standard deviations can be read as such."""

    autocorrelation: np.ndarray
    ljung_box_p: np.ndarray
    variance_ratio: np.ndarray
    speed_bins: np.ndarray
    reversal_ratio: np.ndarray
    excluded_share: np.ndarray
    excluded_rms: np.ndarray
    lags: int
    findings: tuple[str, ...]
    block: int = 8

    @property
    def calibrated(self) -> bool:
        return not self.findings

    def to_dict(self) -> dict:
        """Plain values (for a JSON report)."""
        return {
            "calibrated": self.calibrated,
            "findings": list(self.findings),
            "lag1_autocorrelation": self.autocorrelation.tolist(),
            "ljung_box_p": self.ljung_box_p.tolist(),
            "ljung_box_lags": self.lags,
            "variance_ratio": self.variance_ratio.tolist(),
            "variance_ratio_block_rows": self.block,
            "residual_rms_by_speed_quartile": self.speed_bins.tolist(),
            "reversal_ratio": self.reversal_ratio.tolist(),
            "excluded_share": self.excluded_share.tolist(),
            "near_reversal_residual_rms_over_sigma": [
                None if not np.isfinite(x) else float(x) for x in self.excluded_rms
            ],
        }


#: A residual whose variance ratio (see :class:`FitDiagnostics`) exceeds this drifts with the motion.
VARIANCE_RATIO = 1.5
#: A residual whose RMS in one quartile of speed exceeds another's by this factor depends on speed.
SPEED_RATIO = 1.5
#: Rows left out whose residual exceeds this many sigma (RMS) are named as a mismatch there.
EXCLUDED_SIGMA = 3.0


def _diagnose(res, use, qd, sigma, near, ratio, lags: int) -> FitDiagnostics:
    """The :class:`FitDiagnostics` of a fit's residual ``res`` (m, 3) on the rows ``use``."""
    from scipy.stats import chi2

    joint = ("theta1", "theta2", "d3")
    ac, pv, vr = np.zeros(3), np.ones(3), np.ones(3)
    k = 8
    bins = np.full((3, 4), np.nan)
    exc_share, exc_rms = np.zeros(3), np.full(3, np.nan)
    findings = []
    for j in range(3):
        e = res[use[:, j], j] / sigma[j]
        n = len(e)
        e0 = e - e.mean()
        den = float(e0 @ e0) or 1.0
        rho = np.array([float(e0[k:] @ e0[:-k]) / den for k in range(1, lags + 1)])
        ac[j] = rho[0]
        q_lb = n * (n + 2) * float(np.sum(rho**2 / (n - np.arange(1, lags + 1))))
        pv[j] = float(chi2.sf(q_lb, lags))
        nb = len(e0) // k
        vr[j] = float(np.var(e0[: nb * k].reshape(nb, k).sum(axis=1)) / (k * np.var(e0))) if nb > 1 else 1.0
        speed = np.abs(qd[use[:, j], j])
        edges = np.quantile(speed, [0.25, 0.5, 0.75])
        which = np.searchsorted(edges, speed)
        bins[j] = [np.sqrt(np.mean(e[which == b] ** 2)) if np.any(which == b) else np.nan for b in range(4)]
        exc_share[j] = 1.0 - use[:, j].mean()
        if near[:, j].any():
            exc_rms[j] = float(np.sqrt(np.mean(res[near[:, j], j] ** 2)) / sigma[j])
        k_sd = np.sqrt(2.0 * (2 * k - 1) * (k - 1) / (3.0 * k * max(n, 1)))
        if vr[j] > max(VARIANCE_RATIO, 1.0 + 5.0 * k_sd):
            findings.append(
                f"joint {j + 1} ({joint[j]}): the residual is not noise: it drifts with the motion (variance "
                f"ratio {vr[j]:.2f} over {k} rows, lag-1 autocorrelation {rho[0]:.2f}): a force the model lacks"
            )
        lo, hi = int(np.nanargmin(bins[j])), int(np.nanargmax(bins[j]))
        if bins[j, hi] > max(SPEED_RATIO, 1.0 + 6.0 / np.sqrt(max(n, 2) / 2.0)) * bins[j, lo]:
            span = [0.0, *edges, float(speed.max())]
            findings.append(
                f"joint {j + 1} ({joint[j]}): the residual depends on speed: {bins[j, hi]:.2f} sigma at "
                f"|qd| in [{span[hi]:.3g}, {span[hi + 1]:.3g}] against {bins[j, lo]:.2f} at "
                f"[{span[lo]:.3g}, {span[lo + 1]:.3g}] (friction or damping of another shape?)"
            )
    return FitDiagnostics(ac, pv, vr, bins, np.asarray(ratio, float), exc_share, exc_rms, lags, tuple(findings), k)


def _robust_cov(Aw, rw, m: int, p: int, lags: int) -> np.ndarray:
    """Newey-West covariance of the weighted least squares: (AᵀA)^-1 S (AᵀA)^-1 with S the
    Bartlett-weighted sum of the scores' autocovariances up to ``lags`` rows. Unlike
    sigma^2 (AᵀA)^-1 it holds when the residual's spread varies along the run
    (heteroscedastic) and when it is correlated in time (a model mismatch is both)."""
    Binv = np.linalg.inv(Aw.T @ Aw)
    # Each residual scaled by 1 / sqrt(1 - h), h its row's leverage (MacKinnon and White's
    # HC2): a fitted residual is smaller than the noise it stands for, the more so where few
    # rows carry a parameter (a joint whose rows near reversal are mostly left out).
    h = np.einsum("ij,jk,ik->i", Aw, Binv, Aw)
    r = rw / np.sqrt(np.clip(1.0 - h, 1e-6, None))
    g = (Aw * r[:, None]).reshape(m, 3, p).sum(axis=1)  # (m, p): each row's score
    S = g.T @ g
    for k in range(1, lags + 1):
        G = g[k:].T @ g[:-k]
        S += (1.0 - k / (lags + 1.0)) * (G + G.T)
    return Binv @ S @ Binv


#: ``reversals="auto"`` leaves a joint's rows near velocity reversal out when the plain fit's
#: residual there is this many times its RMS elsewhere: above what logs of arms without dry
#: friction show, below what MuJoCo's ``frictionloss`` gives (docs/guide/identification.md).
REVERSAL_RATIO = 1.3


def _weighted_fit(A, Y, y, use):
    """Ordinary, then per-joint weighted least squares on the rows ``use`` (m, 3):
    (theta, weights (3 m,), weighted residual (3 m,))."""
    m = Y.shape[0]
    mask = use.reshape(-1).astype(float)
    theta = np.linalg.lstsq(A * mask[:, None], y.reshape(-1) * mask, rcond=None)[0]
    res = y - Y @ theta
    sigma = np.array([max(float(res[use[:, j], j].std()), 1e-12) for j in range(3)])
    w = np.tile(1.0 / sigma, m) * mask
    Aw, yw = A * w[:, None], y.reshape(-1) * w
    theta = np.linalg.lstsq(Aw, yw, rcond=None)[0]
    return theta, w, yw - Aw @ theta


def _system(t, q, tau, gravity, hold, cutoff_hz, trim_s, decimate, slow_fraction, window, off_axis=False):
    """The rows of the fit: (base names, their mapping, Y (m, 3, p), filtered forces y (m, 3),
    filtered velocities (m, 3), the rows near velocity reversal (m, 3) bool)."""
    from scipy.signal import filtfilt

    t, q, tau = _aligned(t, q, tau, hold)
    qf_all, qd_all, qdd_all, (b, a) = derivatives(t, q, cutoff_hz)
    # The Coulomb columns filtered like the forces (parallel filtering): the filtered force
    # of a sign(qd) friction is a smoothed step, which an unfiltered sign column would miss.
    coulomb = filtfilt(b, a, np.sign(qd_all), axis=0)
    rows = _rows(t, len(t), trim_s, cutoff_hz, decimate)
    near = slow_rows(qd_all, float(t[1] - t[0]), float(slow_fraction), float(window))[rows]
    qf, qd, qdd = qf_all[rows], qd_all[rows], qdd_all[rows]
    y = filtfilt(b, a, tau, axis=0)[rows]
    names, T = identifiable(gravity, off_axis=off_axis)
    all_names = PARAMETERS + OFF_AXIS_PARAMETERS
    Y = regressor(qf, qd, qdd, gravity, off_axis=off_axis)[..., [all_names.index(nm) for nm in names]]
    for j in range(3):
        if f"FC{j + 1}" in names:
            Y[:, j, names.index(f"FC{j + 1}")] = coulomb[rows][:, j]
    scale = np.linalg.norm(Y.reshape(-1, len(names)), axis=0)
    if np.any(scale == 0):
        missing = [names[j] for j in np.nonzero(scale == 0)[0]]
        raise ValueError(f"log: the motion does not excite {', '.join(missing)} (their regressor columns are 0)")
    return names, T, Y, y, qd, near


def _reversal_rows(A, Y, y, near, reversals: str):
    """(rows used (m, 3), the residual ratio near reversal / elsewhere per joint, the joints
    whose rows near reversal are left out, the fit on every row)."""
    every = _weighted_fit(A, Y, y, np.ones(near.shape, bool))
    theta0 = every[0]
    r0 = y - Y @ theta0
    ratio = np.array(
        [
            np.sqrt(np.mean(r0[near[:, j], j] ** 2) / max(np.mean(r0[~near[:, j], j] ** 2), 1e-300))
            if near[:, j].any() and (~near[:, j]).any()
            else 1.0
            for j in range(3)
        ]
    )
    if reversals == "exclude":
        drop = np.ones(3, bool)
    elif reversals == "keep":
        drop = np.zeros(3, bool)
    else:
        drop = ratio > REVERSAL_RATIO
    return ~(near & drop[None, :]), ratio, drop, every


def _numbers(x) -> bool:
    """``x`` is a sequence of real numbers (not strings or booleans)."""
    try:
        return all(isinstance(v, (int, float, np.number)) and not isinstance(v, (bool, np.bool_)) for v in x)
    except TypeError:
        return False


def _check_fit_options(t, cutoff_hz, decimate, trim_s, hold, slow_fraction, slow_window_s) -> float:
    """The options of a fit checked at entry, before any work (the cutoff against the log's
    Nyquist frequency where its times tell it); returns the slow-row window (s): the one
    given, else 2 / cutoff_hz, the zero-phase filter's reach."""
    _check_rows(t, cutoff_hz, decimate, trim_s)
    check_option("hold", hold)
    check_option("slow_fraction", slow_fraction)
    if slow_window_s is None:
        return 2.0 / cutoff_hz
    return float(check_option("slow_window_s", slow_window_s))


def identify(
    t,
    q,
    tau,
    gravity=(0.0, 0.0, -9.81),
    *,
    cutoff_hz: float = 20.0,
    decimate: int | None = None,
    trim_s: float = 0.2,
    hold: str = "zoh",
    reversals: str = "auto",
    slow_fraction: float = 0.1,
    slow_window_s: float | None = None,
    lags: int | None = None,
    off_axis: bool = False,
) -> Identification:
    """Base parameters from a log: times ``t`` (n,), positions ``q`` (n, 3), applied joint
    forces ``tau`` (n, 3) (``hold="zoh"``: each held from its row to the next, as a
    controller's output is; ``"sample"``: sampled at the row's time). ``trim_s`` seconds are
    dropped at both ends (filter transients). ``decimate`` defaults to one row per half period
    of the cutoff (fs / (2 cutoff)): the filtered noise is correlated over that time.

    Dry friction. The Coulomb columns are sign(qd) filtered as the forces are (parallel
    filtering). Near a velocity reversal no sign(qd) law is what acts (stiction; MuJoCo's
    ``frictionloss`` is a soft constraint whose force passes through zero over a speed range
    that grows with the acceleration; a drive's Stribeck curve): a joint's rows within
    ``slow_window_s`` (default 2 / cutoff_hz, the filter's reach) of a moment its speed is
    below ``slow_fraction`` x its RMS speed (:func:`slow_rows`) are left out of that joint's
    equations under ``reversals="exclude"``, never under ``"keep"``, and under ``"auto"``
    when the plain fit's residual there exceeds :data:`REVERSAL_RATIO` x its RMS elsewhere.

    Uncertainty. ``std`` is the larger of the Newey-West standard deviation (robust to a
    residual whose spread varies along the run or that is correlated in time; ``lags`` rows
    wide, default 4 (m / 100)^(2/9); residuals leverage-corrected, HC2) and the textbook
    one, sigma^2 (AᵀA)^-1, kept as ``std_classical``;
    ``diagnostics`` (:class:`FitDiagnostics`) says whether the residual is noise and, when it
    is not, which joint and which region: then the standard deviations are not calibrated.

    Off-axis centres of mass. ``off_axis=True`` adds the columns of COMs off the links' axes
    (:data:`scara_mj.model.regressor.OFF_AXIS_PARAMETERS`; with gravity along z, MY2L1 joins
    the base set): for a robot whose link 2 (with the quill) has its COM off the line to the
    slide axis, as most imported robots have."""
    window = _check_fit_options(t, cutoff_hz, decimate, trim_s, hold, slow_fraction, slow_window_s)
    check_option("reversals", reversals)
    if lags is not None:
        check_option("lags", lags)
    g = np.asarray(gravity, dtype=float) if _numbers(gravity) else None
    if g is None or g.shape != (3,) or not np.isfinite(g).all():
        raise ValueError(f"gravity = {gravity!r}: expected 3 finite numbers (m/s^2)")
    names, T, Y, y, qd, near = _system(
        t, q, tau, gravity, hold, cutoff_hz, trim_s, decimate, slow_fraction, window, bool(off_axis)
    )
    m, p = Y.shape[0], len(names)
    A = Y.reshape(-1, p)
    use, ratio, drop, every = _reversal_rows(A, Y, y, near, reversals)
    few = [j + 1 for j in range(3) if use[:, j].sum() < 2 * p]
    if few:
        raise ValueError(
            f"log: joint(s) {', '.join(map(str, few))} keep too few rows away from velocity reversal "
            f"(slow_fraction = {slow_fraction}, "
            + (
                f"slow_window_s = {window:g}); lower them"
                if slow_window_s is not None
                else f"within 2 / cutoff_hz = {window:g} s of a slow moment); raise the cutoff"
            )
            + " or log more motion"
        )
    mask = use.reshape(-1)
    s = np.linalg.svd(A[mask] / np.linalg.norm(A[mask], axis=0), compute_uv=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
    if not cond <= MAX_CONDITION:
        what = "ill-conditioned" if cond < 1e12 else "rank deficient"
        raise ValueError(
            f"log: not exciting enough: the regressor is {what} "
            f"(condition {cond:.1e}, at most {MAX_CONDITION:.0e}: some base parameters would be "
            "guesses); record an exciting trajectory (scenario 'excitation')"
        )
    theta, w, rw = _weighted_fit(A, Y, y, use) if drop.any() else every  # every row: that fit is done
    Aw = A * w[:, None]
    n_used = int(mask.sum())
    cov = np.linalg.inv(Aw.T @ Aw) * float(rw @ rw) / max(1, n_used - p)
    nw_lags = lags if lags is not None else max(1, int(4 * (m / 100.0) ** (2.0 / 9.0)))
    robust = _robust_cov(Aw, rw, m, p, nw_lags)
    res = y - Y @ theta
    sigma = np.array([float(res[use[:, j], j].std()) or 1e-12 for j in range(3)])
    diag = _diagnose(res, use, qd, sigma, near, ratio, lags if lags is not None else max(10, nw_lags))
    return Identification(
        names,
        theta,
        # The larger of the two: each is too small in its own case (the classical one when the
        # residual's spread varies or is correlated in time, the sandwich when few rows
        # carry a parameter); their coverage is in docs/guide/identification.md.
        np.maximum(np.sqrt(np.diag(robust)), np.sqrt(np.diag(cov))),
        T,
        np.array([np.sqrt(np.mean(res[use[:, j], j] ** 2)) for j in range(3)]),
        cond,
        m,
        gravity=tuple(float(g) for g in gravity),
        system=(A, y.reshape(-1), w),
        std_classical=np.sqrt(np.diag(cov)),
        diagnostics=diag,
    )


def emulate_sensors(
    params: ScaraParams,
    q,
    tau,
    *,
    encoder_bits: int = 18,
    quill_step: float = 1e-6,
    force_noise: float = 0.002,
    seed: int = 0,
):
    """What a robot's sensors would have logged of an exact (simulated) motion: hinge angles
    quantised to ``encoder_bits`` bits a turn, the quill to ``quill_step`` m, and Gaussian
    force noise of ``force_noise`` x each force limit (standard deviation). Deterministic
    for a seed."""
    for name, value in (("encoder_bits", encoder_bits), ("quill_step", quill_step), ("force_noise", force_noise)):
        check_option(name, value)
    check_option("seed", seed)
    step = np.array([2 * np.pi / 2**encoder_bits, 2 * np.pi / 2**encoder_bits, quill_step])
    rng = np.random.default_rng(seed)
    q = np.round(np.asarray(q, float) / step) * step
    tau = np.asarray(tau, float) + rng.normal(0.0, force_noise, np.shape(tau)) * np.asarray(params.force_limits)
    return q, tau


# ---- from base parameters to a physical, consistent model --------------------------------------
def _physical(values: dict, prior: ScaraParams, beta_kq3: float) -> dict:
    """The physical quantities the base parameters ``values`` give with ``prior``'s splits."""
    p = prior
    L1, L2 = p.link1_length, p.link2_length
    m1, m2 = p.link1_mass, p.link2_mass
    lc1 = p.link1_com * L1
    izz3 = p.quill_inertia + p.payload_inertia
    m3 = values["M3"] - beta_kq3 * values["K3"] * p.spring_ref[2]
    # the quill's COM off its axis and link 1's lateral offset: the prior's (0 on the axes)
    x3, y3, y1 = p.quill_com_x, p.quill_com_y, p.link1_com_lateral
    mq = m3 - p.payload_mass
    e3 = mq * (2.0 * L2 * x3 + x3**2 + y3**2)
    m2lc2 = values["MX2L1"] / L1 - m3 * L2 - mq * x3
    m2y2 = values["MY2L1"] / L1 - mq * y3 if "MY2L1" in values else m2 * p.link2_com_lateral
    out = {
        "m3": m3,
        "quill_mass": mq,
        "arm3": values["M3A"] - m3,
        "m2lc2": m2lc2,
        "link2_com": m2lc2 / (m2 * L2),
        "link2_com_lateral": m2y2 / m2,
        "link2_inertia": values["ZZ2"] - izz3 - m3 * L2**2 - e3 - (m2lc2**2 + m2y2**2) / m2,
        "link1_inertia": values["ZZ1"] - values["ZZ2"] - (m2 + m3) * L1**2 - p.armature[0] - m1 * (lc1**2 + y1**2),
        "arm2": values["JA2"],
    }
    for j in range(3):
        out[f"K{j + 1}"], out[f"D{j + 1}"], out[f"FC{j + 1}"] = (
            values[f"K{j + 1}"],
            values[f"D{j + 1}"],
            values[f"FC{j + 1}"],
        )
    return out


def _conditions(values: dict, prior: ScaraParams, beta_kq3: float) -> dict[str, float]:
    """Each consistency condition as a number that must be >= 0."""
    ph = _physical(values, prior, beta_kq3)
    tiny_i = 1e-9 * max(values["ZZ1"], 1e-12)
    c = {
        "quill mass > 0": ph["quill_mass"] - 1e-6,
        "armature d3 >= 0": ph["arm3"],
        "link2 COM >= 0": ph["m2lc2"],
        "link2 COM <= L2": prior.link2_mass * prior.link2_length - ph["m2lc2"],
        "link2 inertia > 0": ph["link2_inertia"] - tiny_i,
        "link1 inertia > 0": ph["link1_inertia"] - tiny_i,
        "armature theta2 >= 0": ph["arm2"],
    }
    reach = np.maximum(np.abs(prior.lower), np.abs(prior.upper))
    for j in range(3):
        c[f"stiffness {j + 1} >= 0"] = ph[f"K{j + 1}"]
        c[f"damping {j + 1} >= 0"] = ph[f"D{j + 1}"]
        c[f"friction {j + 1} >= 0"] = ph[f"FC{j + 1}"]
    for j in range(2):  # the spring's rest position within the joint's reach: |KQ| <= K reach
        kq, k = values[f"KQ{j + 1}"], values[f"K{j + 1}"]
        c[f"spring {j + 1} rest within reach (+)"] = k * reach[j] - kq
        c[f"spring {j + 1} rest within reach (-)"] = k * reach[j] + kq
    return c


def _beta(ident: Identification) -> float:
    """M3 in the base set is M3 + beta KQ3 (gravity along z): the mapping's coefficient."""
    row = ident.mapping[ident.names.index("M3")]
    return float(row[PARAMETERS.index("KQ3")])


def _check_base_set(ident: Identification) -> None:
    need = {
        "ZZ1",
        "MX2L1",
        "ZZ2",
        "JA2",
        "M3A",
        "M3",
        "K1",
        "K2",
        "K3",
        "KQ1",
        "KQ2",
        "D1",
        "D2",
        "D3",
        "FC1",
        "FC2",
        "FC3",
    }
    if set(ident.names) - {"MY2L1"} != need:
        raise ValueError(
            f"to_params: the base set {ident.names} is not the one of gravity along z "
            f"({sorted(need)}); a tilted base is not mapped to ScaraParams yet"
        )


def consistency(ident: Identification, prior: ScaraParams) -> dict[str, float]:
    """The consistency conditions of ``ident`` under ``prior``'s splits: name -> margin (a
    negative margin is a violated condition)."""
    _check_base_set(ident)
    return _conditions(dict(zip(ident.names, ident.estimate)), prior, _beta(ident))


def make_consistent(ident: Identification, prior: ScaraParams) -> Identification:
    """``ident`` itself when consistent under ``prior``; else the weighted least-squares fit
    under the consistency conditions (SLSQP; variables scaled by the standard deviations),
    with ``constrained`` naming the conditions active at its solution."""
    from scipy.optimize import minimize

    cond = consistency(ident, prior)
    if min(cond.values()) >= 0:
        return ident
    if ident.system is None:
        raise ValueError("make_consistent: this identification keeps no weighted system to refit")
    A, y, w = ident.system
    Aw, yw = A * w[:, None], y * w
    x0, sd = ident.estimate, np.where(ident.std > 0, ident.std, 1.0)
    beta = _beta(ident)
    B = Aw * sd[None, :]
    r0 = yw - Aw @ x0
    scale = float(r0 @ r0) or 1.0

    def theta(z):
        return x0 + sd * z

    def f(z):
        r = B @ z - r0
        return float(r @ r) / scale, 2.0 * (B.T @ r) / scale

    names = list(cond)
    cons = {
        "type": "ineq",
        "fun": lambda z: np.array(list(_conditions(dict(zip(ident.names, theta(z))), prior, beta).values())),
    }
    res = minimize(
        f, np.zeros_like(x0), jac=True, constraints=[cons], method="SLSQP", options={"maxiter": 500, "ftol": 1e-12}
    )
    est = theta(res.x)
    # SLSQP meets the bounds to its tolerance; the one-parameter ones (springs, damping,
    # friction, armature >= 0) are projected exactly.
    for j, n in enumerate(ident.names):
        if n[:-1] in ("K", "D", "FC") or n == "JA2":
            est[j] = max(est[j], 0.0)
    final = _conditions(dict(zip(ident.names, est)), prior, beta)
    # Met to the solver's tolerance: a millionth of how far the plain fit was from meeting it.
    short = {n: v for n, v in final.items() if v < -1e-6 * max(abs(cond[n]), 1e-12)}
    if short:
        bad = min(short, key=lambda name: short[name])
        raise ValueError(
            f"identify: no consistent model fits this log under the prior's splits "
            f"({bad} violated by {final[bad]:.3g}); check the prior's masses and geometry"
        )
    # A consistent model that fits much worse than the plain one: the prior does not describe
    # this robot. In units of the noise variance (the weights), the increase of the residual
    # is about chi^2 with one degree of freedom per active condition when the truth meets them.
    rise = float(np.sum((yw - Aw @ est) ** 2) - np.sum((yw - Aw @ x0) ** 2))
    n_active = sum(1 for n in names if final[n] <= 1e-7 * max(1.0, abs(cond[n])))
    if rise > 25.0 * max(n_active, 1):
        raise ValueError(
            f"identify: the physically consistent fit explains this log far worse than the plain one "
            f"(residual up by {rise:.3g} noise variances over {n_active} active conditions): the "
            "prior's geometry or masses do not match this robot (a log of another robot?)"
        )
    active = tuple(n for n in names if abs(final[n]) <= 1e-7 * max(1.0, abs(cond[n])) or final[n] < 1e-12)
    resid = (y - A @ est).reshape(-1, 3)
    used = (w > 0).reshape(-1, 3)
    rms = np.array([np.sqrt(np.mean(resid[used[:, j], j] ** 2)) for j in range(3)])
    return replace(ident, estimate=est, constrained=active, residual_rms=rms)


def to_params(ident: Identification, prior: ScaraParams, name: str = "identified") -> ScaraParams:
    """The physical parameter set of a consistent identification: ``prior`` with the
    quantities the log determines replaced (damping, Coulomb friction, stiffness and the
    hinge springs' rest positions, quill mass, armatures of joints 2 and 3, link-2 COM and
    inertia, link-1 inertia). Raises ValueError naming a violated condition (run
    :func:`make_consistent` first)."""
    cond = consistency(ident, prior)
    bad = [n for n, v in cond.items() if v < -1e-9]
    if bad:
        raise ValueError(f"to_params: inconsistent estimate ({', '.join(bad)}); use make_consistent first")
    v = dict(zip(ident.names, ident.estimate))
    ph = _physical(v, prior, _beta(ident))
    clip0 = lambda x: max(float(x), 0.0)
    ref = list(prior.spring_ref)
    for j in range(2):
        k = v[f"K{j + 1}"]
        if k > 1e-9:
            ref[j] = float(v[f"KQ{j + 1}"] / k)
    return prior.replace(
        quill_mass=float(ph["quill_mass"]),
        link2_com=min(max(float(ph["link2_com"]), 0.0), 1.0),
        link2_com_lateral=float(ph["link2_com_lateral"]),
        link2_inertia=float(max(ph["link2_inertia"], 1e-12)),
        link1_inertia=float(max(ph["link1_inertia"], 1e-12)),
        armature=(prior.armature[0], clip0(ph["arm2"]), clip0(ph["arm3"])),
        stiffness=tuple(clip0(ph[f"K{j + 1}"]) for j in range(3)),
        spring_ref=tuple(ref),
        damping=tuple(clip0(ph[f"D{j + 1}"]) for j in range(3)),
        frictionloss=tuple(clip0(ph[f"FC{j + 1}"]) for j in range(3)),
        name=name,
    )
