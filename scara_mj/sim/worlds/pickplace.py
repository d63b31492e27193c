"""The pick-and-place world: boxes moved by a real grasp in MuJoCo.

The scene (:func:`scara_mj.model.mjcf.mjcf_text` with objects and pads) holds free boxes on the
table at their pick stations and pads at their place stations. The plan
(:func:`pick_and_place_plan`): approach, descend, grasp, lift, move, descend, release, retreat
for each box. At a grasp event, if the tool point is on the object's top within
``grasp_tolerance``, a weld between the quill and the object is switched on; its relative
pose is first set to the one the bodies have *now* (MuJoCo would otherwise restore the
``qpos0`` offset and yank the object). At release the weld is switched off and the object
settles under contact physics. From the grasp on, the controller's model carries the
object's mass (``payload_known = false`` turns that off, to study model mismatch): the
controller's ``update_model`` hook is told which box and what it weighs.

Scenario: ``[world] type = "pick_and_place"`` with the keys of :data:`KEYS` and one
``[[world.objects]]`` table per box (:data:`OBJECT_KEYS`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from ..._deprecation import renamed
from ...control.controllers.base import ModelChange
from ...control.time_optimal import LIMIT_FIELDS, DriveLimits, time_optimal_move
from ...control.trajectory import Event, Hold, PlanError, Quintic, Segment, Trajectory, min_duration
from ...model.dynamics import AnalyticModel
from ...model.kinematics import OutOfReachError, inverse_kinematics, workspace
from ...model.mjcf import SceneObject, ScenePad, build_model
from ...model.params import ScaraParams
from ...schema import Field, check_table
from ..hooks import Hook
from ..rates import DEFAULT_PHYSICS_RATE
from .base import World, register_world

__all__ = [
    "Box",
    "PickPlaceWorld",
    "GraspManager",
    "object_results",
    "world_from_scenario",
    "PickPlaceMove",
    "pick_and_place_plan",
    "PICK_PLACE_VELOCITY",
    "PICK_PLACE_ACCELERATION",
    "KEYS",
    "OBJECT_KEYS",
    "PALETTE",
    "PLACEMENT_TOL",
]

PALETTE = [
    (0.85, 0.33, 0.20, 1),
    (0.20, 0.45, 0.85, 1),
    (0.95, 0.75, 0.15, 1),
    (0.55, 0.30, 0.75, 1),
    (0.20, 0.70, 0.50, 1),
    (0.90, 0.45, 0.65, 1),
]
#: Joint velocity and acceleration limits of pick-and-place plans unless given (rad/s,
#: rad/s, m/s and rad/s^2, rad/s^2, m/s^2).
PICK_PLACE_VELOCITY = (2.0, 2.0, 0.5)
PICK_PLACE_ACCELERATION = (8.0, 8.0, 2.0)
PLACEMENT_TOL = 0.005  # m: an object counts as placed within this of its target

#: The keys of a ``[[world.objects]]`` table (mass and half_size default to the world's).
OBJECT_KEYS = {
    "name": Field("str", doc="the box's name (letters, digits, _; default box0, box1, ...)"),
    "pick": Field("xy", required=True, unit="m", doc="pick station on the table"),
    "place": Field("xy", required=True, unit="m", doc="place station on the table"),
    "mass": Field("pos", unit="kg", doc="default: object_mass"),
    "half_size": Field("vec3pos", unit="m", doc="half extents, each in [0.003, 0.05] (default: object_half_size)"),
}
#: The keys of a ``[world]`` table of type ``pick_and_place``.
KEYS = {
    "q0": Field("vec3", unit="rad, rad, m", doc="initial joint position (default: theta2 at half its upper limit)"),
    "objects": Field(
        "tablelist", required=True, doc="the boxes, [[world.objects]] (keys: name, pick, place, mass, half_size)"
    ),
    "timing": Field(
        "str",
        default="quintic",
        choices=("quintic", "time_optimal"),
        doc="each move a limit-timed quintic, or time-optimal (TOPP-RA) under the drive limits",
    ),
    **LIMIT_FIELDS,
    "clearance": Field("pos", default=0.05, unit="m", doc="height of the approach above a box's top"),
    "dwell": Field("nonneg", default=0.25, unit="s", doc="time at rest at each grasp and release"),
    "payload_known": Field("bool", default=True, doc="the controller's model carries the box while it is held"),
    "grasp_tolerance": Field("pos", default=0.004, unit="m", doc="the tool must be this close to a box's top to grasp"),
    "object_mass": Field("pos", default=0.05, unit="kg", doc="mass of a box that does not give its own"),
    "object_half_size": Field("vec3pos", default=[0.012, 0.012, 0.015], unit="m", doc="half extents of such a box"),
}


def _default(key):
    return KEYS[key].default


@dataclass(frozen=True)
class Box:
    """A box on the table, to move from ``pick`` (x, y) to ``place`` (x, y): its name, mass
    and half sizes (was ``PickPlaceObject``)."""

    name: str
    pick: tuple[float, float]
    place: tuple[float, float]
    mass: float = _default("object_mass")
    half_size: tuple[float, float, float] = tuple(_default("object_half_size"))

    @property
    def height(self) -> float:
        return 2.0 * self.half_size[2]

    @property
    def footprint(self) -> float:
        """Radius of the circle around the box's footprint, m."""
        return math.hypot(self.half_size[0], self.half_size[1])

    @property
    def inertia_about_vertical(self) -> float:
        a, b, _ = self.half_size
        return self.mass * (a * a + b * b) / 3.0


@dataclass(frozen=True)
class PickPlaceMove:
    """One move the plan makes: pick at ``pick`` (a box's grasp point, its top), place so
    that the grasp point ends at ``place``. Heights in m above the table (was
    ``PickPlaceTask``)."""

    name: str
    pick: tuple[float, float, float]
    place: tuple[float, float, float]


def _ik(params, p, q_near, label):
    """The joint position of tool point ``p`` on the branch nearest ``q_near``."""
    try:
        return inverse_kinematics(params, p, elbow=None, q_near=q_near)
    except OutOfReachError as e:
        raise PlanError(f"segment {label!r}: {e}") from None


def pick_and_place_plan(
    params: ScaraParams,
    tasks: Sequence[PickPlaceMove],
    q_start,
    *,
    clearance: float = 0.05,
    transit_time: float | None = None,
    vertical_time: float | None = None,
    dwell: float = 0.3,
    v_max=PICK_PLACE_VELOCITY,
    a_max=PICK_PLACE_ACCELERATION,
    torque_fraction: float = 0.5,
    payload_mass: float = 0.0,
    settle: float = 0.5,
    timing=None,
) -> Trajectory:
    """Plan approach, descend, grasp, lift, move, descend, release, retreat for each task.

    Transit moves are joint-space straight lines; descents and lifts are vertical straight
    lines (only d3 moves). Each segment is a quintic timed by :func:`min_duration` under
    ``v_max``, ``a_max`` and ``torque_fraction`` of the force limits (with the payload on
    board while carrying), unless a fixed time is given, or, with ``timing`` (a callable
    ``timing(params, q_from, q_to, label) -> Segment``, e.g.
    :func:`scara_mj.control.time_optimal.time_optimal_move`), timed by it with the
    parameters of that segment (payload on board while carrying).
    Grasp and release are :class:`Event` s at the start of the dwell.
    """
    if clearance <= 0:
        raise PlanError(f"clearance = {clearance!r}: must be > 0 m")
    if dwell < 0:
        raise PlanError(f"dwell = {dwell!r}: must be >= 0 s")
    q = np.asarray(q_start, float)
    segs: list[Segment] = []
    events: list[Event] = []
    t = 0.0
    loaded = params.with_payload(params.payload_mass + payload_mass)

    def move(qa, qb, label, fixed, prm):
        if timing is not None and fixed is None:
            return timing(prm, qa, qb, label)
        T = (
            fixed
            if fixed is not None
            else min_duration(prm, qa, qb, v_max=v_max, a_max=a_max, torque_fraction=torque_fraction)
        )
        return Quintic(qa, qb, T, label=label)

    for task in tasks:
        pick, place = np.asarray(task.pick, float), np.asarray(task.place, float)
        above_pick = pick + [0, 0, clearance]
        above_place = place + [0, 0, clearance]
        q_ap = _ik(params, above_pick, q, f"{task.name}: approach")
        q_pk = _ik(params, pick, q_ap, f"{task.name}: descend")
        q_aq = _ik(params, above_place, q_ap, f"{task.name}: move")
        q_pl = _ik(params, place, q_aq, f"{task.name}: descend to place")
        plan: list = [
            (q, q_ap, "approach", transit_time, params),
            (q_ap, q_pk, "descend", vertical_time, params),
            None,  # grasp
            (q_pk, q_ap, "lift", vertical_time, loaded),
            (q_ap, q_aq, "move", transit_time, loaded),
            (q_aq, q_pl, "descend to place", vertical_time, loaded),
            "release",
            (q_pl, q_aq, "retreat", vertical_time, params),
        ]
        for item in plan:
            if item is None:
                events.append(Event(t, "grasp", task.name))
                segs.append(Hold(q_pk, dwell, label=f"{task.name}: grasp"))
                t += dwell
            elif item == "release":
                events.append(Event(t, "release", task.name))
                segs.append(Hold(q_pl, dwell, label=f"{task.name}: release"))
                t += dwell
            else:
                qa, qb, label, fixed, prm = item
                seg = move(qa, qb, f"{task.name}: {label}", fixed, prm)
                segs.append(seg)
                t += seg.duration
        q = q_aq
    segs.append(Hold(q, settle, label="settle"))
    traj = Trajectory(segs, events=events)
    traj.check_ranges(params)
    return traj


@register_world
@dataclass
class PickPlaceWorld(World):
    """Boxes on the table, moved one after the other by the weld grasp (see the module's
    docstring); the keys of its ``[world]`` table are :data:`KEYS`."""

    name = "pick_and_place"
    keys = KEYS
    needs_scene = True
    keeps_qpos_full = True
    observation_size = 1  # 1 while a box is held, else 0
    settle_time = 0.0  # the plan ends with its own settling hold
    doc = "boxes picked and placed by a weld grasp in MuJoCo"

    params: ScaraParams
    objects: list[Box]
    q_start: np.ndarray
    clearance: float = _default("clearance")
    dwell: float = _default("dwell")
    payload_known: bool = _default("payload_known")
    grasp_tolerance: float = _default("grasp_tolerance")
    place_gap: float = 0.001  # release this far above the table: the box drops onto it
    sleep: bool = False
    timing: str = _default("timing")  # or "time_optimal" (under drive_limits)
    drive_limits: DriveLimits | None = None
    grasp: GraspManager | None = field(default=None, compare=False, repr=False)
    _plan: Trajectory | None = field(default=None, compare=False, repr=False)

    @property
    def q0(self) -> np.ndarray:
        return self.q_start

    @classmethod
    def from_scenario(cls, sc) -> PickPlaceWorld:
        """The world of a scenario's ``[world]`` table (:func:`world_from_scenario`)."""
        return world_from_scenario(sc)

    @classmethod
    def from_meta(cls, meta, params) -> PickPlaceWorld:
        """The boxes again from a log's meta (to render the scene)."""
        objs = [
            Box(s["name"], tuple(s["pick"]), tuple(s["place"]), s["mass"], tuple(s["half_size"]))
            for s in meta["objects_spec"]
        ]
        return cls(params, objs, np.zeros(3))

    def with_params(self, params: ScaraParams) -> PickPlaceWorld:
        """The same boxes on other parameters."""
        return replace(self, params=params, grasp=None, _plan=None)

    def scene(self, physics_rate: float, integrator: str):
        """The arm, the boxes at their pick stations and the pads."""
        return self.build_model(physics_rate, integrator)

    def hooks(self, plant) -> list:
        # Kept on the world: the environments read what is held (observation) from it.
        """The grasp manager (welds switched at the plan's events)."""
        self.grasp = GraspManager(self, self.plan(), plant)
        return [self.grasp]

    def meta(self, plan) -> dict:
        """Enough to render the scene again from the log alone."""
        return {
            "world": self.name,
            "task": "pick_and_place",
            "payload_known": self.payload_known,
            "plan": [{"label": seg.label, "duration": seg.duration} for seg in plan.segments],
            "objects_spec": [
                {
                    "name": o.name,
                    "pick": list(o.pick),
                    "place": list(o.place),
                    "mass": o.mass,
                    "half_size": list(o.half_size),
                }
                for o in self.objects
            ],
        }

    def results(self, plant, events) -> dict:
        """``objects``: per box, where it ended and whether it was placed."""
        return {"objects": object_results(self, plant, events, tol=PLACEMENT_TOL)}

    def metrics(self, log) -> dict:
        """``objects`` from the log."""
        return {"objects": log.meta["objects"]} if "objects" in log.meta else {}

    def verdict(self, metrics) -> dict | None:
        """Passed when every box was placed within 5 mm, upright."""
        objs = metrics.get("objects")
        if not objs:
            return None
        placed = sum(o["placed"] for o in objs)
        ok = placed == len(objs)
        return {
            "passed": ok,
            "text": f"pick-and-place: {placed} of {len(objs)} objects placed within "
            f"{1e3 * PLACEMENT_TOL:g} mm, upright -> {'PASS' if ok else 'FAIL'}",
        }

    def observation(self, plant) -> np.ndarray:
        """1 while a box is held, else 0."""
        return np.array([1.0 if self.grasp is not None and self.grasp.held is not None else 0.0])

    def describe(self) -> str:
        """How many objects."""
        return f"{len(self.objects)} objects"

    def validate(self) -> None:
        """Clear errors before anything runs: reach, overlaps, sizes."""
        p = self.params
        ws = workspace(p)
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError(f"objects: duplicate names in {names}")
        if not self.objects:
            raise ValueError("objects: need at least one object")
        for o in self.objects:
            if not o.name.isidentifier():
                raise ValueError(f"object name {o.name!r}: use letters, digits and _ only")
            if not o.mass > 0 or not math.isfinite(o.mass):
                raise ValueError(f"object {o.name!r}: mass = {o.mass!r} must be > 0 kg")
            if any(not (0.003 <= h <= 0.05) for h in o.half_size):
                raise ValueError(f"object {o.name!r}: half_size = {list(o.half_size)} must lie in [0.003, 0.05] m")
            for what, xy in (("pick", o.pick), ("place", o.place)):
                r = math.hypot(*xy)
                top = o.height + (self.place_gap if what == "place" else 0.0)
                for z in (top, top + self.clearance):
                    try:
                        inverse_kinematics(p, (xy[0], xy[1], z), elbow=None, q_near=self.q_start)
                    except OutOfReachError as e:
                        raise ValueError(
                            f"object {o.name!r}: {what} station ({xy[0]:.4f}, {xy[1]:.4f}) "
                            f"m is out of reach at z = {z:.4f} m ({e})"
                        ) from None
                if r < ws.r_min + o.footprint:
                    raise ValueError(f"object {o.name!r}: {what} station too close to the base")
        # Pairwise: no two stations (picks, and places) may overlap.
        stations = [(f"{o.name} pick", np.array(o.pick), o.footprint) for o in self.objects]
        stations += [(f"{o.name} place", np.array(o.place), o.footprint) for o in self.objects]
        for i in range(len(stations)):
            for j in range(i + 1, len(stations)):
                (na, pa, ra), (nb, pb, rb) = stations[i], stations[j]
                if na.split()[0] == nb.split()[0]:
                    continue  # an object's own pick and place may be anywhere
                if np.linalg.norm(pa - pb) < ra + rb + 0.005:
                    raise ValueError(
                        f"objects overlap: {na} at {pa.round(4).tolist()} and {nb} at "
                        f"{pb.round(4).tolist()} are closer than their sizes allow"
                    )
        column = 0.028
        for o in self.objects:
            for xy in (o.pick, o.place):
                if math.hypot(*xy) < column + o.footprint + 0.005:
                    raise ValueError(f"object {o.name!r}: station {list(xy)} overlaps the robot's column")

    def scene_objects(self) -> tuple[SceneObject, ...]:
        """The boxes as MJCF scene objects, at their pick stations."""
        return tuple(
            SceneObject(
                o.name, (o.pick[0], o.pick[1], o.half_size[2]), o.half_size, o.mass, rgba=PALETTE[i % len(PALETTE)]
            )
            for i, o in enumerate(self.objects)
        )

    def scene_pads(self) -> tuple[ScenePad, ...]:
        """A pad under each place station."""
        return tuple(
            ScenePad(f"pad_{o.name}", o.place, radius=o.footprint + 0.008, rgba=PALETTE[i % len(PALETTE)][:3] + (0.35,))
            for i, o in enumerate(self.objects)
        )

    def build_model(self, physics_rate: float = DEFAULT_PHYSICS_RATE, integrator: str = "RK4"):
        """The MuJoCo scene: the arm, the boxes at their pick stations, the pads."""
        return build_model(
            self.params,
            timestep=1.0 / physics_rate,
            integrator=integrator,
            objects=self.scene_objects(),
            pads=self.scene_pads(),
            sleep=self.sleep,
        )

    def plan(self) -> Trajectory:
        """The plan (made once): approach, descend, grasp, lift, move, descend, release,
        retreat per box, timed by ``timing``."""
        if self._plan is None:
            self._plan = self._make_plan()
        return self._plan

    def _make_plan(self) -> Trajectory:
        tasks = [
            PickPlaceMove(o.name, (o.pick[0], o.pick[1], o.height), (o.place[0], o.place[1], o.height + self.place_gap))
            for o in self.objects
        ]
        max_mass = max(o.mass for o in self.objects)
        try:
            timing = None
            if self.timing == "time_optimal":
                timing = time_optimal_move(
                    self.drive_limits or DriveLimits(velocity=PICK_PLACE_VELOCITY, acceleration=PICK_PLACE_ACCELERATION)
                )
            return pick_and_place_plan(
                self.params,
                tasks,
                self.q_start,
                clearance=self.clearance,
                dwell=self.dwell,
                payload_mass=max_mass,
                timing=timing,
            )
        except PlanError as e:
            raise ValueError(f"pick-and-place plan: {e}") from None


class GraspManager(Hook):
    """Simulation hook: switches the welds at the plan's grasp / release events and tells
    the controller about the payload (``update_model(model, change)``)."""

    acts_every_step = False  # next_time says when it acts

    def __init__(self, world: PickPlaceWorld, plan, plant):
        self._mj = mujoco
        self.world, self.plant = world, plant
        m = plant.m
        self.events = sorted(plan.events, key=lambda e: e.t)
        self.next = 0
        self.quill = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "quill")
        self.body = {o.name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, o.name) for o in world.objects}
        self.eq = {o.name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"grasp_{o.name}") for o in world.objects}
        self.top = {o.name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{o.name}_top") for o in world.objects}
        self.by_name = {o.name: o for o in world.objects}
        self.held: str | None = None
        self.grasped: dict[str, bool] = {o.name: False for o in world.objects}
        self.grasp_offset: dict[str, float] = {}

    def __call__(self, t, plant, controller):
        out = []
        while self.next < len(self.events) and t >= self.events[self.next].t - 1e-12:
            ev = self.events[self.next]
            self.next += 1
            out.append(
                self._grasp(t, ev.target, controller) if ev.kind == "grasp" else self._release(t, ev.target, controller)
            )
        return out

    def next_time(self, t: float) -> float:
        """Time of the next pending event (inf when none): the compiled loop runs until then."""
        return self.events[self.next].t if self.next < len(self.events) else math.inf

    def _grasp(self, t, name, controller):
        mj, m, d = self._mj, self.plant.m, self.plant.d
        mj.mj_forward(m, d)
        tool = d.site_xpos[self.plant.site]
        top = d.site_xpos[self.top[name]]
        dist = float(np.linalg.norm(tool - top))
        ev = {"t": t, "kind": "grasp", "object": name, "distance": dist}
        if dist > self.world.grasp_tolerance:
            ev["ok"] = False
            return ev
        # Write the bodies' current relative pose into the weld before switching it on.
        qb, ob = self.quill, self.body[name]
        R1 = d.xmat[qb].reshape(3, 3)
        relpos = R1.T @ (d.xpos[ob] - d.xpos[qb])
        qinv, rel = np.zeros(4), np.zeros(4)
        mj.mju_negQuat(qinv, d.xquat[qb])
        mj.mju_mulQuat(rel, qinv, d.xquat[ob])
        e = self.eq[name]
        m.eq_data[e, 0:3] = 0.0
        m.eq_data[e, 3:6] = relpos
        m.eq_data[e, 6:10] = rel
        d.eq_active[e] = 1
        self.held = name
        self.grasped[name] = True
        self.grasp_offset[name] = float(relpos[2])
        o = self.by_name[name]
        if self.world.payload_known and controller is not None:
            controller.take_model(
                AnalyticModel(self.world.params.with_payload(o.mass, o.inertia_about_vertical)),
                ModelChange("grasp", name, o.mass, t),
            )
        ev["ok"] = True
        return ev

    def _release(self, t, name, controller):
        mj, m, d = self._mj, self.plant.m, self.plant.d
        d.eq_active[self.eq[name]] = 0
        # With sleeping on: the object stood still in the gripper, so its sleep counter is
        # full and MuJoCo would freeze it in mid-air at once. Reset it to "just moved": it
        # then sleeps only after 10 steps at rest on the table.
        tree = m.body_treeid[self.body[name]]
        if tree >= 0:
            d.tree_asleep[tree] = -(1 + mj.mjMINAWAKE)
        if self.held == name:
            self.held = None
        if self.world.payload_known and controller is not None:
            controller.take_model(AnalyticModel(self.world.params), ModelChange("release", name, 0.0, t))
        return {"t": t, "kind": "release", "object": name, "ok": self.grasped[name]}


def object_results(world: PickPlaceWorld, plant, events: Sequence[dict], tol: float = 0.005) -> list[dict]:
    """Per object: final position, placement error (horizontal distance from the target,
    m), whether it was grasped, dropped (it did not end upright on the table) and placed
    within ``tol``."""
    m, d = plant.m, plant.d
    out = []
    for o in world.objects:
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, o.name)
        pos = d.xpos[b].copy()
        zaxis = d.xmat[b].reshape(3, 3)[:, 2]
        err = float(np.hypot(pos[0] - o.place[0], pos[1] - o.place[1]))
        grasped = any(e["kind"] == "grasp" and e["object"] == o.name and e.get("ok") for e in events)
        on_table = abs(pos[2] - o.half_size[2]) < 0.002 and zaxis[2] > 0.99
        out.append(
            {
                "object": o.name,
                "pick": list(o.pick),
                "final_position": pos.tolist(),
                "target": list(o.place),
                "placement_error_m": err,
                "grasped": grasped,
                "dropped": bool(grasped and not on_table),
                "upright_on_table": bool(on_table),
                "placed": bool(err <= tol and on_table),
            }
        )
    return out


def world_from_scenario(sc) -> PickPlaceWorld:
    """The pick-and-place world of scenario ``sc`` (its ``world`` table checked), validated:
    reach, overlaps and sizes are refused by name before anything runs."""
    tr = sc.world
    objs = []
    default_mass = tr["object_mass"] if "object_mass" in tr else _default("object_mass")
    default_half = tuple(tr["object_half_size"] if "object_half_size" in tr else _default("object_half_size"))
    for i, spec in enumerate(tr["objects"]):
        where = f"{sc.source}: [[world.objects]] #{i + 1}"
        spec = check_table(where, spec, OBJECT_KEYS)
        objs.append(
            Box(
                str(spec.get("name", f"box{i}")),
                tuple(spec["pick"]),
                tuple(spec["place"]),
                float(spec.get("mass", default_mass)),
                tuple(spec.get("half_size", default_half)),
            )
        )
    p = sc.params
    q0 = np.asarray(tr.get("q0", [0.0, 0.5 * (p.theta2_range[1]), 0.0]), float)
    kw = {k: tr[k] for k in ("clearance", "dwell", "payload_known", "grasp_tolerance", "timing") if k in tr}
    w = PickPlaceWorld(p, objs, q0, sleep=sc.sim.sleep, drive_limits=_drive_limits(tr, sc.source), **kw)
    try:
        w.validate()
    except ValueError as e:
        raise ValueError(f"{sc.source}: {e}") from None
    return w


def _drive_limits(tr, source) -> DriveLimits | None:
    """The drive limits of a pick-and-place ``[world]`` (defaults: the quintic plan's
    velocity and acceleration limits), or None when it is quintic-timed."""
    if tr.get("timing", _default("timing")) == "quintic":
        given = [k for k in DriveLimits.KEYS if k in tr]
        if given:
            raise ValueError(f"{source}: [world] {', '.join(given)}: only with timing = 'time_optimal'")
        return None
    try:
        return DriveLimits.from_table(tr, velocity=PICK_PLACE_VELOCITY, acceleration=PICK_PLACE_ACCELERATION)
    except PlanError as e:
        raise ValueError(f"{source}: [world] {e}") from None


_RENAMED = {"PickPlaceObject": "Box", "PickPlaceTask": "PickPlaceMove"}


def __getattr__(name: str):
    """The class names of earlier versions (:data:`_RENAMED`), for one release, said."""
    if name in _RENAMED:
        renamed(f"scara_mj.sim.worlds.pickplace.{name}", f"scara_mj.sim.worlds.pickplace.{_RENAMED[name]}")
        return globals()[_RENAMED[name]]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
