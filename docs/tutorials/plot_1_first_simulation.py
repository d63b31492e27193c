"""
A first simulation and its plots
================================

The paper's pi/6 path (its Table 2): each hinge from 0 to pi/6 in 2 s on a quintic, under
SDRE, in MuJoCo (RK4 at 2 kHz, control at 1 kHz). We run the shipped scenario, read the log,
and plot the tracking.
"""

# %%
# Run a shipped scenario. ``run`` returns the log (one row per control step);
# ``scenario_metrics`` the fields of metrics.json, the paper's verdict among them.
from scara_mj import load_scenario, run, scenario_path
from scara_mj.sim.scenario import scenario_metrics

sc = load_scenario(scenario_path("paper_path"))
log = run(sc)
m = scenario_metrics(sc, log)
print(f"{len(log.t)} steps, engine {log.meta['engine']}, {log.meta['real_time_factor']:.0f}x real time")
print(m["verdict"]["text"])

# %%
# The tracking error of the hinges stays below the paper's 1e-3 rad by orders of magnitude
# (the feedforward does most of the work; the SDRE gain corrects what remains).
import matplotlib.pyplot as plt

fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
ax[0].plot(log.t, log.q_ref[:, :2], "k--", lw=1)
ax[0].plot(log.t, log.q[:, :2])
ax[0].set_ylabel("theta1, theta2 [rad]")
ax[1].semilogy(log.t, abs(log.q[:, :2] - log.q_ref[:, :2]) + 1e-16)
ax[1].set_ylabel("|error| [rad]")
ax[1].set_xlabel("t [s]")
fig.tight_layout()

# %%
# The same run under the other built-in controllers, one table (as ``scara-mj compare``).
from scara_mj.outputs.report import format_comparison
from scara_mj.sim.scenario import compare_controllers

print(format_comparison(compare_controllers([sc], ["sdre", "lqr", "computed_torque", "pd"])))
