"""
A pick-and-place video, rendered headless
=========================================

Three boxes picked and placed under SDRE, the weld grasp switched at the plan's events,
filmed by MuJoCo's offscreen renderer through EGL (no display, no GPU: Mesa's llvmpipe).
Small settings to stay under a minute: the fast physics (implicitfast at 2 kHz, MuJoCo
sleeping), a 320 x 240 video at 10 frames per second.
"""

# %%
# The run, and what each box did.
from scara_mj import load_scenario, run, scenario_path
from scara_mj.outputs.report import format_objects

sc = load_scenario(scenario_path("pick_and_place_fast"))
log = run(sc)
print(format_objects(log.meta["objects"]))

# %%
# The video: an MP4 and a GIF of the log (any log can be filmed again later:
# ``scara-mj render log.npz --out video.mp4``). The GIF is shown below.
import tempfile
from pathlib import Path

from scara_mj import VideoOptions, render_log
from scara_mj.outputs.render import describe_written

media = Path(tempfile.gettempdir()) / "scara_mj_docs_media"  # where this site picks GIFs up
media.mkdir(exist_ok=True)
info = render_log(
    log,
    Path(tempfile.mkdtemp()) / "pick_and_place.mp4",
    gif=media / "pick_and_place.gif",
    options=VideoOptions(width=320, height=240, fps=10.0, gif_stride=1, gif_scale=1),
)
print("\n".join(describe_written(info)), f"({info['profile']} profile, {info['gl_renderer']})")

# %%
# The tool's path in the workspace, as the paper's Fig. 4 draws it.
import matplotlib.pyplot as plt
import numpy as np

fig, ax = plt.subplots(figsize=(5, 5))
ax.plot(log.tool[:, 0], log.tool[:, 1], lw=1)
for o in log.meta["objects"]:
    ax.plot(*o["pick"], "s", mfc="none", ms=10)
    ax.plot(*o["target"], "o", mfc="none", ms=12)
ax.set_aspect("equal")
ax.set_xlabel("x [m]")
ax.set_ylabel("y [m]")
ax.set_title(
    f"tool path; worst placement error {1e3 * max(o['placement_error_m'] for o in log.meta['objects']):.3f} mm"
)
print(np.round(log.tool[-1], 4))
