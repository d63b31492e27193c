"""The declared extension points (issue 21): a controller using every hook, a plant that is
not MuJoCo, a world and a trajectory type of one's own added from outside the package, an
out-of-tree plug-in package found through its entry points with its own compiled law, and
what a plug-in author hit, each as the author meets it (the console script where it is one)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from scara_mj.control import Controller
from scara_mj.control.controllers.base import ModelChange
from scara_mj.control.trajectory import Hold, Trajectory
from scara_mj.control.trajectory_types import TRAJECTORY_TYPES
from scara_mj.model.kinematics import tool_position
from scara_mj.model.params import preset
from scara_mj.scenarios import scenario_path
from scara_mj.sim.core import Simulation
from scara_mj.sim.scenario import load_scenario, run, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "scara_mj_plugin_example"
SCRIPT = Path(sys.executable).with_name("scara-mj")
P = preset("paper")


def scara(*argv, cwd=None, env=None, timeout=600):
    exe = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "scara_mj.apps.cli"]
    return subprocess.run([*exe, *map(str, argv)], capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)


@pytest.fixture(scope="module")
def example():
    """The example plug-in's modules, importable (as a user's own code beside a script)."""
    sys.path.insert(0, str(EXAMPLE))
    try:
        import scara_plugin_example

        yield scara_plugin_example
    finally:
        sys.path.remove(str(EXAMPLE))


ONE_BOX = {
    "name": "one_box",
    "world": {
        "type": "pick_and_place",
        "q0": [0.0, 1.3, 0.0],
        "dwell": 0.1,
        "objects": [{"name": "box", "pick": [0.22, -0.05], "place": [0.15, 0.15], "mass": 0.08}],
    },
    "sim": {"integrator": "implicitfast"},
}


# ---- 1. every hook, and the plug-in's compiled law ---------------------------------------------
def test_a_controller_using_every_hook_in_both_engines(example):
    sc = scenario_from_dict(ONE_BOX)
    logs, ctrls = {}, {}
    for engine in ("python", "compiled"):
        c = example.FeedforwardPD()
        changes = []
        c.update_model = lambda model, change=None, c=c, changes=changes: (
            changes.append((change, model.payload_mass, c.model is model)),
            type(c).update_model(c, model, change),
        )
        logs[engine] = run(sc, controller=c, engine=engine)
        ctrls[engine] = (c, changes)
        assert logs[engine].meta["engine"] == engine
    a, b = logs["python"], logs["compiled"]
    assert np.abs(a.q - b.q).max() <= 1e-11  # the kernel against its Python reference
    assert np.abs(a.tau - b.tau).max() <= 1e-8
    for engine, (c, changes) in ctrls.items():
        plan = sc_plan_end(sc)
        np.testing.assert_allclose(c.goal, plan, atol=1e-12)  # set_goal: the plan's end
        kinds = [(ch.kind, ch.object, m, same) for ch, m, same in changes]
        assert kinds == [("grasp", "box", 0.08, True), ("release", "box", 0.0, True)]  # update_model: told what
        assert all(isinstance(ch, ModelChange) for ch, *_ in changes)
        log = logs[engine]
        for name in ("steps", "model_changes", "max_error"):
            assert name in log.diagnostics  # diagnostics logged by both engines
        assert log.diagnostics["steps"][-1] == len(log.t) and log.diagnostics["model_changes"][-1] == 2
    assert ctrls["compiled"][0].compiled_runs == 1 and ctrls["python"][0].compiled_runs == 0
    # the same diagnostic from numpy and from the kernel: equal to the last bits that matter
    np.testing.assert_allclose(a.diagnostics["max_error"], b.diagnostics["max_error"], rtol=1e-9, atol=1e-15)
    assert max(o["placement_error_m"] for o in a.meta["objects"]) < 0.005


def sc_plan_end(sc):
    from scara_mj.sim.scenario import scenario_world

    plan = scenario_world(sc).plan()
    return plan.sample(plan.duration)[0]


def test_observe_reaches_a_controller_on_a_plant_with_sensors(example):
    from scara_mj.model.drives import pololu_37d_drives, with_drives
    from scara_mj.sim.plants import MotorPlant

    drives = pololu_37d_drives()
    pm = with_drives(P, drives)
    c = example.FeedforwardPD(kp=0.0, kd=0.0, feedforward=False)
    log = Simulation(
        pm, c, Trajectory([Hold([0.0, 0.5, 0.05], 0.02)]), plant=MotorPlant(pm, drives), duration=0.02
    ).run()
    assert c.sensors_seen == len(log.t) == 20 and log.meta["engine"] == "python"


def test_a_plugin_law_is_refused_by_field_when_it_cannot_run(example):
    from scara_mj.control.plugin_law import PluginLaw

    c = example.FeedforwardPD()
    traj = Trajectory([Hold([0.0, 0.5, 0.05], 0.05)])
    for bad, pattern in (
        (lambda law: PluginLaw(lambda *a: 0, law.constants, law.params, law.state), "must be a numba"),
        (
            lambda law: PluginLaw(law.kernel, law.constants, list(law.params), law.state),
            "PluginLaw.params must be a 1-D C-contiguous float64",
        ),
        (
            lambda law: PluginLaw(law.kernel, law.constants[:5].copy(), law.params, law.state),
            r"constants has shape \(5,\)",
        ),
        (lambda law: PluginLaw(law.kernel, law.constants, np.full(7, np.nan), law.state), "must write 3 finite forces"),
    ):
        c2 = example.FeedforwardPD()
        orig = type(c2).compiled_law
        c2.compiled_law = lambda c2=c2, bad=bad, orig=orig: bad(orig(c2))
        with pytest.raises(ValueError, match=pattern):
            Simulation(P, c2, traj, engine="compiled").run()
    assert Simulation(P, c, traj, engine="compiled").run().meta["engine"] == "compiled"


# ---- 2. a plant that is not MuJoCo --------------------------------------------------------------
class UnitMasses:
    """A plant of three free unit masses (qdd = u), written without the base class: the
    closed form under a constant force is q0 + qd0 t + u t^2 / 2."""

    kind = "unit_masses"

    def __init__(self, params):
        self.params = params

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)):
        self.q, self.qd, self.t = np.array(q0, float), np.array(qd0, float), 0.0

    def step(self, u, dt):
        self.q = self.q + self.qd * dt + 0.5 * np.asarray(u) * dt * dt
        self.qd = self.qd + np.asarray(u) * dt
        self.t += dt

    @property
    def time(self):
        return self.t

    def state(self):
        return self.q.copy(), self.qd.copy()

    def tool(self):
        return tool_position(self.params, self.q)


class Push(Controller):
    def __call__(self, t, q, qd, ref):
        return np.array([0.5, -0.25, 1.0])


def test_a_plant_that_is_not_mujoco():
    sim = Simulation(
        P, Push(), Trajectory([Hold([0.1, 0.2, 0.05], 0.3)]), plant=UnitMasses(P), duration=0.3, control_rate=100.0
    )
    log = sim.run()
    t = log.t[-1] + 0.01
    np.testing.assert_allclose(
        sim.state[0], [0.1, 0.2, 0.05] + 0.5 * np.array([0.5, -0.25, 1.0]) * t * t, rtol=0, atol=1e-13
    )
    assert log.meta["plant"] == "unit_masses" and log.meta["engine"] == "python"
    np.testing.assert_allclose(log.tool[5], tool_position(P, log.q[5]), atol=1e-15)
    with pytest.raises(ValueError, match="offers the compiled engine no MuJoCo arm"):
        Simulation(
            P,
            "pd",
            Trajectory([Hold([0.1, 0.2, 0.05], 0.1)]),
            plant=UnitMasses(P),
            engine="compiled",
            control_rate=100.0,
        ).run()
    with pytest.raises(ValueError, match="plant object: needs params and reset, step, state, tool"):
        Simulation(P, "pd", None, q0=[0, 0, 0], plant=object())


# ---- 3. a world and a trajectory type of one's own ---------------------------------------------
def _imports(module_file: Path) -> set[str]:
    tree = ast.parse(module_file.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            out.add((node.module or "").split(".")[-1])
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[-1] for a in node.names)
    return out


def test_the_scenario_rooms_demo_cli_know_no_world_by_name():
    pkg = ROOT / "scara_mj"
    rooms = sorted((pkg / "sim" / "scenario").glob("*.py"))
    assert len(rooms) >= 8  # the scenario's modules are where they are looked for
    for f in (
        *rooms,
        pkg / "sim" / "runner.py",
        pkg / "apps" / "demo.py",
        *sorted((pkg / "apps" / "cli").glob("*.py")),
    ):
        imported = _imports(f)
        assert not imported & {"pickplace", "inspection", "PickPlaceWorld", "InspectionWorld"}, f
        assert "is_pick_and_place" not in f.read_text(), f


def test_the_inspection_world_runs_renders_and_is_judged(tmp_path):
    out = tmp_path / "insp"
    r = scara("simulate", "inspection", "--out", out, "--video", "--size", "160x128", "--fps", "5", "--no-progress")
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["verdict"]["passed"] and len(m["probes"]) == 4 and m["max_probe_distance_m"] < 1e-3
    for p in m["probes"]:  # independent truth: the logged tool at the probe's step
        assert p["ok"] and p["distance_m"] <= 1e-3
    r = scara("render", out / "log.npz", "--out", tmp_path / "again.mp4", "--size", "160x128", "--fps", "5")
    assert r.returncode == 0, r.stderr


WORLD = textwrap.dedent('''
    """A world of one's own, beside its scenario: the tool holds still over a marker."""
    import numpy as np
    from scara_mj.control.trajectory import Hold, Trajectory
    from scara_mj.model.mjcf import ScenePad, build_model
    from scara_mj.schema import Field
    from scara_mj.sim.worlds import World

    class MarkerWorld(World):
        name = "marker"
        keys = {"q0": Field("vec3", required=True), "hold": Field("pos", default=0.5)}

        def __init__(self, params, q0, hold):
            self.params, self._q0, self.hold = params, np.asarray(q0, float), hold

        @classmethod
        def from_scenario(cls, sc):
            return cls(sc.params, sc.world["q0"], sc.world.get("hold", 0.5))

        @classmethod
        def from_meta(cls, meta, params):
            return cls(params, meta["q0"], 0.5)

        @property
        def q0(self):
            return self._q0

        def plan(self):
            return Trajectory([Hold(self._q0, self.hold)])

        def scene(self, physics_rate, integrator):
            return build_model(self.params, timestep=1.0 / physics_rate, integrator=integrator,
                               pads=(ScenePad("marker", (0.2, 0.1), radius=0.01, rgba=(1, 0, 0, 1)),))

        def meta(self, plan):
            return {"world": self.name, "q0": self._q0.tolist()}

        def verdict(self, metrics):
            ok = max(metrics["final_error_rad_rad_m"]) < 1e-3
            return {"passed": ok, "text": f"marker: {'PASS' if ok else 'FAIL'}"}
''')


def test_a_world_of_ones_own_beside_its_scenario_runs_and_renders(tmp_path):
    (tmp_path / "my_world.py").write_text(WORLD)
    (tmp_path / "marker.toml").write_text('[world]\ntype = "my_world:MarkerWorld"\nq0 = [0.3, 0.9, 0.05]\n')
    r = scara(
        "simulate",
        "marker.toml",
        "--out",
        "run",
        "--video",
        "--size",
        "160x128",
        "--fps",
        "5",
        "--no-progress",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert "marker: PASS" in r.stdout
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = scara(
        "render", tmp_path / "run" / "log.npz", "--out", "v.mp4", "--size", "160x128", "--fps", "5", cwd=elsewhere
    )  # the world is found where the scenario was
    assert r.returncode == 0, r.stderr


def test_a_trajectory_type_registered_from_outside(example, tmp_path):
    from scara_mj.control.trajectory_types import register_trajectory_type

    t = example.CIRCLE
    register_trajectory_type("my_circle", t.keys, t.build, doc=t.doc)
    try:
        sc = scenario_from_dict(
            {
                "controller": {"name": "computed_torque"},
                "trajectory": {"type": "my_circle", "q0": [0.0, 1.3, 0.05], "centre": [0.13, 0.14], "duration": 2.0},
            }
        )
        log = run(sc)
        ref = np.array([tool_position(P, q) for q in log.q_ref])
        centre = np.array([0.13, 0.14])
        r = np.hypot(*(ref[:, :2] - centre).T)
        assert np.ptp(r) < 1e-9 and np.ptp(ref[:, 2]) < 1e-12  # the reference is on its circle
        assert np.ptp(np.unwrap(np.arctan2(*(ref[:, 1::-1] - centre[::-1]).T))) > 6.28  # once around
        assert np.abs(log.tool - ref).max() < 1e-4  # and tracked
    finally:
        TRAJECTORY_TYPES.pop("my_circle")


def test_the_out_of_tree_plugin_package_is_found_through_its_entry_points(tmp_path):
    target = tmp_path / "site"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(EXAMPLE),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    env = dict(__import__("os").environ, PYTHONPATH=str(target))
    r = scara("list", env=env)
    assert (
        r.returncode == 0
        and "pd_feedforward" in r.stdout
        and "scara_plugin_example.controller:FeedforwardPD" in r.stdout
    )
    scen = EXAMPLE / "scenarios" / "feedforward_circle.toml"
    logs = {}
    for engine in ("compiled", "python"):
        r = scara("simulate", scen, "--out", tmp_path / engine, "--engine", engine, "--no-progress", env=env)
        assert r.returncode == 0, r.stderr
        assert f"loop engine: {engine}" in r.stdout
        logs[engine] = np.load(tmp_path / engine / "log.npz")
    assert np.abs(logs["compiled"]["q"] - logs["python"]["q"]).max() <= 1e-11


# ---- 4. what a plug-in author hit ---------------------------------------------------------------
KWARGS_CTRL = textwrap.dedent('''
    import numpy as np
    from scara_mj.control import Controller

    class Kw(Controller):
        settings_schema = {"feedforward": "bool", "kp": "numbers3", "gain": "number"}
        def __init__(self, **kw):
            self.kw = kw
        def __call__(self, t, q, qd, ref):
            return np.zeros(3)

    class Arr(Controller):
        def __init__(self, kp: np.ndarray = None):
            self.kp = kp
        def __call__(self, t, q, qd, ref):
            return np.zeros(3)

    from scara_mj.control.controllers.pd import PDGravityController

    class NoisyPD(PDGravityController):
        """A built-in with diagnostics of its own: they must be logged (so: the Python step)."""
        def diagnostics(self):
            return {"error_norm": float(np.linalg.norm(self.z))}

    class ArrayDiag(PDGravityController):
        def diagnostics(self):
            return {"bad": np.zeros(3)} if getattr(self, "n", 0) > 20 else {}
        def __call__(self, t, q, qd, ref):
            self.n = getattr(self, "n", 0) + 1
            return super().__call__(t, q, qd, ref)

    class StringDiag(PDGravityController):
        def diagnostics(self):
            return {"mode": "fast"}

    class RaisingDiag(PDGravityController):
        def diagnostics(self):
            raise RuntimeError("sensor offline")

    from scara_mj.control.controllers.sdre import SDREController

    class ForgetfulSDRE(SDREController):
        """Overrides update_model without calling the base class."""
        def update_model(self, model, change=None):
            self.seen = getattr(self, "seen", 0) + 1
''')


def _scenario(tmp_path, controller, settings="", kind="hold"):
    (tmp_path / "my_ctrls.py").write_text(KWARGS_CTRL)
    traj = (
        '[trajectory]\ntype = "hold"\ntarget = [0.2, 0.4, 0.05]\nduration = 0.05\n'
        if kind == "hold"
        else '[world]\ntype = "pick_and_place"\nq0 = [0.0, 1.3, 0.0]\ndwell = 0.1\n[[world.objects]]\nname = "box"\n'
        'pick = [0.22, -0.05]\nplace = [0.15, 0.15]\nmass = 0.1\n[sim]\nintegrator = "implicitfast"\n'
    )
    f = tmp_path / "s.toml"
    f.write_text(
        f'[controller]\nname = "my_ctrls:{controller}"\n'
        + (f"[controller.settings]\n{settings}\n" if settings else "")
        + traj
    )
    return f


def _err(r):
    lines = r.stderr.strip().splitlines()
    assert r.returncode in (1, 2) and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_settings_schema_holds_with_kwargs_constructors(tmp_path):
    e = _err(scara("simulate", _scenario(tmp_path, "Kw", 'feedforward = "no"'), "--out", tmp_path / "o"))
    assert "setting feedforward = 'no': expected true or false" in e
    e = _err(scara("simulate", _scenario(tmp_path, "Kw", "colour = 1"), "--out", tmp_path / "o"))
    assert "unknown setting(s) 'colour'; allowed: feedforward, gain, kp" in e
    e = _err(scara("simulate", _scenario(tmp_path, "Kw", "kp = [1.0, 2.0]"), "--out", tmp_path / "o"))
    assert "setting kp = [1.0, 2.0]: expected a finite number or a list of 3 finite numbers, got 2 numbers" in e
    e = _err(scara("simulate", _scenario(tmp_path, "Arr", 'kp = "x"'), "--out", tmp_path / "o"))
    # an np.ndarray annotation
    assert "setting kp = 'x': expected a finite number or a non-empty list of finite numbers" in e
    e = _err(scara("simulate", _scenario(tmp_path, "PDNotThere"), "--out", tmp_path / "o"))
    assert "has no attribute 'PDNotThere'" in e


def test_a_module_beside_the_scenario_or_in_the_current_folder_is_found(tmp_path):
    f = _scenario(tmp_path, "NoisyPD")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = scara("simulate", f, "--out", tmp_path / "a", "--no-progress", cwd=elsewhere)  # beside the scenario
    assert r.returncode == 0, r.stderr
    other = tmp_path / "other"
    other.mkdir()
    (other / "s.toml").write_text(f.read_text())
    r = scara("simulate", other / "s.toml", "--out", tmp_path / "b", "--no-progress", cwd=tmp_path)  # in the cwd
    assert r.returncode == 0, r.stderr
    r = scara("simulate", other / "s.toml", "--out", tmp_path / "c", "--no-progress", cwd=elsewhere)  # in neither
    assert "no module 'my_ctrls' on sys.path, nor in" in _err(r)


def test_a_builtin_subclass_with_its_own_diagnostics_logs_them(tmp_path):
    out = tmp_path / "o"
    r = scara("simulate", _scenario(tmp_path, "NoisyPD"), "--out", out, "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "loop engine: python" in r.stdout  # not dropped by the compiled loop
    log = np.load(out / "log.npz")
    assert "diag_error_norm" in log.files and np.all(np.isfinite(log["diag_error_norm"]))
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    assert "error_norm" in header
    m = json.loads((out / "metrics.json").read_text())
    assert "diag_error_norm_final" in m


@pytest.mark.parametrize(
    "ctrl,needle",
    [
        ("ArrayDiag", "diagnostic 'bad' = array"),
        ("StringDiag", "diagnostic 'mode' = 'fast'"),
        ("RaisingDiag", "diagnostics() failed at t = 0.0000 s: RuntimeError: sensor offline"),
    ],
)
def test_bad_diagnostics_are_one_line_naming_controller_and_key(tmp_path, ctrl, needle):
    out = tmp_path / "o"
    e = _err(scara("simulate", _scenario(tmp_path, ctrl), "--out", out, "--no-progress"))
    assert f"controller {ctrl!r}" in e and needle in e
    if ctrl == "ArrayDiag":  # failed at step 20: the 20 steps before it are kept
        assert "partial log in" in e and len(np.load(out / "log.npz")["t"]) == 20


def test_an_update_model_override_without_super_keeps_the_model_current(tmp_path):
    out = tmp_path / "o"
    r = scara("simulate", _scenario(tmp_path, "ForgetfulSDRE", kind="pick"), "--out", out, "--no-progress")
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["objects"][0]["placed"] and m["objects"][0]["placement_error_m"] < 1e-3
    # and from Python: the model the law uses is the one with the box, whatever the override did
    sys.path.insert(0, str(tmp_path))
    try:
        import my_ctrls

        c = my_ctrls.ForgetfulSDRE()
        sc = load_scenario(_scenario(tmp_path, "ForgetfulSDRE", kind="pick"))
        seen = []
        orig = c.take_model
        c.take_model = lambda model, change=None: (
            orig(model, change),
            seen.append((c.model.payload_mass, c.payload_mass, c.seen)),
        )
        run(sc, controller=c)
        assert seen == [(0.1, 0.1, 1), (0.0, 0.0, 2)]
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("my_ctrls", None)


def test_a_class_is_accepted_where_a_controller_is(tmp_path):
    from scara_mj.control.controllers.pd import PDGravityController

    sc = load_scenario(scenario_path("paper_fixed_point"))
    log = run(sc, controller=PDGravityController, duration=0.05)
    assert log.meta["controller"] == "pd" and len(log.t) == 50
    log = Simulation(P, PDGravityController, Trajectory([Hold([0.1, 0.2, 0.05], 0.02)])).run()
    assert log.meta["controller"] == "pd"


def test_the_compiled_engine_is_the_reference_law_to_1e11_rad_for_every_builtin():
    """The split of the core kept the engines' agreement (the earlier tests' rule)."""
    sc = load_scenario(scenario_path("paper_path"))
    for name in ("pd", "computed_torque", "lqr", "sdre"):
        a = run(sc.with_controller(name), engine="python", duration=0.5)
        b = run(sc.with_controller(name), engine="compiled", duration=0.5)
        assert b.meta["engine"] == "compiled"
        assert np.abs(a.q - b.q).max() <= 1e-11, name


def test_a_plugin_kernel_defined_without_a_file_compiles():
    # exec'd code (or any source numba finds no cache locator for) cannot be cached: the
    # kernel must still compile, uncached, instead of failing at decoration.
    src = (
        "from scara_mj import plugin_kernel\n"
        "@plugin_kernel\n"
        "def k(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u):\n"
        "    for i in range(3):\n"
        "        u[i] = params[i] * (rq[i] - q[i])\n"
        "    return 0\n"
    )
    ns: dict = {}
    exec(compile(src, "<no file>", "exec"), ns)
    u = np.zeros(3)
    z3 = np.zeros(3)
    rc = ns["k"](
        0.0, 1e-3, z3, z3, np.array([1.0, 2.0, 3.0]), z3, z3, np.zeros(1), np.array([2.0, 2.0, 2.0]), np.zeros(1), u
    )
    assert rc == 0 and np.allclose(u, [2.0, 4.0, 6.0], rtol=0, atol=0)
