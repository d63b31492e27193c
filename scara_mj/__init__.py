"""scara_mj: a 3-DOF SCARA (hinge, hinge, slide) simulator on MuJoCo.

Layers, imports going one way (docs/design.md): :mod:`.model` (parameters, kinematics, the
closed form, MJCF) -> :mod:`.control` (controllers, laws, Riccati solvers, trajectories) ->
:mod:`.sim` (plants, the step-wise core, log, worlds, scenarios, runner) -> :mod:`.outputs`
(video, figures, reports) -> :mod:`.apps` (command line, demo, bench, sweeps).
"""

# Importing the package changes nothing in the host process (environment, matplotlib's
# backend, loggers): a render chooses its headless GL context itself
# (scara_mj.outputs.render.gl_backend), tests/test_structure.py checks it.

__version__ = "0.1.0"
