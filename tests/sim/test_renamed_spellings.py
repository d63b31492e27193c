"""Names that say one thing, and the spellings of the version before that still work for one
release: each old spelling gives a DeprecationWarning naming the new one, and the same result
as the new spelling (logs compared bit for bit, values exactly)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from scara_mj import _deprecation
from scara_mj.apps import cli
from scara_mj.control.trajectory import Hold, Trajectory
from scara_mj.model.kinematics import tool_position
from scara_mj.model.params import ScaraParams
from scara_mj.schema import with_source
from scara_mj.sim import runner
from scara_mj.sim.core import Simulation
from scara_mj.sim.engine import Stepper
from scara_mj.sim.log import LOG_ARRAYS, Recorder, SimLog
from scara_mj.sim.plants import Plant, as_plant, make_plant
from scara_mj.sim.scenario import ScenarioError, SimSettings, load_scenario, scenario_from_dict
from scara_mj.sim.worlds import World, world_class

P = ScaraParams()

BARE = {
    "trajectory": {"type": "hold", "target": [0.1, 0.4, 0.05], "duration": 0.1},
    "controller": {"name": "pd"},
}


def _toml(sim: dict) -> str:
    lines = ['[controller]\nname = "pd"\n[trajectory]\ntype = "hold"\ntarget = [0.1, 0.4, 0.05]\nduration = 0.1\n[sim]']
    lines += [f"{k} = {json.dumps(v)}" for k, v in sim.items()]
    return "\n".join(lines) + "\n"


def _same_log(a: SimLog, b: SimLog) -> None:
    for k in LOG_ARRAYS:
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert (a.qpos_full is None) == (b.qpos_full is None)
    if a.qpos_full is not None:
        assert np.array_equal(a.qpos_full, b.qpos_full)


# ---- [sim] plant -> [sim] physics ------------------------------------------------------------
def test_an_old_sim_plant_key_runs_as_physics_and_says_the_new_spelling(tmp_path):
    old, new = tmp_path / "old.toml", tmp_path / "new.toml"
    old.write_text(_toml({"duration": 0.15, "plant": "analytic"}))
    new.write_text(_toml({"duration": 0.15, "physics": "analytic"}))
    with pytest.warns(DeprecationWarning) as seen:
        sc_old = load_scenario(old)
    ours = [w for w in seen if issubclass(w.category, DeprecationWarning)]
    assert [str(w.message) for w in ours] == [
        f"{old}: [sim] plant is deprecated: use [sim] physics (the same values; [plant] is the simulated robot)"
    ]
    assert ours[0].filename == __file__  # pointed at the caller's line, not the package's
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # the new spelling says nothing
        sc_new = load_scenario(new)
    assert sc_old.sim == sc_new.sim and sc_new.sim.physics == "analytic"
    _same_log(runner.run(sc_old), runner.run(sc_new))


def test_both_spellings_of_the_physics_key_are_refused_naming_them():
    with pytest.raises(
        ScenarioError, match=r"^x.toml: \[sim\] plant and \[sim\] physics both given: give \[sim\] physics only$"
    ):
        scenario_from_dict({**BARE, "sim": {"plant": "mujoco", "physics": "analytic"}}, source="x.toml")


def test_with_sim_plant_and_settings_plant_are_physics():
    sc = scenario_from_dict({**BARE, "sim": {"duration": 0.15}}, source="s.toml")
    with pytest.warns(
        DeprecationWarning, match=r"with_sim\(plant=\.\.\.\) is deprecated: use with_sim\(physics=\.\.\.\)"
    ):
        old = sc.with_sim(plant="analytic")
    assert old == sc.with_sim(physics="analytic")
    with pytest.warns(DeprecationWarning, match=r"^SimSettings.plant is deprecated: use SimSettings.physics$"):
        assert old.sim.plant == old.sim.physics == "analytic"
    assert SimSettings().physics == "mujoco"
    with pytest.raises(ValueError, match=r"\[sim\] physics = 'bullet': choose one of mujoco, analytic"):
        sc.with_sim(physics="bullet")


def test_the_runners_plant_keyword_is_physics():
    sc = scenario_from_dict({**BARE, "sim": {"duration": 0.15}}, source="s.toml")
    world = runner.check_scenario(sc, "analytic")
    with pytest.warns(
        DeprecationWarning, match=r"^check_scenario\(plant=\.\.\.\) is deprecated: use check_scenario\(physics"
    ):
        assert type(runner.check_scenario(sc, plant="analytic")) is type(world)
    with pytest.warns(DeprecationWarning, match=r"^run\(plant=\.\.\.\) is deprecated"):  # named as called
        old = runner.run(sc, plant="analytic", world=world)
    new = runner.run(sc, physics="analytic", world=world)
    assert old.meta["plant"] == new.meta["plant"] == "analytic"
    _same_log(old, new)
    with pytest.warns(DeprecationWarning, match=r"^run_scenario\(plant=\.\.\.\) is deprecated"):
        old_log, old_m = runner.run_scenario(sc, plant="analytic", world=world)
    _same_log(old_log, new)
    with pytest.raises(ValueError, match="physics= and plant= both given"):
        runner.run(sc, physics="analytic", plant="analytic")


def test_simulate_plant_option_is_physics_with_one_warning_line(tmp_path, capsys):
    src = tmp_path / "old.toml"
    src.write_text(_toml({"duration": 0.15, "plant": "mujoco"}))
    common = ["simulate", str(src), "--no-progress"]
    assert cli.main([*common, "--out", str(tmp_path / "old"), "--plant", "analytic"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert [ln for ln in err if ": warning: " in ln] == [
        f"scara-mj simulate: warning: {src}: [sim] plant is deprecated: use [sim] physics "
        "(the same values; [plant] is the simulated robot)",
        "scara-mj simulate: warning: --plant is deprecated: use --physics "
        "(the same values; --plant-params is the simulated robot)",
    ]
    assert cli.main([*common, "--out", str(tmp_path / "new"), "--physics", "analytic"]) == 0
    _same_log(SimLog.load_npz(tmp_path / "old" / "log.npz"), SimLog.load_npz(tmp_path / "new" / "log.npz"))
    assert SimLog.load_npz(tmp_path / "new" / "log.npz").meta["plant"] == "analytic"
    with pytest.raises(SystemExit):
        cli.main(["simulate", "--help"])
    shown = capsys.readouterr().out
    assert "--physics {mujoco,analytic}" in shown and "--plant " not in shown and "--plant\n" not in shown
    assert cli.main([*common, "--out", str(tmp_path / "x"), "--plant", "analytic", "--physics", "mujoco"]) == 2
    assert "--physics and --plant both given" in capsys.readouterr().err


# ---- Stepper.backend -> Stepper.state_storage ------------------------------------------------
def test_stepper_backend_is_state_storage():
    s = Stepper(1)
    with pytest.warns(DeprecationWarning, match=r"^Stepper.backend is deprecated: use Stepper.state_storage"):
        assert s.backend == s.state_storage == "own MjData"


# ---- the full qpos: qpos_full everywhere ----------------------------------------------------
class UnitMasses:
    """Three free unit masses (qdd = u), a plain plant object; ``extra`` entries of 7.0 after
    the joints make its full qpos its own (the log must hold exactly these)."""

    def __init__(self, params, extra=1):
        self.params, self.extra = params, extra

    def reset(self, q0, qd0=(0.0, 0.0, 0.0)):
        self.q, self.qd, self.t = np.array(q0, float), np.array(qd0, float), 0.0

    def step(self, u, dt):
        self.q = self.q + self.qd * dt + 0.5 * np.asarray(u) * dt * dt
        self.qd, self.t = self.qd + np.asarray(u) * dt, self.t + dt

    @property
    def time(self):
        return self.t

    def state(self):
        return self.q.copy(), self.qd.copy()

    def tool(self):
        return tool_position(self.params, self.q)


class NewSpelling(UnitMasses):
    def qpos_full(self):
        return np.r_[self.q, np.full(self.extra, 7.0)]


class OldSpelling(UnitMasses):
    def full_qpos(self):
        return np.r_[self.q, np.full(self.extra, 7.0)]


TRAJ = Trajectory([Hold([0.1, 0.2, 0.05], 0.05)])


def _run(plant, **kw) -> SimLog:
    return Simulation(P, "pd", TRAJ, plant=plant, duration=0.05, control_rate=200.0, **kw).run()


def test_a_plain_plant_with_full_qpos_is_read_as_qpos_full():
    new = _run(NewSpelling(P), keep_qpos_full=True)
    with pytest.warns(
        DeprecationWarning, match=r"^OldSpelling.full_qpos\(\) is deprecated: use OldSpelling.qpos_full\(\)"
    ):
        old = _run(OldSpelling(P), keep_qpos_full=True)
    _same_log(old, new)
    assert new.qpos_full.shape == (10, 4)
    np.testing.assert_array_equal(new.qpos_full[:, :3], new.q)  # recorded as the step logged q
    np.testing.assert_array_equal(new.qpos_full[:, 3], 7.0)


def test_a_plant_subclass_with_full_qpos_warns_where_it_is_written_and_runs_as_before():
    with pytest.warns(
        DeprecationWarning, match=r"^OldOwn.full_qpos\(\) is deprecated: use OldOwn.qpos_full\(\)"
    ) as seen:

        class OldOwn(UnitMasses, Plant):
            def full_qpos(self):
                return np.r_[self.q, np.full(self.extra, 7.0)]

    assert seen[0].filename == __file__  # where the class is written
    assert OldOwn.qpos_full is OldOwn.full_qpos  # its own method, called under the new name

    class New(NewSpelling, Plant):
        pass

    _same_log(_run(OldOwn(P), keep_qpos_full=True), _run(New(P), keep_qpos_full=True))


def test_plant_full_qpos_is_qpos_full():
    plant = make_plant("mujoco", P)
    plant.reset([0.1, 0.2, 0.03])
    with pytest.warns(DeprecationWarning, match=r"^Plant.full_qpos\(\) is deprecated: use Plant.qpos_full\(\)"):
        old = plant.full_qpos()
    np.testing.assert_array_equal(old, plant.qpos_full())
    np.testing.assert_array_equal(old, [0.1, 0.2, 0.03])
    adapted = as_plant(NewSpelling(P, extra=2))
    adapted.reset([0.0, 0.1, 0.02])
    np.testing.assert_array_equal(adapted.qpos_full(), [0.0, 0.1, 0.02, 7.0, 7.0])


def test_simulation_keep_qpos_and_recorder_qpos_are_the_full_qpos():
    new = _run(NewSpelling(P), keep_qpos_full=True)
    with pytest.warns(DeprecationWarning, match=r"^Simulation\(keep_qpos=\.\.\.\) is deprecated"):
        old = _run(NewSpelling(P), keep_qpos=True)
    _same_log(old, new)
    assert _run(NewSpelling(P)).qpos_full is None
    rec = Recorder(4, 0.01, True, 5)
    with pytest.warns(DeprecationWarning, match=r"^Recorder.qpos is deprecated: use Recorder.qpos_full$"):
        assert rec.qpos is rec.qpos_full
    assert rec.qpos_full.shape == (4, 5)


def test_a_world_with_keeps_qpos_keeps_the_full_qpos():
    with pytest.warns(DeprecationWarning, match=r"^OldWorld.keeps_qpos is deprecated: use OldWorld.keeps_qpos_full"):

        class OldWorld(World):
            keeps_qpos = True

    with pytest.warns(DeprecationWarning, match=r"^Quiet.keeps_qpos is deprecated"):

        class Quiet(World):
            keeps_qpos = False

    assert OldWorld.keeps_qpos_full is True and Quiet.keeps_qpos_full is False
    assert World.keeps_qpos_full is False and world_class("pick_and_place").keeps_qpos_full is True


def test_a_saved_full_qpos_loads_under_its_key(tmp_path):
    log = _run(NewSpelling(P), keep_qpos_full=True)
    path = log.save_npz(tmp_path / "log.npz")
    with np.load(path) as z:
        assert "qpos_full" in z.files  # the key logs of earlier versions carry too
    _same_log(SimLog.load_npz(path), log)


# ---- the error prefix, the deprecation line ------------------------------------------------
def test_with_source_leads_with_the_file_once():
    assert with_source("a.toml", ValueError("[sim] seed = -1: must be an integer >= 0")) == (
        "a.toml: [sim] seed = -1: must be an integer >= 0"
    )
    assert with_source("a.toml", "a.toml: [sim] x:\n   bad") == "a.toml: [sim] x: bad"
    assert with_source("a.toml", "preset 'nope': unknown", "[params]") == "a.toml: [params] preset 'nope': unknown"


def test_inside_renamed_said_by_a_spelling_is_said_once_and_not_warned():
    said: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        with _deprecation.renamed_said_by(said.append):
            for _ in range(3):
                _deprecation.renamed("old_name", "new_name", "why")
    assert said == ["old_name is deprecated: use new_name (why)"]
    with pytest.warns(DeprecationWarning, match=r"^old_name is deprecated: use new_name$"):
        _deprecation.renamed("old_name", "new_name")


def test_the_pick_and_place_class_names_of_earlier_versions_still_import_with_a_warning():
    import scara_mj.sim.worlds.pickplace as pp

    for old, new in (("PickPlaceObject", pp.Box), ("PickPlaceTask", pp.PickPlaceMove)):
        with pytest.warns(
            DeprecationWarning, match=rf"pickplace\.{old} is deprecated: use .*pickplace\.{new.__name__}"
        ):
            assert getattr(pp, old) is new
    with pytest.raises(AttributeError, match="no attribute 'PickPlaceNothing'"):
        pp.PickPlaceNothing  # noqa: B018


def test_keep_qpos_and_keep_qpos_full_together_are_refused():
    from scara_mj.model.params import preset
    from scara_mj.sim.core import Simulation

    with pytest.raises(ValueError, match=r"keep_qpos= and keep_qpos_full= both given: give keep_qpos_full= only"):
        Simulation(preset("paper"), None, q0=(0.0, 0.0, 0.05), duration=0.01, keep_qpos=True, keep_qpos_full=True)
