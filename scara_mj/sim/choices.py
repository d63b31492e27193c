"""What a run may choose, named once below the simulation core so that a scenario's data
(:mod:`scara_mj.sim.scenario.data`) can name the choices without importing the core: the
loop engines, the plant kinds, and the rule every seed follows."""

from __future__ import annotations

import numpy as np

__all__ = ["ENGINES", "PLANTS", "check_seed"]

#: The loop engines of :class:`~scara_mj.sim.core.Simulation` (``[sim] engine``).
ENGINES = ("auto", "python", "compiled")
#: The plant kinds :func:`~scara_mj.sim.plants.make_plant` builds (``[sim] plant``).
PLANTS = ("mujoco", "analytic")


def check_seed(seed, name: str = "seed") -> int:
    """A seed: an integer >= 0 (Python or numpy integer; not a bool), returned as int."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name} = {seed!r}: must be an integer >= 0")
    return int(seed)
