"""Reproduce the coefficients of the shipped ``excitation`` scenario (prints them as TOML).

1. The hinges (and a first quill): ``optimize_excitation(preset("paper"), seed=0)`` on the
   condition number of the column-scaled regressor (5 harmonics, 10 s period).
2. The quill again at 4 times the base frequency (``multiples = (1, 1, 4)``), starting from
   step 1's quill coefficients scaled to the same amplitudes, its velocity and acceleration
   bounds raised to 0.6 m/s and 6 m/s^2, the cost adding the largest Cramer-Rao relative
   standard deviation of a 2-period run under force noise of 0.2 % of the limits (the
   condition number alone is blind to amplitude).

The shipped file rounds every coefficient to 4 decimals. Takes about 3.5 minutes here (two
Powell searches).
"""

from __future__ import annotations

import time

import numpy as np

from scara_mj.control.excitation import FourierExcitation, excitation_condition, optimize_excitation, relative_std_bound
from scara_mj.model.params import preset


def main() -> None:
    p = preset("paper")
    t0 = time.perf_counter()
    first, c1 = optimize_excitation(p, seed=0)
    print(f"# step 1: condition {c1:.3f} ({time.perf_counter() - t0:.0f} s)")
    # Step 1's coefficients as they were shipped (4 decimals): step 2 starts from those, and
    # Powell's search is sensitive to its start (from the unrounded ones it ends at condition
    # 10.5 with a Cramer-Rao bound of 8.7 % on K3, against 5.6 and 4.8 % from the rounded).
    start = FourierExcitation(
        first.q0, np.round(first.a, 4), np.round(first.b, 4), first.period, 1, multiples=(1, 1, 4)
    )
    start.a[2] *= 4  # a / (k w): the same amplitudes at 4 w
    start.b[2] *= 16
    noise = 0.002 * np.asarray(p.force_limits)
    t0 = time.perf_counter()
    tr, c2 = optimize_excitation(
        p,
        start=start,
        free=(2,),
        multiples=(1, 1, 4),
        v_max=(1.5, 1.5, 0.6),
        a_max=(4.0, 4.0, 6.0),
        force_noise=noise,
        cycles=2,
        max_iter=3000,
    )
    run = FourierExcitation(tr.q0, tr.a, tr.b, tr.period, 2, multiples=(1, 1, 4))
    bound = relative_std_bound(p, run, noise)
    print(
        f"# step 2: condition {c2:.3f} ({time.perf_counter() - t0:.0f} s); Cramer-Rao relative std: "
        + ", ".join(f"{k} {v:.2%}" for k, v in bound.items())
    )
    rows = lambda m: "[" + ", ".join("[" + ", ".join(f"{x:.4f}" for x in r) + "]" for r in m) + "]"
    print(
        f"q0 = {[float(x) for x in tr.q0]}\nperiod = {tr.period}\ncycles = 2\na = {rows(tr.a)}\nb = {rows(tr.b)}\n"
        f"multiples = [1, 1, 4]"
    )
    printed = FourierExcitation(tr.q0, np.round(tr.a, 4), np.round(tr.b, 4), tr.period, multiples=(1, 1, 4))
    print(f"# condition with the coefficients as printed: {excitation_condition(p, printed):.3f}")


if __name__ == "__main__":
    main()
