import os

# Rendering tests need EGL chosen before mujoco is imported anywhere in the session.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
