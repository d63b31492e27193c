"""A trajectory type of one's own: the tool on a horizontal circle, ``[trajectory] type =
"circle"`` (registered through the entry point group ``scara_mj.trajectory_types``)."""

from __future__ import annotations

import math

import numpy as np

from scara_mj.control.trajectory import PlanError, Segment, Trajectory
from scara_mj.control.trajectory_types import TrajectoryType
from scara_mj.model.kinematics import inverse_kinematics, joint_rates, tool_position
from scara_mj.schema import Field


class CircleSegment(Segment):
    """The tool once around a horizontal circle (centre, radius) at the height of the start,
    from the start angle, with a quintic time law on the angle (at rest at both ends)."""

    def __init__(self, params, q_start, centre, radius, duration, label="circle"):
        self.params, self.label, self.duration = params, label, float(duration)
        self.centre, self.radius = np.asarray(centre, float), float(radius)
        p0 = tool_position(params, q_start)
        self.z = float(p0[2])
        self.phi0 = math.atan2(p0[1] - self.centre[1], p0[0] - self.centre[0])
        self.elbow = "up" if q_start[1] >= 0 else "down"
        for phi in np.linspace(0.0, 2 * math.pi, 73):  # reach checked now, not at run time
            inverse_kinematics(params, self._point(phi), elbow=self.elbow)

    def _point(self, phi):
        a = self.phi0 + phi
        return np.array(
            [self.centre[0] + self.radius * math.cos(a), self.centre[1] + self.radius * math.sin(a), self.z]
        )

    def sample(self, tau):
        s = min(max(tau / self.duration, 0.0), 1.0)
        th = 2 * math.pi * (10 * s**3 - 15 * s**4 + 6 * s**5)
        thd = 2 * math.pi * (30 * s**2 - 60 * s**3 + 30 * s**4) / self.duration
        thdd = 2 * math.pi * (60 * s - 180 * s**2 + 120 * s**3) / self.duration**2
        a = self.phi0 + th
        r = self.radius
        p = self._point(th)
        dp = np.array([-r * math.sin(a), r * math.cos(a), 0.0])
        ddp = np.array([-r * math.cos(a), -r * math.sin(a), 0.0])
        q = inverse_kinematics(self.params, p, elbow=self.elbow)
        qd, qdd = joint_rates(self.params, q, dp * thd, dp * thdd + ddp * thd**2)
        return q, qd, qdd


def _build(params, tr):
    q0 = np.asarray(tr["q0"], float)
    p0 = tool_position(params, q0)
    centre = np.asarray(tr["centre"], float)
    radius = float(np.hypot(*(p0[:2] - centre)))
    if radius < 1e-3:
        raise PlanError(f"centre = {tr['centre']}: the start's tool point lies on it (radius {radius:.2g} m)")
    try:
        seg = CircleSegment(params, q0, centre, radius, tr["duration"])
    except ValueError as e:
        raise PlanError(f"circle: {e}") from None
    return Trajectory([seg]), q0


CIRCLE = TrajectoryType(
    "circle",
    {
        "q0": Field("vec3", required=True, unit="rad, rad, m", doc="start: its tool point is on the circle"),
        "centre": Field("xy", required=True, unit="m", doc="the circle's centre (x, y)"),
        "duration": Field("pos", required=True, unit="s", doc="once around"),
    },
    _build,
    doc="the tool once around a horizontal circle",
)

__all__ = ["CIRCLE", "CircleSegment"]
