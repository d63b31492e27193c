"""What the bench's parts share: per-call timings and their summary."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

__all__ = ["per_call_us", "summary"]


def per_call_us(f: Callable[[int], object], n: int, repeat: int = 1) -> np.ndarray:
    """Each call of ``f`` timed on its own.

    Parameters
    ----------
    f : callable
        Called as ``f(i)``, ``i`` cycling over ``0 .. n - 1``.
    n : int
        Calls a round.
    repeat : int
        Rounds.

    Returns
    -------
    ndarray, shape (n * repeat,)
        The calls' times in microseconds (``time.perf_counter`` around each), in call order.
    """
    out = np.empty(n * repeat)
    pc = time.perf_counter
    for i in range(n * repeat):
        t0 = pc()
        f(i % n)
        out[i] = pc() - t0
    return out * 1e6


def summary(us: np.ndarray) -> dict:
    """The median, 99th percentile and count of per-call times.

    Parameters
    ----------
    us : ndarray
        Times in microseconds (:func:`per_call_us`).

    Returns
    -------
    dict
        ``median_us``, ``p99_us`` (floats) and ``n`` (int).
    """
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99)), "n": int(len(us))}
