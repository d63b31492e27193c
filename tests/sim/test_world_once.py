"""One world construction per run: ``run``, ``run_scenario``, an environment's construction
and reset each build the scenario's world once (counted at every registered world's
``from_scenario``) and hand it down to the checks, the simulation, the metrics and the
verdict. The outputs are compared with a run built by hand (a :class:`Simulation` from the
scenario's tables, no world involved), to the bit."""

from __future__ import annotations

import json
import os
import sys
import warnings

import numpy as np
import pytest

from scara_mj.atomic import LOCK_NAME, folder_lock
from scara_mj.control.trajectory_types import PAPER_FIXED_POINT_TOL, build_trajectory
from scara_mj.envs.scara import ScaraPickPlaceEnv, ScaraReachEnv
from scara_mj.model.params import ScaraParams
from scara_mj.sim import runner
from scara_mj.sim.core import Simulation
from scara_mj.sim.log import LOG_ARRAYS
from scara_mj.sim.plants import make_plant
from scara_mj.sim.scenario import (
    check_scenario,
    compare_controllers,
    load_scenario,
    run,
    run_scenario,
    scenario_controller,
    scenario_metrics,
    scenario_verdict,
)
from scara_mj.sim.scenario import metrics as scenario_metrics_module
from scara_mj.sim.worlds import WORLDS


@pytest.fixture
def builds(monkeypatch):
    """The number of worlds built from a scenario since the test began (a list of names)."""
    seen: list[str] = []
    for cls in set(WORLDS.values()):
        original = cls.__dict__.get("from_scenario")
        if original is None:
            continue

        def counted(c, sc, _f=original.__func__):
            seen.append(c.name)
            return _f(c, sc)

        monkeypatch.setattr(cls, "from_scenario", classmethod(counted))
    return seen


@pytest.fixture(scope="module")
def fixed_point():
    return load_scenario("scara_mj/scenarios/paper_fixed_point.toml")


def _by_hand(sc) -> Simulation:
    """The bare-arm run of ``sc`` without its world: plan, plant and settings from its tables."""
    s = sc.sim
    plan, q0 = build_trajectory(sc.params, sc.trajectory)
    plant = make_plant("mujoco", sc.params, physics_rate=s.physics_rate, integrator=s.integrator)
    return Simulation(
        sc.params,
        scenario_controller(sc),
        plan,
        duration=s.duration,
        plant=plant,
        control_rate=s.control_rate,
        physics_rate=s.physics_rate,
        integrator=s.integrator,
        q0=q0,
        seed=s.seed,
        engine=s.engine,
    )


def test_run_scenario_builds_one_world_and_writes_the_hand_built_runs_metrics(fixed_point, builds, tmp_path):
    log, metrics = run_scenario(fixed_point, tmp_path)
    assert builds == ["bare_arm"]
    truth = _by_hand(fixed_point).run()
    for k in LOG_ARRAYS:
        np.testing.assert_array_equal(getattr(log, k), getattr(truth, k), err_msg=k)
    written = json.loads((tmp_path / "metrics.json").read_text())
    assert written == json.loads(json.dumps(metrics))
    e = truth.q - truth.q_ref
    assert written["max_error_rad_rad_m"] == np.max(np.abs(e), axis=0).tolist()
    assert written["rms_error_rad_rad_m"] == np.sqrt(np.mean(e**2, axis=0)).tolist()
    target = np.asarray(fixed_point.trajectory["target"], float)
    final = np.abs(truth.q[-1] - target)
    assert written["final_error_rad_rad_m"] == final.tolist()
    settled = bool(final.max() <= PAPER_FIXED_POINT_TOL and not truth.saturated.any())
    assert written["verdict"]["passed"] is settled


def test_run_builds_one_world_and_logs_the_hand_built_run(fixed_point, builds):
    log = run(fixed_point)
    assert builds == ["bare_arm"]
    truth = _by_hand(fixed_point).run()
    for k in LOG_ARRAYS:
        np.testing.assert_array_equal(getattr(log, k), getattr(truth, k), err_msg=k)


COUNTED = """
import numpy as np
from scara_mj.control import Controller

BUILT = []


class Counted(Controller):
    def __init__(self, gain: float = 1.0):
        BUILT.append(gain)

    def __call__(self, t, q, qd, ref):
        return np.zeros(3)
"""


def test_loading_builds_no_controller_and_the_check_builds_one(tmp_path):
    # The scenario's data and loading are pure: the plug-in beside the file is not even
    # imported by load_scenario; check_scenario builds the controller once (its settings
    # checked), and the run builds its own.
    (tmp_path / "world_once_counted.py").write_text(COUNTED)
    f = tmp_path / "s.toml"
    f.write_text(
        '[controller]\nname = "world_once_counted:Counted"\n[controller.settings]\ngain = 2.0\n'
        '[trajectory]\ntype = "hold"\ntarget = [0.2, 0.4, 0.05]\nduration = 0.05\n'
    )
    try:
        sc = load_scenario(f)
        assert "world_once_counted" not in sys.modules
        world = check_scenario(sc)
        built = sys.modules["world_once_counted"].BUILT
        assert built == [2.0]
        run(sc, world=world)
        assert built == [2.0, 2.0]
    finally:
        sys.modules.pop("world_once_counted", None)


def test_a_checked_world_handed_down_is_not_built_again(fixed_point, builds):
    world = check_scenario(fixed_point)
    log = run(fixed_point, world=world)
    m = scenario_metrics(fixed_point, log, world=world)
    assert scenario_verdict(fixed_point, m, world=world) == m["verdict"]
    assert builds == ["bare_arm"]


def test_a_plant_table_run_builds_one_world(builds):
    sc = load_scenario("scara_mj/scenarios/paper_path.toml")
    sc = sc.with_plant(ScaraParams.from_dict({"preset": "paper"}).replace(payload_mass=0.2))
    run_scenario(sc)
    assert builds == ["bare_arm"]


def test_pick_and_place_run_builds_one_world(builds):
    run_scenario(load_scenario("scara_mj/scenarios/pick_and_place.toml"))
    assert builds == ["pick_and_place"]


@pytest.mark.parametrize("cls,name", [(ScaraReachEnv, "reach"), (ScaraPickPlaceEnv, "pick_and_place")])
def test_an_environment_builds_its_world_once_for_all_its_resets(builds, cls, name):
    env = cls()
    env.reset(seed=0)
    assert builds == [name]
    env.reset(seed=1)
    assert builds == [name]
    env.close()


def test_compare_controllers_builds_each_scenarios_world_once(fixed_point, builds):
    worlds: dict = {}
    rows = compare_controllers([fixed_point], ["pd", "lqr"], worlds=worlds)
    assert builds == ["bare_arm"] and set(worlds) == {fixed_point.name}
    assert [r["controller"] for r in rows] == ["pd", "lqr"]


def test_paper_verdict_is_a_deprecated_alias_warning_once(fixed_point, monkeypatch):
    monkeypatch.setattr(scenario_metrics_module, "_WARNED", set())
    metrics = {"final_error_rad_rad_m": [0.0, 0.0, 0.0], "saturated_fraction": 0.0}
    with pytest.warns(DeprecationWarning, match="use scenario_verdict"):
        old = runner.paper_verdict(fixed_point, metrics)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = runner.paper_verdict(fixed_point, metrics)
    assert old == again == scenario_verdict(fixed_point, metrics)


def test_the_folder_lock_lives_beside_the_atomic_writes(tmp_path):
    assert runner.LOCK_NAME == LOCK_NAME  # the runner's name of earlier versions, for one release
    with folder_lock(tmp_path) as folder:
        assert (folder / LOCK_NAME).read_text() == str(os.getpid())
    assert not (tmp_path / LOCK_NAME).exists()
    (tmp_path / LOCK_NAME).write_text(str(os.getppid()))  # a live process holds it
    with pytest.raises(ValueError, match=rf"in use by another scara-mj run \(pid {os.getppid()}\)"):
        with folder_lock(tmp_path):
            pass
    assert (tmp_path / LOCK_NAME).read_text() == str(os.getppid())  # not taken from it
