"""
Identifying a robot from its log, and validating the result
===========================================================

A robot unlike any preset (heavier links, another centre of mass, damping) is excited by the
shipped ``excitation`` trajectory; its log, with emulated sensors (18-bit encoders, 0.2 %
force noise), gives the base parameters by least squares and a physically consistent
parameter file. The identified model then predicts the forces of another motion it has not
seen. Small settings: one excitation period (10 s) instead of two.
"""

# %%
import tempfile
from pathlib import Path

from scara_mj import load_scenario, preset, run, scenario_path

truth = preset("paper").replace(
    link1_mass=0.4, link2_mass=0.3, link2_com=0.45, quill_mass=0.2, damping=(0.01, 0.01, 0.3), name="my_robot"
)
exc = load_scenario(scenario_path("excitation"))
exc = exc.with_params(truth)
folder = Path(tempfile.mkdtemp())
log = run(exc, duration=10.0)
log.save_npz(folder / "excitation.npz")
val = run(load_scenario(scenario_path("validation_path")).with_params(truth))
val.save_npz(folder / "validation.npz")
print(f"excitation {len(log.t)} rows, validation {len(val.t)} rows")

# %%
# Identify (as ``scara-mj identify LOG --out PARAMS.toml --check LOG2 --emulate-sensors``).
from scara_mj.outputs.report import format_identification
from scara_mj.studies.identification import identify_log

r = identify_log(
    folder / "excitation.npz",
    folder / "identified.toml",
    check=folder / "validation.npz",
    emulate={"encoder_bits": 18, "force_noise": 0.002, "seed": 0},
)
print(format_identification(r))

# %%
# The identified parameter file against the truth, and the forces it predicts.
from scara_mj import load_params

ident = load_params(folder / "identified.toml")
for f in ("quill_mass", "damping"):
    print(f"{f}: identified {getattr(ident, f)}, truth {getattr(truth, f)}")

import matplotlib.pyplot as plt

from scara_mj.studies.identification import check_prediction

c = check_prediction(ident, val.t, val.q, val.tau)
fig, ax = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
for j in range(3):
    ax[j].plot(c["t"], c["measured"][:, j], lw=1, label="logged")
    ax[j].plot(c["t"], c["predicted"][:, j], "--", lw=1, label="identified model")
    ax[j].set_ylabel(("tau1 [N m]", "tau2 [N m]", "f3 [N]")[j])
ax[0].legend()
ax[2].set_xlabel("t [s]")
fig.tight_layout()
