"""
The industrial standard cycle
=============================

25 mm up, 305 mm across, 25 mm down and back, on the ``industrial`` preset (its masses,
inertias and limits are this project's estimates): timed as fast as the drives allow
(TOPP-RA) against the limit-scaled quintic on the same path, tracked by SDRE in MuJoCo, and
the ISO 9283 repeatability. Small settings: one payload (the rated 1 kg) and 5 cycles for
the repeatability instead of 30.
"""

# %%
from scara_mj.studies.cycle import standard_cycle

r = standard_cycle(None, payloads=(1.0,), cycles=5, seed=0, progress=print)
row = r["payloads"][0]
print(
    f"time-optimal {row['cycle_time_optimal_s']:.3f} s, quintic {row['cycle_time_quintic_s']:.3f} s "
    f"(x{row['quintic_over_optimal']:.2f}); {r['verdict']['text']}"
)
print(f"repeatability at B over 5 cycles: RP = {1e6 * r['repeatability']['B']['RP_m']:.2f} um")

# %%
# The time-optimal leg against its limits: speed and force per joint along the plan (the
# force from the inverse dynamics of the preset with its payload), each against the 80 % of
# its limit the plan may use (the other 20 % are left for feedback).
import matplotlib.pyplot as plt
import numpy as np

from scara_mj import preset
from scara_mj.control.time_optimal import DriveLimits
from scara_mj.model.regressor import inverse_dynamics_many
from scara_mj.studies.cycle import INDUSTRIAL_VELOCITY, cycle_legs

p = preset("industrial").with_payload(1.0)
legs = cycle_legs(p, DriveLimits(velocity=INDUSTRIAL_VELOCITY, margin=0.2))
leg = legs[0]
ts = np.linspace(0.0, leg.duration, 400)
q, qd, qdd = leg.sample_many(ts)
tau = inverse_dynamics_many(p, q, qd, qdd)
fig, ax = plt.subplots(2, 3, figsize=(10, 5.5), sharex=True)
speed_units, force_units = ("rad/s", "rad/s", "m/s"), ("N m", "N m", "N")
for j, name in enumerate(("theta1", "theta2", "d3")):
    ax[0, j].plot(ts, abs(qd[:, j]))
    ax[0, j].axhline(0.8 * INDUSTRIAL_VELOCITY[j], color="k", ls=":")
    ax[0, j].set_title(f"{name}: |speed| [{speed_units[j]}]")
    ax[1, j].plot(ts, abs(tau[:, j]), color="C1")
    ax[1, j].axhline(0.8 * p.force_limits[j], color="k", ls=":")
    ax[1, j].set_title(f"{name}: |force| [{force_units[j]}]")
    ax[1, j].set_xlabel("t [s]")
fig.suptitle(f"one leg, {leg.duration:.3f} s: |speed| and |force| against 80 % of each limit (dotted)")
fig.tight_layout()
print(
    "largest share of the usable limit, speed:",
    np.round(abs(qd).max(0) / (0.8 * np.asarray(INDUSTRIAL_VELOCITY)), 3),
    "force:",
    np.round(abs(tau).max(0) / (0.8 * np.asarray(p.force_limits)), 3),
)
