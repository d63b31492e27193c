"""The time axis of a sampled record (a run's log, a robot's measured trajectory): the one
check every reader of one makes (the viewer, the renderer, identification), so that they
accept and refuse the same files."""

from __future__ import annotations

import numpy as np

__all__ = ["TIME_AXIS_RTOL", "check_time_axis"]

#: How far each step of an evenly sampled time axis may differ from their mean, relative: a
#: log written with 12 significant digits (log.csv) keeps its steps within 1e-8 of each other.
TIME_AXIS_RTOL = 1e-6


def check_time_axis(t, where: str = "log") -> float | None:
    """Check the time axis of a record and return its sample period.

    Parameters
    ----------
    t : array_like, shape (n,)
        The time of each row, s: finite, strictly increasing, at a constant rate (every step
        within :data:`TIME_AXIS_RTOL` of their median).
    where : str
        How the message names the record (e.g. ``"log 'runs/p/log.npz'"``).

    Returns
    -------
    float or None
        The mean step, s; None for fewer than two rows (no step to measure).

    Raises
    ------
    ValueError
        One line naming ``where``, the array ``t`` and the first row that breaks the rule.
    """
    t = np.asarray(t)
    if t.ndim != 1:
        raise ValueError(f"{where}: array 't' has shape {t.shape}; expected (n,), one time per row (s)")
    if t.dtype.kind not in "iuf":
        raise ValueError(f"{where}: array 't' holds {t.dtype} values; expected numbers (s)")
    t = t.astype(float)
    bad = ~np.isfinite(t)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(
            f"{where}: t[{k}] = {t[k]}: the time axis must be finite ({int(bad.sum())} of {len(t)} rows are not)"
        )
    if len(t) < 2:
        return None
    dt = np.diff(t)
    if not np.all(dt > 0):
        k = int(np.argmax(~(dt > 0)))
        raise ValueError(
            f"{where}: t[{k + 1}] = {t[k + 1]:.9g} s is not after t[{k}] = {t[k]:.9g} s: "
            "the time axis must increase strictly"
        )
    step = float(np.median(dt))  # the rate most rows keep: the row that leaves it is named
    off = np.abs(dt - step) > TIME_AXIS_RTOL * step
    if off.any():
        k = int(np.argmax(off))
        raise ValueError(
            f"{where}: t is not evenly sampled: the step from row {k} to {k + 1} is {dt[k]:.9g} s, the median "
            f"step {step:.9g} s; the sample times must increase at a constant rate (within {TIME_AXIS_RTOL:g} "
            "relative: resample the log first)"
        )
    return float(dt.mean())
