"""Scenarios as pure data (the runner, :mod:`scara_mj.sim.runner`, runs them): TOML files that fix parameters, controller, trajectory and simulation.

Layout (every table but ``[trajectory]`` optional)::

    name = "paper_fixed_point"
    description = "..."

    [params]                 # a preset and/or any ScaraParams field
    preset = "paper"

    [controller]
    name = "sdre"            # built-in, entry point, or "package.module:Class"
    [controller.settings]    # keyword arguments of the controller
    q_weights = [9.0, 9.0, 1e4]

    [trajectory]
    type = "hold"            # hold | quintic | via | cartesian | fourier | time_optimal | pick_and_place
    ...                      # see TRAJECTORY_KEYS

    [sim]
    duration = 3.0           # s (default: trajectory end + 0.5 s)
    control_rate = 1000.0    # Hz
    physics_rate = 2000.0    # Hz, integer multiple of control_rate
    integrator = "RK4"
    plant = "mujoco"         # or "analytic"
    noise_std = [0, 0, 0]    # measured-position noise (rad, rad, m)
    velocity_noise_std = [0, 0, 0]
    delay_steps = 0
    seed = 0
    sleep = false            # MuJoCo sleeping: resting objects leave the solver (not with RK4)
    engine = "auto"          # auto | python | compiled (see scara_mj.sim.core)

An unknown key, a wrong type or a value out of range raises ``ValueError`` naming the
file, the table and the key, before anything runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..control.controllers import make_controller
from ..control.excitation import FourierExcitation
from ..control.time_optimal import DriveLimits, timed_legs
from ..control.trajectory import CartesianLine, Hold, PlanError, Quintic, Trajectory, via_path
from ..model.kinematics import OutOfReachError, inverse_kinematics, tool_position
from ..model.params import ScaraParams, joint_position, read_toml
from .core import ENGINES, check_rates
from .plants import PLANTS
from ..scenarios import SCENARIO_DIR

__all__ = ["Scenario", "ScenarioError", "SimSettings", "load_scenario", "scenario_from_dict", "scenario_controller",
           "scenario_trajectory", "TRAJECTORY_KEYS"]

TRAJECTORY_TYPES = ("hold", "quintic", "via", "cartesian", "fourier", "time_optimal", "pick_and_place")

#: Keys of the drive limits, shared by the time_optimal and pick_and_place types.
_LIMIT_KEYS = {"velocity_limits": ("vec3pos", False), "acceleration_limits": ("vec3pos", False),
               "margin": ("pos", False)}       # DriveLimits.KEYS, read by DriveLimits.from_table

# key -> (kind, required)
TRAJECTORY_KEYS: dict[str, dict[str, tuple[str, bool]]] = {
    "hold": {"target": ("vec3", True), "q0": ("vec3", False), "duration": ("pos", True)},
    "quintic": {"q0": ("vec3", True), "qf": ("vec3", True), "duration": ("pos", True),
                "v0": ("vec3", False), "vf": ("vec3", False), "a0": ("vec3", False), "af": ("vec3", False)},
    "via": {"points": ("vec3list", True), "durations": ("poslist", True)},
    "cartesian": {"q0": ("vec3", True), "points": ("vec3list", True), "durations": ("poslist", True)},
    "fourier": {"q0": ("vec3", True), "a": ("rows3", True), "b": ("rows3", True), "period": ("pos", True),
                "cycles": ("count", False), "multiples": ("ints3", False)},
    "time_optimal": {"q0": ("vec3", True), "points": ("vec3list", True), "space": ("str", False),
                     "blend": ("unit", False), "timing": ("str", False), "lift": ("nonneg", False), **_LIMIT_KEYS},
    "pick_and_place": {"q0": ("vec3", False), "objects": ("tablelist", True), "timing": ("str", False),
                       **_LIMIT_KEYS,
                       "clearance": ("pos", False), "dwell": ("nonneg", False),
                       "payload_known": ("bool", False), "grasp_tolerance": ("pos", False),
                       "object_mass": ("pos", False), "object_half_size": ("vec3", False)},
}

SIM_KEYS = {"duration": "pos", "control_rate": "pos", "physics_rate": "pos", "integrator": "str",
            "plant": "str", "noise_std": "vec3nonneg", "velocity_noise_std": "vec3nonneg",
            "delay_steps": "int", "seed": "int", "sleep": "bool", "engine": "str"}


def _check(where: str, key: str, value: Any, kind: str):
    label = f"{where} {key} = {value!r}"
    if kind == "str":
        if not isinstance(value, str):
            raise ValueError(f"{label}: expected a string")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"{label}: expected true or false")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{label}: expected an integer")
        if value < 0:
            raise ValueError(f"{label}: must be >= 0")
        return value
    if kind in ("pos", "nonneg"):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{label}: expected a finite number")
        if kind == "pos" and value <= 0:
            raise ValueError(f"{label}: must be > 0")
        if kind == "nonneg" and value < 0:
            raise ValueError(f"{label}: must be >= 0")
        return float(value)
    if kind == "unit":
        x = _check(where, key, value, "nonneg")
        if x > 1:
            raise ValueError(f"{label}: must lie in [0, 1]")
        return x
    if kind in ("vec3", "vec3nonneg", "vec3pos"):
        if (not isinstance(value, list) or len(value) != 3
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
            raise ValueError(f"{label}: expected a list of 3 finite numbers")
        if kind == "vec3nonneg" and any(v < 0 for v in value):
            raise ValueError(f"{label}: entries must be >= 0")
        if kind == "vec3pos" and any(v <= 0 for v in value):
            raise ValueError(f"{label}: entries must be > 0")
        return [float(v) for v in value]
    if kind == "vec3list":
        if not isinstance(value, list) or not value:
            raise ValueError(f"{label}: expected a non-empty list of [x, y, z] / [q1, q2, q3]")
        return [_check(where, f"{key}[{i}]", v, "vec3") for i, v in enumerate(value)]
    if kind == "poslist":
        if not isinstance(value, list) or not value:
            raise ValueError(f"{label}: expected a non-empty list of durations")
        return [_check(where, f"{key}[{i}]", v, "pos") for i, v in enumerate(value)]
    if kind == "ints3":
        if (not isinstance(value, list) or len(value) != 3
                or not all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 100 for v in value)):
            raise ValueError(f"{label}: expected 3 integers in [1, 100]")
        return list(value)
    if kind == "count":
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 1000:
            raise ValueError(f"{label}: expected an integer in [1, 1000]")
        return value
    if kind == "rows3":
        if (not isinstance(value, list) or len(value) != 3 or not all(isinstance(r, list) and r for r in value)
                or len({len(r) for r in value}) != 1):
            raise ValueError(f"{label}: expected 3 lists of the same length (one per joint)")
        return [[_check(where, f"{key}[{i}][{j}]", x, "real") for j, x in enumerate(r)] for i, r in enumerate(value)]
    if kind == "real":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{label}: expected a finite number")
        return float(value)
    if kind == "tablelist":
        if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
            raise ValueError(f"{label}: expected an array of tables ([[trajectory.objects]])")
        return value
    raise AssertionError(kind)


@dataclass(frozen=True)
class SimSettings:
    duration: float | None = None
    control_rate: float = 1000.0
    physics_rate: float = 2000.0
    integrator: str = "RK4"
    plant: str = "mujoco"
    noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    delay_steps: int = 0
    seed: int = 0
    sleep: bool = False
    engine: str = "auto"

    def __post_init__(self):
        if self.engine not in ENGINES:
            raise ValueError(f"[sim] engine = {self.engine!r}: choose one of {', '.join(ENGINES)}")
        if self.sleep and self.integrator == "RK4":
            raise ValueError("[sim] sleep = true: MuJoCo does not put bodies to sleep under RK4 "
                             "(seen with 4.0.1); choose integrator = 'implicitfast', 'implicit' or 'Euler'")
        if self.plant not in PLANTS:
            raise ValueError(f"[sim] plant = {self.plant!r}: choose one of {', '.join(PLANTS)}")
        if self.integrator not in ("RK4", "Euler", "implicit", "implicitfast"):
            raise ValueError(f"[sim] integrator = {self.integrator!r}: choose RK4, Euler, implicit or implicitfast")
        if not 1.0 <= self.control_rate <= 1e5:
            raise ValueError(f"[sim] control_rate = {self.control_rate}: must lie in [1, 1e5] Hz")
        check_rates(self.control_rate, self.physics_rate, where="[sim] ")
        if not 100.0 <= self.physics_rate <= 1e6:
            raise ValueError(f"[sim] physics_rate = {self.physics_rate}: must lie in [100, 1e6] Hz")
        if self.duration is not None and not 0 < self.duration <= 3600:
            raise ValueError(f"[sim] duration = {self.duration}: must lie in (0, 3600] s")


@dataclass(frozen=True)
class Scenario:
    name: str
    params: ScaraParams
    controller: str
    controller_settings: Mapping[str, Any]
    trajectory: Mapping[str, Any]
    sim: SimSettings
    description: str = ""
    source: str = "<dict>"
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def with_controller(self, name: str, settings: Mapping[str, Any] | None = None) -> "Scenario":
        """The scenario under another controller (default settings unless given), checked."""
        from dataclasses import replace

        sc = replace(self, controller=name, controller_settings=dict(settings or {}))
        scenario_controller(sc)
        return sc

    def with_params(self, params: ScaraParams) -> "Scenario":
        """The scenario on other parameters (``runner.check_scenario`` checks its plan against
        them before a run)."""
        from dataclasses import replace

        if not isinstance(params, ScaraParams):
            raise ValueError(f"{self.source}: params: expected ScaraParams, got {type(params).__name__}")
        return replace(self, params=params)

    def with_sim(self, **changes) -> "Scenario":
        """The scenario with ``[sim]`` settings changed (checked as when loading)."""
        from dataclasses import replace

        try:
            return replace(self, sim=replace(self.sim, **changes))
        except (TypeError, ValueError) as e:
            raise ValueError(f"{self.source}: {e}") from None

    @property
    def is_pick_and_place(self) -> bool:
        return self.trajectory["type"] == "pick_and_place"


def scenario_controller(sc: Scenario):
    """A new controller as the scenario's ``[controller]`` table asks for."""
    try:
        return make_controller(sc.controller, **dict(sc.controller_settings))
    except ValueError as e:
        raise ValueError(f"{sc.source}: [controller] {e}") from None


def scenario_trajectory(sc: Scenario) -> tuple[Trajectory, np.ndarray]:
    """(trajectory, q0) of a scenario that is not pick-and-place (that one is planned by
    its world, :mod:`scara_mj.sim.pickplace`); raises before anything runs."""
    tr = sc.trajectory
    kind = tr["type"]
    p = sc.params
    try:
        if kind == "hold":
            q0 = tr.get("q0", tr["target"])
            traj = Trajectory([Hold(tr["target"], tr["duration"], label="fixed point")])
        elif kind == "quintic":
            q0 = tr["q0"]
            z = [0.0, 0.0, 0.0]
            traj = Trajectory([Quintic(tr["q0"], tr["qf"], tr["duration"], v0=tr.get("v0", z),
                                       vf=tr.get("vf", z), a0=tr.get("a0", z), af=tr.get("af", z),
                                       label="quintic")])
        elif kind == "via":
            pts = tr["points"]
            q0 = pts[0]
            traj = Trajectory(via_path(pts, tr["durations"]))
        elif kind == "fourier":
            q0 = tr["q0"]
            traj = Trajectory([FourierExcitation(q0, tr["a"], tr["b"], tr["period"], tr.get("cycles", 1),
                                                 multiples=tuple(tr.get("multiples", (1, 1, 1))))])
        elif kind == "time_optimal":
            q0 = tr["q0"]
            traj = Trajectory(time_optimal_segments(p, tr))
        elif kind == "cartesian":
            q0 = tr["q0"]
            if len(tr["durations"]) != len(tr["points"]):
                raise PlanError(f"cartesian: {len(tr['points'])} points need as many durations, "
                                f"got {len(tr['durations'])}")
            segs, q = [], np.asarray(q0, float)
            for i, (pt, T) in enumerate(zip(tr["points"], tr["durations"])):
                seg = CartesianLine(p, q, pt, T, label=f"line[{i}]")
                segs.append(seg)
                q = seg.qf
            traj = Trajectory(segs)
        else:
            raise ValueError(f"{sc.source}: a pick_and_place scenario is planned by its world "
                             "(scara_mj.sim.pickplace.world_from_scenario)")
        traj.check_ranges(p)
        for j, (lo, hi) in enumerate(zip(p.lower, p.upper)):
            if not lo - 1e-12 <= q0[j] <= hi + 1e-12:
                raise PlanError(f"q0[{j}] = {q0[j]} outside the joint range [{lo:.4f}, {hi:.4f}]")
    except ValueError as e:             # PlanError, or a point refused by joint_position
        if str(e).startswith(sc.source):
            raise
        raise ValueError(f"{sc.source}: [trajectory] {e}") from None
    return traj, np.asarray(q0, float)


TIMINGS = ("time_optimal", "quintic")
SPACES = ("joint", "tool")


def _choice(tr, key, choices):
    v = tr.get(key, choices[0])
    if v not in choices:
        raise PlanError(f"{key} = {v!r}: choose one of {', '.join(choices)}")
    return v


def time_optimal_segments(p: ScaraParams, tr: Mapping[str, Any]) -> list:
    """Segments of a ``time_optimal`` trajectory: from q0 through ``points`` (joint via points,
    or tool points with ``space = "tool"``; with ``lift`` > 0 the path rises that far straight
    up from q0 and the points are passed that far above, then it comes straight down onto the
    last one), corners rounded by ``blend``, timed fastest under
    the drive limits (``timing = "quintic"``: the limit-scaled quintic on the same path); at
    rest at every corner if blend = 0, else where the path reverses."""
    space, timing, limits = _choice(tr, "space", SPACES), _choice(tr, "timing", TIMINGS), DriveLimits.from_table(tr)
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
    lift = tr.get("lift", 0.0)
    if lift > 0:
        # The usual retreat and approach: straight up from the start, straight down onto the
        # last point (the quill's d3 counts downwards, the tool's z upwards).
        up = np.array([0.0, 0.0, lift if space == "tool" else -lift])
        pts = [pts[0], pts[0] + up, *[x + up for x in pts[1:]], pts[-1]]
        names = [names[0], f"{names[0]} + lift", *[f"{n} + lift" for n in names[1:]], names[-1]]
    return timed_legs(p, pts, limits, blend=tr.get("blend", 0.0), space=space, q_start=q0, timing=timing,
                      label="time_optimal" if timing == "time_optimal" else "quintic", names=names)


class ScenarioError(ValueError):
    """A scenario that cannot run: one line naming the file, the table and the key."""


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>", *, default_name: str | None = None) -> Scenario:
    """A checked :class:`Scenario` from a mapping (a parsed TOML file); raises
    :class:`ScenarioError` naming ``source``, the table and the key. ``default_name``: the
    name when the data has none (default: the stem of ``source``)."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: a scenario is a table of tables, got {type(data).__name__}")
    try:
        return _scenario_from_dict(data, source, default_name)
    except ScenarioError:
        raise
    except ValueError as e:
        msg = " ".join(str(e).split())
        raise ScenarioError(msg if msg.startswith(source) else f"{source}: {msg}") from None


def _scenario_from_dict(data: Mapping[str, Any], source: str, default_name: str | None) -> Scenario:
    data = dict(data)
    top = {"name", "description", "params", "controller", "trajectory", "sim"}
    unknown = sorted(set(data) - top)
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(sorted(top))}")
    name = _check(source, "name", data.get("name", default_name or Path(source).stem), "str")
    desc = _check(source, "description", data.get("description", ""), "str")
    for t in ("params", "controller", "trajectory", "sim"):
        if t in data and not isinstance(data[t], dict):
            raise ValueError(f"{source}: [{t}] must be a table")
    try:
        params = ScaraParams.from_dict(data.get("params", {"preset": "paper"}), source=f"{source}: [params]")
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(source) else f"{source}: [params] {msg}") from None

    ctrl = dict(data.get("controller", {}))
    unknown = sorted(set(ctrl) - {"name", "settings"})
    if unknown:
        raise ValueError(f"{source}: [controller] unknown key(s) {', '.join(map(repr, unknown))}; allowed: name, settings")
    cname = _check(f"{source}: [controller]", "name", ctrl.get("name", "sdre"), "str")
    csettings = ctrl.get("settings", {})
    if not isinstance(csettings, dict):
        raise ValueError(f"{source}: [controller] settings must be a table")

    if "trajectory" not in data:
        raise ValueError(f"{source}: missing [trajectory] table")
    tr = dict(data["trajectory"])
    kind = tr.pop("type", None)
    if kind not in TRAJECTORY_TYPES:
        raise ValueError(f"{source}: [trajectory] type = {kind!r}: choose one of {', '.join(TRAJECTORY_TYPES)}")
    allowed = TRAJECTORY_KEYS[kind]
    unknown = sorted(set(tr) - set(allowed))
    if unknown:
        raise ValueError(f"{source}: [trajectory] unknown key(s) {', '.join(map(repr, unknown))} for type "
                         f"{kind!r}; allowed: {', '.join(allowed)}")
    for key, (k, required) in allowed.items():
        if key in tr:
            tr[key] = _check(f"{source}: [trajectory]", key, tr[key], k)
        elif required:
            raise ValueError(f"{source}: [trajectory] missing key {key!r} (type {kind!r})")
    tr["type"] = kind

    sim = dict(data.get("sim", {}))
    unknown = sorted(set(sim) - set(SIM_KEYS))
    if unknown:
        raise ValueError(f"{source}: [sim] unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(SIM_KEYS)}")
    sim = {k: _check(f"{source}: [sim]", k, v, SIM_KEYS[k]) for k, v in sim.items()}
    for k in ("noise_std", "velocity_noise_std"):
        if k in sim:
            sim[k] = tuple(sim[k])
    try:
        sim_settings = SimSettings(**sim)
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from None
    sc = Scenario(name=name, params=params, controller=cname, controller_settings=csettings,
                  trajectory=tr, sim=sim_settings, description=desc, source=source, raw=data)
    scenario_controller(sc)     # settings checked now, not when the run starts
    return sc


def load_scenario(path: str | Path) -> Scenario:
    """Load and check a scenario file; :class:`ScenarioError` on anything wrong with it."""
    try:
        data = read_toml(path, "scenario")
    except ValueError as e:
        raise ScenarioError(" ".join(str(e).split())) from None
    path = Path(path)
    # A shipped scenario is named by its name, not by a path inside site-packages.
    shipped = path.resolve().parent == SCENARIO_DIR and path.suffix == ".toml"
    return scenario_from_dict(data, source=f"shipped scenario {path.stem!r}" if shipped else str(path),
                              default_name=path.stem)
