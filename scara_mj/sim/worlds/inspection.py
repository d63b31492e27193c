"""The inspection world: the quill's tip touches marked points, one after the other, and
each touch is measured. The small example of a world of one's own (one module and a
:func:`~scara_mj.sim.worlds.base.register_world`): its own ``[world]`` keys, scene (a marker on
the table under each point), plan, hook, results, metrics and verdict.

Scenario::

    [world]
    type = "inspection"
    q0 = [0.0, 1.3, 0.0]
    points = [[0.2, 0.05, 0.02], [0.15, 0.15, 0.05]]   # tool points to touch, m
    clearance = 0.03                                   # approach this far above each
    dwell = 0.2                                        # s at each point (the touch is measured at its start)
    tolerance = 0.001                                  # m: a touch counts within this
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ...control.trajectory import Event, Hold, PlanError, Quintic, Segment, Trajectory, min_duration
from ...model.kinematics import OutOfReachError, inverse_kinematics
from ...model.mjcf import ScenePad, build_model
from ...model.params import ScaraParams, joint_position
from ...schema import Field
from ..hooks import Hook
from .base import World, register_world

__all__ = ["InspectionWorld", "ProbeHook", "KEYS"]

KEYS = {
    "q0": Field("vec3", required=True, unit="rad, rad, m", doc="initial joint position"),
    "points": Field("vec3list", required=True, unit="m", doc="tool points (x, y, z) to touch, in this order"),
    "clearance": Field("pos", default=0.03, unit="m", doc="the approach passes this far above each point"),
    "dwell": Field("pos", default=0.2, unit="s", doc="time at each point; the touch is measured at its start"),
    "tolerance": Field("pos", default=0.001, unit="m", doc="a touch counts when the tool is this close"),
}
_VELOCITY, _ACCELERATION = (2.0, 2.0, 0.5), (8.0, 8.0, 2.0)


@register_world
class InspectionWorld(World):
    """Touch each of ``points`` with the tool (see the module's docstring)."""

    name = "inspection"
    keys = KEYS
    needs_scene = True
    doc = "the tool touches marked points in turn; each touch is measured"

    def __init__(
        self,
        params: ScaraParams,
        q0,
        points,
        clearance: float = KEYS["clearance"].default,
        dwell: float = KEYS["dwell"].default,
        tolerance: float = KEYS["tolerance"].default,
    ):
        self.params, self.q_start = params, np.asarray(q0, float)
        self.points = [np.asarray(p, float) for p in points]
        self.clearance, self.dwell, self.tolerance = float(clearance), float(dwell), float(tolerance)
        self._plan: Trajectory | None = None

    @classmethod
    def from_scenario(cls, sc) -> InspectionWorld:
        """The world of a scenario's ``[world]`` table, every point checked for reach."""
        w = sc.world
        kw = {k: w[k] for k in ("clearance", "dwell", "tolerance") if k in w}
        world = cls(sc.params, joint_position(sc.params, w["q0"], name="[world] q0"), w["points"], **kw)
        world.plan()  # every point checked for reach now, named
        return world

    @classmethod
    def from_meta(cls, meta, params) -> InspectionWorld:
        """The world again from a log's meta (to render it)."""
        return cls(params, np.zeros(3), meta["points"])

    def with_params(self, params):
        """The same points on other parameters."""
        return InspectionWorld(params, self.q_start, self.points, self.clearance, self.dwell, self.tolerance)

    @property
    def q0(self):
        return self.q_start

    def plan(self) -> Trajectory:
        """Per point: a joint move above it, straight down onto it, the dwell (the touch is an
        ``Event`` of kind ``probe`` at its start), straight up; a settling hold at the end."""
        if self._plan is not None:
            return self._plan
        p, q, t = self.params, self.q_start, 0.0
        segs: list[Segment] = []
        events: list[Event] = []

        def ik(x, near, name):
            try:
                return inverse_kinematics(p, x, elbow=None, q_near=near)
            except OutOfReachError as e:
                raise PlanError(f"[world] {name} = {np.round(x, 4).tolist()}: {e}") from None

        for i, x in enumerate(self.points):
            above = x + np.array([0.0, 0.0, self.clearance])
            q_up = ik(above, q, f"points[{i}] + clearance")
            q_at = ik(x, q_up, f"points[{i}]")
            for qa, qb, label in ((q, q_up, "approach"), (q_up, q_at, "descend")):
                T = min_duration(p, qa, qb, v_max=_VELOCITY, a_max=_ACCELERATION, torque_fraction=0.5)
                segs.append(Quintic(qa, qb, T, label=f"point {i}: {label}"))
                t += T
            events.append(Event(t, "probe", str(i)))
            segs.append(Hold(q_at, self.dwell, label=f"point {i}: touch"))
            t += self.dwell
            T = min_duration(p, q_at, q_up, v_max=_VELOCITY, a_max=_ACCELERATION, torque_fraction=0.5)
            segs.append(Quintic(q_at, q_up, T, label=f"point {i}: lift"))
            t += T
            q = q_up
        segs.append(Hold(q, 0.3, label="settle"))
        plan = Trajectory(segs, events=events)
        plan.check_ranges(p)
        self._plan = plan
        return plan

    def scene(self, physics_rate, integrator):
        """The arm with a marker on the table under each point."""
        pads = tuple(
            ScenePad(f"marker_{i}", (float(x[0]), float(x[1])), radius=0.008, rgba=(0.9, 0.2, 0.6, 0.6))
            for i, x in enumerate(self.points)
        )
        return build_model(self.params, timestep=1.0 / physics_rate, integrator=integrator, pads=pads)

    def hooks(self, plant) -> list:
        """The probe hook, measuring each touch."""
        return [ProbeHook(self, self.plan(), plant)]

    def meta(self, plan) -> dict:
        """The points and the tolerance (the scene can be rebuilt from them)."""
        return {"world": self.name, "points": [x.tolist() for x in self.points], "tolerance": self.tolerance}

    def results(self, plant, events) -> dict:
        """The probe events of the run."""
        probes = [ev for ev in events if ev.get("kind") == "probe"]
        return {"probes": probes}

    def metrics(self, log) -> dict:
        """``probes`` and ``max_probe_distance_m``."""
        probes = log.meta.get("probes", [])
        d = [p["distance_m"] for p in probes]
        return {"probes": probes, "max_probe_distance_m": max(d) if d else math.nan}

    def verdict(self, metrics):
        """Passed when every point was touched within the tolerance."""
        probes = metrics.get("probes", [])
        ok = len(probes) == len(self.points) and all(p["ok"] for p in probes)
        worst = max((p["distance_m"] for p in probes), default=math.nan)
        return {
            "passed": ok,
            "text": f"inspection: {sum(p['ok'] for p in probes)} of {len(self.points)} points "
            f"touched within {1e3 * self.tolerance:g} mm (worst {1e3 * worst:.3f} mm) -> {'PASS' if ok else 'FAIL'}",
        }

    def describe(self):
        """How many points."""
        return f"{len(self.points)} points to touch"


class ProbeHook(Hook):
    """At each ``probe`` event of the plan: the distance from the tool to the point."""

    acts_every_step = False  # next_time says when it acts

    def __init__(self, world: InspectionWorld, plan: Trajectory, plant):
        self.world, self.plant = world, plant
        self.events = sorted((e for e in plan.events if e.kind == "probe"), key=lambda e: e.t)
        self.next = 0
        self.site = mujoco.mj_name2id(plant.m, mujoco.mjtObj.mjOBJ_SITE, "tool")

    def __call__(self, t, plant, controller):
        out = []
        while self.next < len(self.events) and t >= self.events[self.next].t - 1e-12:
            i = int(self.events[self.next].target)
            self.next += 1
            tool = plant.tool()
            d = float(np.linalg.norm(tool - self.world.points[i]))
            out.append(
                {
                    "t": t,
                    "kind": "probe",
                    "point": i,
                    "tool": tool.tolist(),
                    "distance_m": d,
                    "ok": d <= self.world.tolerance,
                }
            )
        return out

    def next_time(self, t):
        """The time of the next probe (inf when none is left)."""
        return self.events[self.next].t if self.next < len(self.events) else math.inf
