"""A world of one's own in which the arm touches something: the tool pushes a box across the table.

Nothing is registered: the scenario beside this file names the world as
``[world] type = "push_box:PushBoxWorld"`` and scara_mj imports this module from the scenario's
folder. The whole world is this one class:

- ``contacts = ("quill",)``: the quill and its gripper collide with the table and the box (the
  arm of every shipped world passes through everything);
- ``scene``: the arm with one free box (:class:`~scara_mj.model.mjcf.SceneObject`: a free joint
  and a mass, moved by gravity, the table and the quill), built by ``World.scene_model``, which
  switches those contacts on;
- ``plan``: down beside the box, a straight push along the table, a short step back (so the
  gripper lets go of the box's face before it lifts), up;
- ``keeps_qpos_full = True``: the log records the box's pose too, so ``scara-mj render`` films it;
- ``meta`` / ``from_meta``: the box and the push are written into the log, to rebuild the scene
  for the video; ``results`` / ``metrics``: where the box ended.

Run it (a short simulation and a small GIF)::

    python examples/push_box/push_box.py --out runs/push_box

or as any scenario: ``scara-mj simulate examples/push_box/push_box.toml --out runs/push_box``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from scara_mj.control.trajectory import CartesianLine, Hold, PlanError, Quintic, Trajectory, min_duration
from scara_mj.model.kinematics import OutOfReachError, inverse_kinematics
from scara_mj.model.mjcf import SceneObject
from scara_mj.schema import Field
from scara_mj.sim.worlds import World

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "push_box.toml"

KEYS = {
    "box": Field("xy", required=True, unit="m", doc="where the box stands on the table at the start"),
    "half_size": Field("vec3pos", default=(0.025, 0.025, 0.02), unit="m", doc="the box's half extents"),
    "mass": Field("pos", default=0.05, unit="kg", doc="the box's mass"),
    "start": Field("xy", required=True, unit="m", doc="where the tool comes down, beside the box"),
    "end": Field("xy", required=True, unit="m", doc="where the push ends (the tool's point)"),
    "height": Field(
        "pos",
        default=0.012,
        unit="m",
        doc="the tool point's height during the push (low: pushed higher than mu times its half width, a box tips)",
    ),
    "duration": Field("pos", default=1.5, unit="s", doc="the push's duration (a rest-to-rest straight line)"),
    "clearance": Field("pos", default=0.06, unit="m", doc="the tool starts and ends this far above its push height"),
}
_VELOCITY, _ACCELERATION = (2.0, 2.0, 0.5), (8.0, 8.0, 2.0)
_BACK_OFF = 0.01  # m the tool steps back along the push before it lifts


class PushBoxWorld(World):
    """The tool pushes a free box from ``start`` to ``end`` (see the module's docstring)."""

    name = "push_box"
    keys = KEYS
    needs_scene = True
    keeps_qpos_full = True
    contacts = ("quill",)
    settle_time = 0.3
    doc = "the tool pushes a free box across the table (the quill collides)"

    def __init__(self, params, box, start, end, half_size=(0.025, 0.025, 0.02), mass=0.05, height=0.012,
                 duration=1.5, clearance=0.06):  # fmt: skip
        self.params = params
        self.box, self.start, self.end = (np.asarray(v, float) for v in (box, start, end))
        self.half_size, self.mass = tuple(float(h) for h in half_size), float(mass)
        self.height, self.duration, self.clearance = float(height), float(duration), float(clearance)
        self._plan = None

    @classmethod
    def from_scenario(cls, sc):
        """The world of a scenario's ``[world]`` table (its keys checked against ``KEYS``)."""
        w = {k: v for k, v in sc.world.items() if k in KEYS}
        world = cls(sc.params, **w)
        world.plan()  # every point checked for reach now
        return world

    @classmethod
    def from_meta(cls, meta, params):
        """The world again from what :meth:`meta` wrote into a log (to render it)."""
        return cls(params, **meta["push_box"])

    def with_params(self, params):
        """The same box and push on other parameters."""
        return PushBoxWorld(params, **self._table())

    def _table(self) -> dict:
        return {
            "box": self.box.tolist(), "start": self.start.tolist(), "end": self.end.tolist(),
            "half_size": list(self.half_size), "mass": self.mass, "height": self.height,
            "duration": self.duration, "clearance": self.clearance,
        }  # fmt: skip

    @property
    def direction(self) -> np.ndarray:
        """The push's unit direction on the table, (2,)."""
        d = self.end - self.start
        return d / np.linalg.norm(d)

    def _ik(self, point, name, **kw):
        try:
            return inverse_kinematics(self.params, point, **kw)
        except OutOfReachError as e:
            raise PlanError(f"[world] {name}: {e}") from None

    @property
    def q0(self):
        return self._ik([*self.start, self.height + self.clearance], "start, height + clearance")

    def plan(self) -> Trajectory:
        """Down to the push height, the straight push, a step back, up, and a short hold."""
        if self._plan is None:
            p, z = self.params, self.height
            q_top = self.q0
            q_down = self._ik([*self.start, z], "start, height")
            push = CartesianLine(p, q_down, [*self.end, z], self.duration, label="push")
            back = CartesianLine(p, push.qf, [*(self.end - _BACK_OFF * self.direction), z], 0.3, label="back off")
            q_up = self._ik([*back.p1[:2], z + self.clearance], "end, height + clearance", elbow=back.elbow)
            timed = dict(v_max=_VELOCITY, a_max=_ACCELERATION, torque_fraction=0.5)
            segs = [
                Quintic(q_top, q_down, min_duration(p, q_top, q_down, **timed), label="descend"),
                push,
                back,
                Quintic(back.qf, q_up, min_duration(p, back.qf, q_up, **timed), label="lift"),
                Hold(q_up, 0.2, label="settle"),
            ]
            plan = Trajectory(segs)
            plan.check_ranges(p)
            self._plan = plan
        return self._plan

    def push_end_time(self) -> float:
        """When the push ends (s from the plan's start): the tool then stands at ``end``."""
        t = 0.0
        for seg in self.plan().segments:
            t += seg.duration
            if seg.label == "push":
                return t
        raise AssertionError("the plan has a push")

    def scene(self, physics_rate, integrator):
        """The arm (its quill colliding) and the box, standing on the table."""
        box = SceneObject("box", (*self.box, self.half_size[2]), self.half_size, self.mass)
        return self.scene_model(physics_rate, integrator, objects=(box,))

    def meta(self, plan) -> dict:
        """The box and the push (:meth:`from_meta` rebuilds the scene from them)."""
        return {"world": self.name, "push_box": self._table()}

    def results(self, plant, events) -> dict:
        """Where the box ended (its centre, m, and its yaw, rad)."""
        qpos = plant.qpos_full()
        x, y, z, w, qx, qy, qz = qpos[3:10]  # the arm's 3 coordinates, then the box's free joint
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        return {"box_final": [float(x), float(y), float(z)], "box_final_yaw": float(yaw)}

    def metrics(self, log) -> dict:
        """How far the box moved on the table (m), and how much of it along the push."""
        box = np.asarray(log.meta["box_final"][:2]) - self.box
        return {"box_moved_m": float(np.linalg.norm(box)), "box_moved_along_push_m": float(box @ self.direction)}

    def describe(self):
        """The push."""
        return f"push a box {1e3 * float(np.linalg.norm(self.end - self.start)):.0f} mm"


def main(argv=None) -> int:
    """Run the scenario beside this file, print where the box went, render a small GIF."""
    import argparse

    from scara_mj import VideoOptions, load_scenario, render_log, run
    from scara_mj.outputs.render import describe_written
    from scara_mj.sim.scenario import scenario_metrics

    ap = argparse.ArgumentParser(description="the tool pushes a box across the table")
    ap.add_argument("--out", type=Path, default=Path("runs/push_box"), help="folder for the log and the GIF")
    args = ap.parse_args(argv)
    sc = load_scenario(SCENARIO)
    log = run(sc)
    m = scenario_metrics(sc, log)
    print(f"box moved {1e3 * m['box_moved_m']:.1f} mm ({1e3 * m['box_moved_along_push_m']:.1f} mm along the push)")
    args.out.mkdir(parents=True, exist_ok=True)
    log.save_npz(args.out / "log.npz")
    small = VideoOptions(width=320, height=240, fps=10.0, gif_stride=1, gif_scale=1)
    info = render_log(log, None, gif=args.out / "push_box.gif", options=small)
    print("\n".join(describe_written(info)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
