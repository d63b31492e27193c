"""Plants: what the simulation core drives, behind one protocol (:class:`Plant`).

- :class:`MujocoPlant`: the arm (and any scene: boxes, pads) in MuJoCo, joint forces in.
- :class:`AnalyticPlant`: the closed-form model integrated by ``solve_ivp`` (DOP853).
- :class:`MotorPlant`: the MuJoCo arm driven by three DC motors, voltages in.

:func:`make_plant` is the one place that turns a plant name into a plant. The base class
and each plant are a module of this package (:mod:`.base`, :mod:`.mujoco`, :mod:`.analytic`,
:mod:`.motors`).
"""

from __future__ import annotations

from ...model.drives import Drives
from ...model.params import ScaraParams
from ..choices import PLANTS
from ..rates import DEFAULT_PHYSICS_RATE
from .analytic import AnalyticPlant
from .base import PLANT_REQUIRED, MujocoHandles, Plant, as_plant
from .motors import MotorPlant
from .mujoco import MujocoPlant

__all__ = [
    "Plant",
    "MujocoHandles",
    "as_plant",
    "PLANT_REQUIRED",
    "MujocoPlant",
    "AnalyticPlant",
    "MotorPlant",
    "PLANTS",
    "make_plant",
]


def make_plant(
    kind: str,
    params: ScaraParams,
    *,
    physics_rate: float = DEFAULT_PHYSICS_RATE,
    integrator: str = "RK4",
    model=None,
    drives: Drives | None = None,
):
    """The plant ``kind`` ("mujoco" or "analytic": a scenario's ``[sim] physics``) for
    ``params``; with ``drives``, the MuJoCo arm driven by those DC motors (``params`` should
    then carry them: :func:`scara_mj.model.drives.with_drives`). ``model``: a prebuilt MuJoCo
    scene."""
    if kind not in PLANTS:
        raise ValueError(f"physics = {kind!r}: choose one of {', '.join(PLANTS)}")
    if kind == "analytic":
        if drives is not None or model is not None:
            raise ValueError("physics = 'analytic': no DC motors and no MuJoCo scene (use physics = 'mujoco')")
        return AnalyticPlant(params)
    if drives is not None:
        return MotorPlant(params, drives, physics_rate=physics_rate, integrator=integrator, model=model)
    return MujocoPlant(params, physics_rate=physics_rate, integrator=integrator, model=model)
