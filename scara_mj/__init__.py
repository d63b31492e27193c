"""scara_mj: a 3-DOF SCARA (hinge, hinge, slide) simulator on MuJoCo.

Layers, imports going one way (docs/design.md): :mod:`.model` (parameters, kinematics, the
closed form, MJCF) -> :mod:`.control` (controllers, laws, Riccati solvers, trajectories) ->
:mod:`.sim` (plants, the step-wise core, log, worlds, scenarios, runner) -> :mod:`.outputs`
(video, figures, reports) -> :mod:`.apps` (command line, demo, bench, sweeps).
"""

import os as _os

# Headless rendering needs the GL backend chosen before mujoco is first imported; keep a
# value the user set (see scara_mj.outputs.render.ensure_gl_backend).
_os.environ.setdefault("MUJOCO_GL", "egl")
if _os.environ["MUJOCO_GL"] in ("egl", "osmesa"):
    _os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"])

__version__ = "0.1.0"
