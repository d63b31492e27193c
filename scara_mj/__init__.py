"""scara_mj: a 3-DOF SCARA (hinge, hinge, slide) simulator on MuJoCo.

Layers (data flows one way): :mod:`.params` -> :mod:`.mjcf`, :mod:`.kinematics`,
:mod:`.dynamics` -> :mod:`.controllers` + :mod:`.trajectory` -> :mod:`.sim` ->
log -> :mod:`.plots`, :mod:`.render`, metrics.
"""

import os as _os

# Headless rendering needs the GL backend chosen before mujoco is first imported; keep a
# value the user set (see scara_mj.render.ensure_gl_backend).
_os.environ.setdefault("MUJOCO_GL", "egl")
if _os.environ["MUJOCO_GL"] in ("egl", "osmesa"):
    _os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"])

__version__ = "0.1.0"
