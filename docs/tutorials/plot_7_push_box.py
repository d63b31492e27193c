"""
A world of one's own: the tool pushes a box
===========================================

In every shipped world the arm passes through everything: its geoms do not collide. A world
makes some of its bodies touch the scene by declaring them, ``contacts = ("quill",)``, and
building its scene with ``World.scene_model``, which switches their contacts on; a
``SceneObject`` in that scene is a free body (a free joint and a mass) that the contacts move.

The world here is ``examples/push_box/push_box.py``, beside the repository's other examples:
one class, not registered anywhere, found by the scenario beside it
(``[world] type = "push_box:PushBoxWorld"``). The tool comes down 2.6 cm short of a 5 cm box and
travels 10 cm along the table, pushing the box 7.4 cm (its gripper's face square to the push all
the way), then steps back and lifts. Small settings: a 3 s run at 2 kHz (implicitfast) and three
rendered frames of 320 x 240.
"""

# %%
# The world's own part: what it declares, and the scene it builds.
import inspect
from pathlib import Path

from scara_mj import load_scenario, run
from scara_mj.sim.scenario import scenario_metrics, scenario_world

example = Path("../../examples/push_box").resolve()  # this site is built from the repository
sc = load_scenario(example / "push_box.toml")
world = scenario_world(sc)
cls = type(world)
print(f"contacts = {cls.contacts}, keeps_qpos_full = {cls.keeps_qpos_full}")
print(inspect.getsource(cls.scene))

# %%
# The run: the box ends where the gripper left it, face to face with it.
import numpy as np

log = run(sc)
m = scenario_metrics(sc, log)
box = log.qpos_full[:, 3:6]  # the arm's 3 coordinates, then the box's free joint
gap = world.half_size[1] + 0.014  # the box's and the gripper's half widths along the push, m
print(
    f"box moved {1e3 * m['box_moved_m']:.1f} mm, {1e3 * m['box_moved_along_push_m']:.1f} mm along the push; "
    f"it ends {1e3 * (box[-1, 1] - log.tool[:, 1].max()):.2f} mm ahead of the tool's furthest point "
    f"(half a box and half a gripper: {1e3 * gap:.1f} mm); it turned {np.degrees(log.meta['box_final_yaw']):.2f} deg"
)

# %%
# Three frames, filmed from beside the push (MuJoCo's offscreen renderer, headless), and the
# box's and the tool's positions along the push.
import matplotlib.pyplot as plt
import mujoco

from scara_mj.outputs.render import model_for_log, open_renderer

model, _ = model_for_log(log)  # the scene rebuilt from the log, as `scara-mj render` does
data = mujoco.MjData(model)
cam = mujoco.MjvCamera()
cam.lookat[:] = [world.box[0], world.box[1] + 0.035, 0.02]
cam.distance, cam.azimuth, cam.elevation = 0.32, 200.0, -30.0
renderer = open_renderer(model, 320, 240)
t_touch = log.t[np.flatnonzero(np.abs(box[:, 1] - box[0, 1]) > 1e-4)[0]]
times = (0.6, t_touch + 0.35, world.push_end_time())
fig, ax = plt.subplot_mosaic([["a", "b", "c"], ["p", "p", "p"]], figsize=(9, 6), height_ratios=(1, 1.1))
for key, t in zip("abc", times):
    k = int(np.searchsorted(log.t, t))
    data.qpos[:] = log.qpos_full[k]
    mujoco.mj_forward(model, data)
    renderer.update_scene(data, camera=cam)
    ax[key].imshow(renderer.render())
    ax[key].set_title(f"t = {log.t[k]:.2f} s", fontsize=9)
    ax[key].axis("off")
renderer.close()
ax["p"].plot(log.t, 1e3 * log.tool[:, 1], label="tool point y")
ax["p"].plot(log.t, 1e3 * box[:, 1], label="box centre y")
ax["p"].plot(log.t, 1e3 * (log.tool[:, 1] + gap), "k:", lw=1, label="tool + half box + half gripper")
ax["p"].set_xlabel("t [s]")
ax["p"].set_ylabel("y [mm]")
ax["p"].legend(loc="lower right", fontsize=8)
ax["p"].set_title("along the push: the box starts moving when the gripper reaches it", fontsize=9)
fig.tight_layout()
