"""
Your own robot: importing a CAD export's URDF
=============================================

A URDF as a CAD exporter writes it (typed in below, not written by this package): a world
link, frames turned so that every joint axis is the local ``y`` axis, ``1.5708`` and
``3.1416`` for pi/2 and pi, centres of mass off the links' axes, inertia tensors in rotated
frames, a wrist about the quill, and ``<transmission>`` and ``<gazebo>`` tags.
:func:`scara_mj.model.import_robot` reads it into the package's parameters; Pinocchio on the
original file checks them; then the arm tracks a path in MuJoCo under the SDRE controller.
"""

# %%
import tempfile
from pathlib import Path

URDF = """<?xml version="1.0"?>
<robot name="cad_scara">
  <link name="world"/>
  <joint name="world_fixed" type="fixed">
    <parent link="world"/><child link="base_link"/>
    <origin xyz="0.1 -0.05 0" rpy="0 0 0"/>
  </joint>
  <link name="base_link">
    <inertial><origin xyz="0 0 0.15" rpy="0 0 0"/><mass value="6.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.02"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/><child link="upper_arm"/>
    <origin xyz="0 0 0.42" rpy="1.5708 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="60" velocity="3.0"/>
    <dynamics damping="0.4" friction="0.2"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0.13 0.02 0.012" rpy="0.3 0.1 -0.2"/><mass value="3.1"/>
      <inertia ixx="0.004" ixy="0.0004" ixz="-0.0002" iyy="0.03" iyz="0.0001" izz="0.031"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.3 0.01 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="30" velocity="4.0"/>
    <dynamics damping="0.2" friction="0.1"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0.1 -0.03 -0.018" rpy="0 0.2 0"/><mass value="1.8"/>
      <inertia ixx="0.002" ixy="-0.0003" ixz="0" iyy="0.012" iyz="0" izz="0.012"/></inertial>
  </link>
  <joint name="spline" type="prismatic">
    <parent link="forearm"/><child link="quill"/>
    <origin xyz="0.25 0.04 0" rpy="3.1416 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.15" effort="200" velocity="0.8"/>
    <dynamics damping="5.0" friction="2.0"/>
  </joint>
  <link name="quill">
    <inertial><origin xyz="0.002 0.1 0.001" rpy="1.5708 0 0"/><mass value="0.6"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.00003"/></inertial>
  </link>
  <joint name="wrist" type="revolute">
    <parent link="quill"/><child link="flange"/>
    <origin xyz="0 0.2 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.28" upper="6.28" effort="5" velocity="10"/>
  </joint>
  <link name="flange">
    <inertial><origin xyz="0.01 0.005 0" rpy="0 0 0"/><mass value="0.15"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.0001"/></inertial>
  </link>
  <transmission name="shoulder_tr"><type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
  </transmission>
  <gazebo><plugin name="control" filename="libgazebo_ros_control.so"/></gazebo>
</robot>
"""
folder = Path(tempfile.mkdtemp())
(folder / "cad_scara.urdf").write_text(URDF)

# %%
# Import (as ``scara-mj model --from cad_scara.urdf --out cad_scara.toml``): the notes say
# what the import decided, the ``[source]`` table how the package's joints map to the file's.
from scara_mj.model import import_robot
from scara_mj.model.params import params_toml

robot = import_robot(folder / "cad_scara.urdf")
for note in robot.notes:
    print("note:", note)
src = robot.source
print("joints", src["joints"], "sign", src["sign"], "offset", [round(x, 6) for x in src["offset"]])
p = robot.params
for f in ("link1_length", "link2_length", "link1_com", "link1_com_lateral", "link2_com_lateral", "quill_mass"):
    print(f"{f} = {getattr(p, f):.6g}")
(folder / "cad_scara.toml").write_text(params_toml(p, "imported", src))

# %%
# Checked against the original file, loaded by Pinocchio (the wrist locked by
# ``buildReducedModel``). As written, ``1.5708`` is pi/2 + 3.7e-6 rad: the file's robot is
# tilted by that much, and the model of vertical axes differs from it by about that
# relative amount. With the rounded angles snapped as the import took them, the two agree
# to rounding error.
try:
    from scara_mj.model.validate import compare_with_source

    for snapped in (False, True):
        errors = compare_with_source(robot, samples=50, snapped=snapped)
        label = "snapped angles" if snapped else "as written    "
        print(label, "  ".join(f"{k} {v:.1e}" for k, v in errors.items()))
except ImportError:  # Pinocchio is in the test extra (pin on PyPI)
    print("Pinocchio not installed: pip install pin")

# %%
# The imported robot runs like any preset: a path through via points, tracked in MuJoCo by
# the SDRE controller on the imported closed form.
import matplotlib.pyplot as plt
import numpy as np

from scara_mj import run, scenario_from_dict

mid = 0.5 * (p.lower + p.upper)
points = [mid, mid + [0.8, -0.6, 0.05], mid + [-0.4, 0.9, -0.04], mid]
sc = scenario_from_dict(
    {
        "params": p.to_dict(),
        "controller": {"name": "sdre"},
        "trajectory": {"type": "via", "points": [list(x) for x in points], "durations": [1.0, 1.2, 1.0]},
    },
    "cad_scara",
)
log = run(sc)
err = np.abs(log.q - log.q_ref).max(axis=0)
print(f"largest tracking error: {err[0]:.2e} rad, {err[1]:.2e} rad, {err[2]:.2e} m")
fig, ax = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
for j, name in enumerate(("theta1 [rad]", "theta2 [rad]", "d3 [m]")):
    ax[j].plot(log.t, log.q_ref[:, j], lw=2, alpha=0.5, label="reference")
    ax[j].plot(log.t, log.q[:, j], "--", lw=1, label="MuJoCo")
    ax[j].set_ylabel(name)
ax[0].legend(loc="upper right")
ax[-1].set_xlabel("t [s]")
fig.suptitle("An imported CAD robot tracking a via-point path")
fig.tight_layout()
