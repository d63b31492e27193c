"""Kinematics of the RRP SCARA from the DH table (paper Table 1, eq. 1).

DH rows (a, alpha, d, theta): (L1, 0, 0, theta1), (L2, 0, 0, theta2), (0, pi, d3, 0),
with the base offset d1 (``base_height``). The tool point is the quill tip:

    x = L1 cos t1 + L2 cos(t1 + t2),  y = L1 sin t1 + L2 sin(t1 + t2),  z = d1 - d3,

and the tool frame is Rz(t1 + t2) Rx(pi): its z axis points down. (Eq. 1 prints the
rotation block as [[c12, -s12, 0], [s12, c12, 0], [0, 0, -1]], whose determinant is -1, so
it is not a rotation; the code uses Rz Rx(pi). See docs/errata.md.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import ScaraParams

__all__ = [
    "joint_rates",
    "ArmLayout",
    "layout",
    "forward_kinematics",
    "tool_position",
    "tool_positions",
    "tool_yaw",
    "inverse_kinematics",
    "jacobian",
    "Workspace",
    "workspace",
    "OutOfReachError",
    "com_positions",
]

# Vertical gap between the link-1 and link-2 planes (visual, and it sets the COM heights).
LINK_GAP = 0.03


class OutOfReachError(ValueError):
    """A Cartesian target the arm cannot reach (radius, joint range or stroke)."""


@dataclass(frozen=True)
class ArmLayout:
    """Heights of the arm's frames, m, above the table (z = 0). Shared by the MJCF
    generator and the potential energy so that both place the bodies identically."""

    link1_z: float  # link 1 plane (its COM height)
    link2_z: float  # link 2 plane
    tool_z0: float  # tool point at d3 = 0  (= d1)
    quill_com_offset: float  # quill COM above the tool point


def layout(p: ScaraParams) -> ArmLayout:
    """The heights of the arm's parts (links, tool at d3 = 0, the quill's COM offset) for ``p``."""
    arm_z = p.base_height + p.quill_length  # link 2 sits at the top of the retracted quill
    return ArmLayout(
        link1_z=arm_z + LINK_GAP, link2_z=arm_z, tool_z0=p.base_height, quill_com_offset=0.5 * p.quill_length
    )


def forward_kinematics(p: ScaraParams, q) -> np.ndarray:
    """Tool pose ``T_0^tool``, shape (4, 4), for ``q = (theta1, theta2, d3)``."""
    t1, t2, d3 = (float(v) for v in q)
    c1, s1 = math.cos(t1), math.sin(t1)
    c12, s12 = math.cos(t1 + t2), math.sin(t1 + t2)
    return np.array(
        [
            [c12, s12, 0.0, p.link1_length * c1 + p.link2_length * c12],
            [s12, -c12, 0.0, p.link1_length * s1 + p.link2_length * s12],
            [0.0, 0.0, -1.0, p.base_height - d3],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def tool_position(p: ScaraParams, q) -> np.ndarray:
    """Tool point (x, y, z), shape (3,), m."""
    return forward_kinematics(p, q)[:3, 3]


def tool_positions(p: ScaraParams, q) -> np.ndarray:
    """Tool points (n, 3) of n joint positions ``q`` (n, 3), m: the translation of
    :func:`forward_kinematics`, vectorised (numpy's cos and sin: within an ulp or two of it)."""
    q = np.asarray(q, float)
    t1, t12 = q[:, 0], q[:, 0] + q[:, 1]
    return np.stack(
        [
            p.link1_length * np.cos(t1) + p.link2_length * np.cos(t12),
            p.link1_length * np.sin(t1) + p.link2_length * np.sin(t12),
            p.base_height - q[:, 2],
        ],
        axis=1,
    )


def tool_yaw(q) -> float:
    """Tool yaw about the vertical, theta1 + theta2, rad, wrapped to (-pi, pi]."""
    return float(math.remainder(q[0] + q[1], 2 * math.pi))


def com_positions(p: ScaraParams, q) -> np.ndarray:
    """World positions of the COMs of link 1, link 2, quill and payload, shape (4, 3)."""
    t1, t2, d3 = (float(v) for v in q)
    lay = layout(p)
    c1, s1 = math.cos(t1), math.sin(t1)
    c12, s12 = math.cos(t1 + t2), math.sin(t1 + t2)
    L1, L2 = p.link1_length, p.link2_length
    tip_x, tip_y = L1 * c1 + L2 * c12, L1 * s1 + L2 * s12
    # a COM at (x, y) in a link's frame (x along the link): the lateral part rotated by 90 deg
    y1, y2, x3, y3 = p.link1_com_lateral, p.link2_com_lateral, p.quill_com_x, p.quill_com_y
    return np.array(
        [
            [p.link1_com * L1 * c1 - y1 * s1, p.link1_com * L1 * s1 + y1 * c1, lay.link1_z],
            [L1 * c1 + p.link2_com * L2 * c12 - y2 * s12, L1 * s1 + p.link2_com * L2 * s12 + y2 * c12, lay.link2_z],
            [tip_x + x3 * c12 - y3 * s12, tip_y + x3 * s12 + y3 * c12, lay.tool_z0 - d3 + lay.quill_com_offset],
            [tip_x, tip_y, lay.tool_z0 - d3],
        ]
    )


def jacobian(p: ScaraParams, q) -> np.ndarray:
    """Geometric Jacobian of the tool point, shape (6, 3): rows (vx, vy, vz, wx, wy, wz)."""
    t1, t2, _ = (float(v) for v in q)
    L1, L2 = p.link1_length, p.link2_length
    s1, c1 = math.sin(t1), math.cos(t1)
    s12, c12 = math.sin(t1 + t2), math.cos(t1 + t2)
    return np.array(
        [
            [-L1 * s1 - L2 * s12, -L2 * s12, 0.0],
            [L1 * c1 + L2 * c12, L2 * c12, 0.0],
            [0.0, 0.0, -1.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
        ]
    )


def joint_rates(p: ScaraParams, q, v, a) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocity and acceleration that give the tool point velocity ``v`` and
    acceleration ``a`` (each (3,), m/s and m/s^2) at ``q``: qd = J^-1 v and
    qdd = J^-1 (a - Jdot qd), Jdot qd in closed form for this arm (the hinges' centripetal
    terms). Raises numpy's LinAlgError at the elbow singularity (theta2 = 0 or pi)."""
    J = jacobian(p, q)[:3]
    qd = np.linalg.solve(J, np.asarray(v, float))
    t1, t2 = float(q[0]), float(q[1])
    L1, L2 = p.link1_length, p.link2_length
    w1, w12 = qd[0], qd[0] + qd[1]
    jdot_qd = np.array(
        [
            -L1 * math.cos(t1) * w1 * w1 - L2 * math.cos(t1 + t2) * w12 * w12,
            -L1 * math.sin(t1) * w1 * w1 - L2 * math.sin(t1 + t2) * w12 * w12,
            0.0,
        ]
    )
    return qd, np.linalg.solve(J, np.asarray(a, float) - jdot_qd)


@dataclass(frozen=True)
class Workspace:
    """Reachable set of the tool point: an annulus in (x, y) times a z interval.

    ``r_min`` accounts for the theta2 range (the elbow cannot fold past it); the theta1
    range further cuts the annulus into a sector, which ``inverse_kinematics`` checks.
    """

    r_min: float
    r_max: float
    z_min: float
    z_max: float

    def describe(self) -> str:
        """The reachable annulus and heights in one line."""
        return (
            f"reachable radius [{self.r_min:.4f}, {self.r_max:.4f}] m, "
            f"z in [{self.z_min:.4f}, {self.z_max:.4f}] m (stroke)"
        )


def workspace(p: ScaraParams) -> Workspace:
    """The tool's reachable radii and heights for ``p``."""
    L1, L2 = p.link1_length, p.link2_length
    lo, hi = p.theta2_range
    # r(t2) = sqrt(L1^2 + L2^2 + 2 L1 L2 cos t2) is largest at |t2| smallest, smallest at |t2| largest.
    t2_far = max(abs(lo), abs(hi))
    t2_near = 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))
    r = lambda t: math.sqrt(max(L1 * L1 + L2 * L2 + 2 * L1 * L2 * math.cos(t), 0.0))
    return Workspace(
        r_min=r(t2_far), r_max=r(t2_near), z_min=p.base_height - p.d3_range[1], z_max=p.base_height - p.d3_range[0]
    )


def inverse_kinematics(
    p: ScaraParams, position, *, elbow: str | None = "up", q_near=None, tol: float = 1e-9
) -> np.ndarray:
    """Joint coordinates that put the tool point at ``position = (x, y, z)``.

    Parameters
    ----------
    position : (3,) array_like
        Target tool point, m.
    elbow : {"up", "down", None}
        "up": theta2 >= 0 (elbow to the left, counter-clockwise); "down": theta2 <= 0.
        None: the branch nearest ``q_near`` (required then).
    q_near : (3,) array_like, optional
        With ``elbow=None``, the branch whose (theta1, theta2) is closest to it is chosen
        (angles compared modulo 2 pi).

    Returns
    -------
    q : (3,) ndarray
        (theta1, theta2, d3), within the joint ranges.

    Raises
    ------
    OutOfReachError
        Target outside the annulus, the stroke or the joint ranges (message gives the
        target, the reachable radii and the stroke).
    """
    x, y, z = (float(v) for v in position)
    if not all(map(math.isfinite, (x, y, z))):
        raise OutOfReachError(f"target {position!r} is not finite")
    ws = workspace(p)
    L1, L2 = p.link1_length, p.link2_length
    r2 = x * x + y * y
    r = math.sqrt(r2)
    where = f"target ({x:.4f}, {y:.4f}, {z:.4f}) m, radius {r:.4f} m; {ws.describe()}"
    if r > ws.r_max + tol or r < ws.r_min - tol:
        raise OutOfReachError(f"out of reach: {where}")
    d3 = p.base_height - z
    if not p.d3_range[0] - tol <= d3 <= p.d3_range[1] + tol:
        raise OutOfReachError(
            f"out of stroke: d3 = {d3:.4f} m not in [{p.d3_range[0]:.4f}, {p.d3_range[1]:.4f}]; {where}"
        )
    d3 = min(max(d3, p.d3_range[0]), p.d3_range[1])
    c2 = (r2 - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    c2 = min(1.0, max(-1.0, c2))
    t2_abs = math.acos(c2)

    def branch(sign: float) -> np.ndarray:
        t2 = sign * t2_abs
        t1 = math.atan2(y, x) - math.atan2(L2 * math.sin(t2), L1 + L2 * math.cos(t2))
        return np.array([math.remainder(t1, 2 * math.pi), t2, d3])

    def in_range(q: np.ndarray) -> bool:
        return bool(np.all(q[:2] >= p.lower[:2] - tol) and np.all(q[:2] <= p.upper[:2] + tol))

    if elbow == "up":
        candidates = [branch(+1.0)]
    elif elbow == "down":
        candidates = [branch(-1.0)]
    elif elbow is None:
        if q_near is None:
            raise ValueError("inverse_kinematics: elbow=None needs q_near")
        qn = np.asarray(q_near, dtype=float)
        cands = [branch(+1.0), branch(-1.0)]
        dist = lambda q: sum(abs(math.remainder(q[i] - qn[i], 2 * math.pi)) for i in (0, 1))
        candidates = sorted(cands, key=dist)
    else:
        raise ValueError(f"elbow = {elbow!r}: choose 'up', 'down' or None")
    for q in candidates:
        if in_range(q):
            q[:2] = np.clip(q[:2], p.lower[:2], p.upper[:2])
            return q
    q = candidates[0]
    raise OutOfReachError(
        f"out of joint range: {where}; elbow {elbow or 'nearest'} needs "
        f"theta1 = {q[0]:.4f}, theta2 = {q[1]:.4f} rad, ranges theta1 "
        f"[{p.theta1_range[0]:.4f}, {p.theta1_range[1]:.4f}], theta2 "
        f"[{p.theta2_range[0]:.4f}, {p.theta2_range[1]:.4f}]"
    )
