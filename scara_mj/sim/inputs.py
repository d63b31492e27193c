"""The input pipeline of a run: what happens to the state between the plant and the controller
(sensor noise) and to the force between the controller and the plant (delay, saturation).
Both engines use it: the Python step call by call, the compiled engine through its arrays."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["InputPipeline", "vector3"]


def vector3(name: str, value, *, nonneg: bool = False) -> np.ndarray:
    """``value`` as a (3,) float array of finite numbers (>= 0 with ``nonneg``), else a
    one-line ValueError naming ``name``."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: expected 3 numbers") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} = {value!r}: expected 3 finite numbers")
    if nonneg and np.any(v < 0):
        raise ValueError(f"{name} = {value!r}: must be >= 0")
    return v


class InputPipeline:
    """Noise, delay and saturation.

    :meth:`reset` seeds the generator; noise is drawn q first, then qd, step by step
    (:meth:`noise_row`) or for a block of steps in the same order (:meth:`noise_rows`).

    Parameters
    ----------
    limits : (3,)
        The plant's input limits (N m, N m, N; or volts for a motor plant).
    noise_std, velocity_noise_std : (3,)
        Standard deviations of the Gaussian noise on the measured q and qd.
    delay_steps : int
        The command of step k is applied at step k + delay_steps.
    """

    def __init__(self, limits, noise_std=(0.0, 0.0, 0.0), velocity_noise_std=(0.0, 0.0, 0.0), delay_steps: int = 0):
        if isinstance(delay_steps, bool) or delay_steps < 0 or int(delay_steps) != delay_steps:
            raise ValueError(f"delay_steps = {delay_steps!r}: must be an integer >= 0")
        self.limits = np.asarray(limits, float)
        self._lim = tuple(float(x) for x in self.limits)
        self.noise_std = vector3("noise_std", noise_std, nonneg=True)
        self.velocity_noise_std = vector3("velocity_noise_std", velocity_noise_std, nonneg=True)
        self.delay_steps = int(delay_steps)
        self.noisy = (bool(np.any(self.noise_std)), bool(np.any(self.velocity_noise_std)))
        self.any_noise = any(self.noisy)  # (asked before every single compiled step)
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Seed the noise generator and empty the delay line."""
        self.rng = np.random.default_rng(seed)
        self.delay_buf = np.zeros((self.delay_steps, 3))  # ring buffer of commands, oldest at head
        self.head = np.zeros(1, dtype=np.int64)

    # ---- sensors ------------------------------------------------------------------------------
    def noise_row(self):
        """(noise on q or None, noise on qd or None) for one step."""
        nq, nqd = self.noisy
        return (
            self.rng.normal(0.0, self.noise_std) if nq else None,
            self.rng.normal(0.0, self.velocity_noise_std) if nqd else None,
        )

    def noise_rows(self, m: int):
        """(m, 6) noise rows in the order :meth:`noise_row` draws them, or None (no noise)."""
        nq, nqd = self.noisy
        if not (nq or nqd):
            return None
        if nq and nqd:
            return self.rng.normal(0.0, np.concatenate([self.noise_std, self.velocity_noise_std]), size=(m, 6))
        z = np.zeros((m, 6))
        if nq:
            z[:, :3] = self.rng.normal(0.0, self.noise_std, size=(m, 3))
        else:
            z[:, 3:] = self.rng.normal(0.0, self.velocity_noise_std, size=(m, 3))
        return z

    @staticmethod
    def split_row(row, noisy) -> tuple:
        """A (6,) row of :meth:`noise_rows` as :meth:`noise_row` returns it."""
        if row is None:
            return None, None
        return (row[:3].copy() if noisy[0] else None, row[3:].copy() if noisy[1] else None)

    # ---- actuators ----------------------------------------------------------------------------
    def delayed(self, tau_cmd: np.ndarray) -> np.ndarray:
        """The command to apply now: ``tau_cmd`` itself, or the one of ``delay_steps`` ago."""
        if not self.delay_steps:
            return tau_cmd
        h = int(self.head[0])
        applied = self.delay_buf[h].copy()
        self.delay_buf[h] = tau_cmd
        self.head[0] = (h + 1) % self.delay_steps
        return applied

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """``u`` clipped at the limits (on plain floats: three entries are cheaper than
        numpy's small-array operations)."""
        L0, L1, L2 = self._lim
        c0, c1, c2 = u.tolist()
        return np.array([min(max(c0, -L0), L0), min(max(c1, -L1), L1), min(max(c2, -L2), L2)])

    def exceeds(self, u: np.ndarray) -> bool:
        """Whether the command ``u`` asks for more than a limit."""
        L0, L1, L2 = self._lim
        a0, a1, a2 = u.tolist()
        return abs(a0) > L0 or abs(a1) > L1 or abs(a2) > L2


def finite_sum(x: np.ndarray) -> bool:
    """NaN or an infinity anywhere makes the sum non-finite (cheaper than isfinite().all())."""
    return math.isfinite(float(x.sum()))
