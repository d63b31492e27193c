"""The trajectory types of a scenario's ``[trajectory]`` table: one registry, one function per
type. Adding a type is a :func:`register_trajectory_type` call (from any module, a plug-in's
included): its keys (a :mod:`scara_mj.schema` schema), the function that plans it, and
optionally the acceptance check of its runs.

A builder takes the arm's parameters and the checked table (the type's keys, defaults
applied) and returns ``(trajectory, q0)``: a :class:`~scara_mj.control.trajectory.Trajectory`
and the initial joint position (3,). It raises :class:`~scara_mj.control.trajectory.PlanError`
(or ValueError) naming the key when the plan cannot be made.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.kinematics import OutOfReachError, inverse_kinematics, tool_position
from ..model.params import ScaraParams, joint_position
from ..plugins import entry_point_names, find_plugin
from ..schema import Field
from .excitation import FourierExcitation
from .time_optimal import LIMIT_FIELDS, DriveLimits, timed_legs
from .trajectory import CartesianLine, Hold, PlanError, Quintic, Trajectory, via_path

__all__ = [
    "TrajectoryType",
    "TRAJECTORY_TYPES",
    "TRAJECTORY_GROUP",
    "register_trajectory_type",
    "trajectory_type",
    "build_trajectory",
    "PAPER_FIXED_POINT_TOL",
    "PAPER_PATH_TOL",
]

PAPER_FIXED_POINT_TOL = 1e-3  # rad and m: the paper's fixed point must settle within this
PAPER_PATH_TOL = 1e-3  # rad: max hinge tracking error of the paper's pi/6 path

Builder = Callable[[ScaraParams, Mapping[str, Any]], "tuple[Trajectory, np.ndarray]"]
Verdict = Callable[[Mapping[str, Any]], "dict | None"]


@dataclass(frozen=True)
class TrajectoryType:
    """A ``[trajectory] type``: its keys, how it is planned, how its runs are judged.

    Attributes
    ----------
    name : str
        The ``type`` string.
    keys : Mapping[str, Field]
        Schema of the table's other keys (``key -> Field``).
    build : callable
        ``build(params, table) -> (Trajectory, q0)``.
    verdict : callable or None
        ``verdict(metrics) -> {"passed": bool, "text": str}``: the acceptance check of a run
        of this type (``simulate`` exits 1 when it fails); None: no check.
    doc : str
        One line for the documentation.
    """

    name: str
    keys: Mapping[str, Field]
    build: Builder
    verdict: Verdict | None = None
    doc: str = ""


TRAJECTORY_TYPES: dict[str, TrajectoryType] = {}
#: The entry-point group of installed trajectory types.
TRAJECTORY_GROUP = "scara_mj.trajectory_types"


def register_trajectory_type(
    name: str, keys: Mapping[str, Field], build: Builder, *, verdict: Verdict | None = None, doc: str = ""
) -> TrajectoryType:
    """Register the trajectory type ``name`` (replacing one of that name); returns it."""
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"trajectory type name {name!r}: use letters, digits and _")
    if "type" in keys:
        raise ValueError(f"trajectory type {name!r}: 'type' is not one of its keys (it names the type)")
    t = TrajectoryType(name, dict(keys), build, verdict, doc)
    TRAJECTORY_TYPES[name] = t
    return t


def trajectory_type(name: str, search=()) -> TrajectoryType:
    """The type ``name``: registered in this process, an entry point of the group
    :data:`TRAJECTORY_GROUP` (a :class:`TrajectoryType`; registered when first named), or
    ``package.module:NAME``; ValueError naming the types there are."""
    if not isinstance(name, str):
        raise ValueError(f"type = {name!r}: choose one of {', '.join(TRAJECTORY_TYPES)}")
    if name in TRAJECTORY_TYPES:
        return TRAJECTORY_TYPES[name]
    if name not in entry_point_names(TRAJECTORY_GROUP) and ":" not in name:
        raise ValueError(
            f"type = {name!r}: choose one of {', '.join(TRAJECTORY_TYPES)} (or an installed type of "
            f"{TRAJECTORY_GROUP}, or 'package.module:NAME')"
        )
    t = find_plugin(name, TRAJECTORY_TYPES, TRAJECTORY_GROUP, "trajectory type", search)
    if not isinstance(t, TrajectoryType):
        raise ValueError(f"trajectory type {name!r}: {t!r} is not a scara_mj.control.trajectory_types.TrajectoryType")
    TRAJECTORY_TYPES[t.name] = t
    if t.name != name:
        TRAJECTORY_TYPES[name] = t
    return t


def build_trajectory(params: ScaraParams, table: Mapping[str, Any]) -> tuple[Trajectory, np.ndarray]:
    """The trajectory and q0 of a checked ``[trajectory]`` table (``type`` included), checked
    against the joint ranges of ``params``."""
    t = trajectory_type(table["type"])
    full = {k: f.default for k, f in t.keys.items() if f.default is not None}  # the defaults: in the schema only
    full.update(table)
    traj, q0 = t.build(params, full)
    traj.check_ranges(params)
    q0 = joint_position(params, q0, name="q0")
    return traj, q0


# ---- the built-in types ------------------------------------------------------------------------
Q0 = Field("vec3", doc="initial joint position (theta1 rad, theta2 rad, d3 m)", unit="rad, rad, m")


def _hold(p, tr):
    return Trajectory([Hold(tr["target"], tr["duration"], label="fixed point")]), tr.get("q0", tr["target"])


def _hold_verdict(m):
    fe = max(m["final_error_rad_rad_m"])
    settled, clean = fe <= PAPER_FIXED_POINT_TOL, m["saturated_fraction"] == 0.0
    ok = settled and clean
    return {
        "passed": ok,
        "text": f"fixed point: final error {fe:.3e} (<= {PAPER_FIXED_POINT_TOL:g}: "
        f"{'yes' if settled else 'no'}), torque limit hit: {'no' if clean else 'yes'} -> {'PASS' if ok else 'FAIL'}",
    }


def _quintic(p, tr):
    seg = Quintic(
        tr["q0"], tr["qf"], tr["duration"], v0=tr["v0"], vf=tr["vf"], a0=tr["a0"], af=tr["af"], label="quintic"
    )
    return Trajectory([seg]), tr["q0"]


def _quintic_verdict(m):
    mx = max(m["max_error_rad_rad_m"][:2])
    ok = mx < PAPER_PATH_TOL
    return {
        "passed": ok,
        "text": f"path: max hinge tracking error {mx:.3e} rad (< {PAPER_PATH_TOL:g}: {'PASS' if ok else 'FAIL'})",
    }


def _via(p, tr):
    pts = tr["points"]
    return Trajectory(via_path(pts, tr["durations"])), pts[0]


def _fourier(p, tr):
    seg = FourierExcitation(tr["q0"], tr["a"], tr["b"], tr["period"], tr["cycles"], multiples=tuple(tr["multiples"]))
    return Trajectory([seg]), tr["q0"]


def _cartesian(p, tr):
    if len(tr["durations"]) != len(tr["points"]):
        raise PlanError(f"cartesian: {len(tr['points'])} points need as many durations, got {len(tr['durations'])}")
    segs, q = [], np.asarray(tr["q0"], float)
    for i, (pt, T) in enumerate(zip(tr["points"], tr["durations"])):
        seg = CartesianLine(p, q, pt, T, label=f"line[{i}]")
        segs.append(seg)
        q = seg.qf
    return Trajectory(segs), tr["q0"]


TIMINGS = ("time_optimal", "quintic")
SPACES = ("joint", "tool")


def _time_optimal(p, tr):
    """From q0 through ``points`` (joint via points, or tool points with ``space = "tool"``;
    with ``lift`` > 0 the path rises that far straight up from q0 and the points are passed
    that far above, then it comes straight down onto the last one), corners rounded by
    ``blend``, timed fastest under the drive limits (``timing = "quintic"``: the
    limit-scaled quintic on the same path); at rest at every corner if blend = 0, else where
    the path reverses."""
    space, timing = tr["space"], tr["timing"]
    limits = DriveLimits.from_table(tr)
    q0 = joint_position(p, tr["q0"], name="q0")
    user = [np.asarray(x, float) for x in tr["points"]]
    names = ["q0", *[f"points[{i}]" for i in range(len(user))]]
    # Each point the user wrote is checked as written (range, reach), before any path between them.
    for name, x in zip(names[1:], user):
        if space == "joint":
            joint_position(p, x, name=name)
        else:
            try:
                inverse_kinematics(p, x, elbow="up" if q0[1] >= 0 else "down")
            except OutOfReachError as e:
                raise PlanError(f"{name} = {x.tolist()}: {e}") from None
    pts = [tool_position(p, q0) if space == "tool" else q0, *user]
    lift = tr["lift"]
    if lift > 0:
        # The usual retreat and approach: straight up from the start, straight down onto the
        # last point (the quill's d3 counts downwards, the tool's z upwards).
        up = np.array([0.0, 0.0, lift if space == "tool" else -lift])
        pts = [pts[0], pts[0] + up, *[x + up for x in pts[1:]], pts[-1]]
        names = [names[0], f"{names[0]} + lift", *[f"{n} + lift" for n in names[1:]], names[-1]]
    segs = timed_legs(
        p,
        pts,
        limits,
        blend=tr["blend"],
        space=space,
        q_start=q0,
        timing=timing,
        label="time_optimal" if timing == "time_optimal" else "quintic",
        names=names,
    )
    return Trajectory(segs), q0


register_trajectory_type(
    "hold",
    {
        "target": Field("vec3", required=True, unit="rad, rad, m", doc="the fixed point"),
        "q0": Field("vec3", unit="rad, rad, m", doc="initial joint position (default: the target)"),
        "duration": Field("pos", required=True, unit="s", doc="how long the target is held"),
    },
    _hold,
    verdict=_hold_verdict,
    doc="a fixed point (the paper's Fig. 5): a step reference held",
)
register_trajectory_type(
    "quintic",
    {
        "q0": Field("vec3", required=True, unit="rad, rad, m", doc="start"),
        "qf": Field("vec3", required=True, unit="rad, rad, m", doc="end"),
        "duration": Field("pos", required=True, unit="s", doc="duration of the move"),
        "v0": Field("vec3", default=[0.0, 0.0, 0.0], unit="per s", doc="start velocity"),
        "vf": Field("vec3", default=[0.0, 0.0, 0.0], unit="per s", doc="end velocity"),
        "a0": Field("vec3", default=[0.0, 0.0, 0.0], unit="per s^2", doc="start acceleration"),
        "af": Field("vec3", default=[0.0, 0.0, 0.0], unit="per s^2", doc="end acceleration"),
    },
    _quintic,
    verdict=_quintic_verdict,
    doc="one quintic joint move (the paper's eqs. 41-43, Table 2)",
)
register_trajectory_type(
    "via",
    {
        "points": Field("vec3list", required=True, unit="rad, rad, m", doc="joint via points, the first is q0"),
        "durations": Field("poslist", required=True, unit="s", doc="one per leg"),
    },
    _via,
    doc="quintic legs through via points with continuous velocity and acceleration",
)
register_trajectory_type(
    "cartesian",
    {
        "q0": Field("vec3", required=True, unit="rad, rad, m", doc="start (its elbow branch is kept)"),
        "points": Field("vec3list", required=True, unit="m", doc="tool points (x, y, z), straight lines between them"),
        "durations": Field("poslist", required=True, unit="s", doc="one per line"),
    },
    _cartesian,
    doc="straight tool lines, each with a quintic time law",
)
register_trajectory_type(
    "fourier",
    {
        "q0": Field("vec3", required=True, unit="rad, rad, m", doc="the centre of the motion, from and back to rest"),
        "a": Field("rows3", required=True, doc="sine coefficients, one list per joint"),
        "b": Field("rows3", required=True, doc="cosine coefficients, one list per joint"),
        "period": Field("pos", required=True, unit="s", doc="the base period"),
        "cycles": Field("count", default=1, doc="periods played"),
        "multiples": Field("ints3", default=[1, 1, 1], doc="each joint's base frequency as a multiple of 1/period"),
    },
    _fourier,
    doc="an exciting Fourier series per joint (identification)",
)
register_trajectory_type(
    "time_optimal",
    {
        "q0": Field("vec3", required=True, unit="rad, rad, m", doc="start"),
        "points": Field(
            "vec3list",
            required=True,
            unit="rad, rad, m or m",
            doc="via points: joint positions, or tool points with space = 'tool'",
        ),
        "space": Field("str", default="joint", choices=SPACES, doc="the space of the points"),
        "blend": Field("unit", default=0.0, doc="corner rounding: 0 sharp corners (stops), 1 the widest blend"),
        "timing": Field(
            "str",
            default="time_optimal",
            choices=TIMINGS,
            doc="fastest under the limits (TOPP-RA), or the limit-scaled quintic on the same path",
        ),
        "lift": Field("nonneg", default=0.0, unit="m", doc="rise straight up first and come straight down at the end"),
        **LIMIT_FIELDS,
    },
    _time_optimal,
    doc="a path through points timed as fast as the drives allow",
)
