"""The bare arm: the default world, the arm alone along the scenario's ``[trajectory]`` (a
table of any registered trajectory type, :mod:`scara_mj.control.trajectory_types`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ...control.trajectory_types import build_trajectory, trajectory_type
from ...model.params import ScaraParams
from .base import World, register_world

__all__ = ["BareArm"]


class BareArm(World):
    """The arm alone along the scenario's ``[trajectory]`` (any registered type)."""

    name = "bare_arm"
    uses_trajectory = True
    needs_scene = False
    doc = "the arm alone, along the scenario's [trajectory] (any registered trajectory type)"

    def __init__(self, params: ScaraParams, trajectory: Mapping[str, Any]):
        self.params, self.trajectory = params, dict(trajectory)
        self._plan = None

    @classmethod
    def from_scenario(cls, sc) -> BareArm:
        """The arm along the scenario's ``[trajectory]``."""
        return cls(sc.params, sc.trajectory)

    @classmethod
    def from_meta(cls, meta, params) -> BareArm:
        """The bare arm (its scene is the arm alone)."""
        return cls(params, {"type": "hold", "target": [0.0, 0.0, 0.0], "duration": 0.0})

    def with_params(self, params):
        """The same trajectory table on other parameters."""
        return BareArm(params, self.trajectory)

    def _planned(self):
        if self._plan is None:
            try:
                self._plan = build_trajectory(self.params, self.trajectory)
            except ValueError as e:  # PlanError, or a point refused: name the table
                raise ValueError(f"[trajectory] {' '.join(str(e).split())}") from None
        return self._plan

    @property
    def q0(self):
        return self._planned()[1]

    def plan(self):
        """The trajectory of the ``[trajectory]`` table (planned once)."""
        return self._planned()[0]

    def verdict(self, metrics):
        """The trajectory type's own check (the paper's rules for hold and quintic), or None."""
        check = trajectory_type(self.trajectory["type"]).verdict
        return check(metrics) if check is not None else None

    def describe(self):
        """The trajectory type."""
        return f"{self.trajectory['type']} trajectory"


register_world(BareArm)
