"""The reaching world (``scara_mj.sim.worlds.reach``) and ScaraReach built on it through the scenario ->
world -> ``build_simulation`` path.

Truth: a ScaraReach episode built by hand, no world involved, as the environment documents it:
the generator Gymnasium seeds (``gymnasium.utils.seeding.np_random``) drawing the simulation's
seed, then the start, then the goal (uniform in the joint ranges, 10 % of each span left out at
each end), then each observation's noise (positions first); a ``Simulation`` of a 1 s quintic
and a 1 s hold on a MuJoCo arm, stepped with the same forces; the reward -(100 ||tool -
target||^2 + 0.01 ||qd||^2 + 0.001 ||a||^2) with numpy. Observations, flags and times to the
bit; rewards within 1e-12 relative (numpy's dot may sum the squares in another order).
"""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils import seeding  # noqa: E402

import scara_mj.envs  # noqa: E402,F401  (registers the environments)
from scara_mj.control.trajectory import Hold, Quintic, Trajectory  # noqa: E402
from scara_mj.envs.scara import ScaraReachEnv  # noqa: E402
from scara_mj.model.kinematics import tool_position  # noqa: E402
from scara_mj.scenarios import scenario_path  # noqa: E402
from scara_mj.sim import runner  # noqa: E402
from scara_mj.sim.core import Simulation  # noqa: E402
from scara_mj.sim.plants import make_plant  # noqa: E402
from scara_mj.sim.scenario import ScenarioError, load_scenario, scenario_from_dict  # noqa: E402
from scara_mj.sim.worlds import world_for_meta  # noqa: E402
from scara_mj.sim.worlds.reach import ReachTerms, ReachWorld, reach_scenario  # noqa: E402

NOISY = """
name = "noisy_reach"
[world]
type = "reach"
[sim]
control_rate = 200.0
noise_std = [0.001, 0.002, 0.0005]
velocity_noise_std = [0.01, 0.02, 0.005]
delay_steps = 1
"""


def _by_hand(sc, seed, mode, actions):
    """The episode of ``sc`` (a bare-arm or default reach scenario) under ``actions``, built by
    hand: (observations, rewards, flags, times)."""
    rng, _ = seeding.np_random(seed)
    sim_seed = int(rng.integers(0, 2**31 - 1))
    p, s = sc.params, sc.sim
    lower, upper = np.asarray(p.lower, float), np.asarray(p.upper, float)
    margin = 0.1 * (upper - lower)
    q0 = rng.uniform(lower + margin, upper - margin)
    qf = rng.uniform(lower + margin, upper - margin)
    sim = Simulation(
        p,
        None if mode == "torque" else "sdre",
        Trajectory([Quintic(q0, qf, 1.0), Hold(qf, 1.0)]),
        duration=2.0,
        plant=make_plant("mujoco", p, physics_rate=s.physics_rate, integrator=s.integrator),
        control_rate=s.control_rate,
        physics_rate=s.physics_rate,
        integrator=s.integrator,
        q0=q0,
        noise_std=s.noise_std,
        velocity_noise_std=s.velocity_noise_std,
        delay_steps=s.delay_steps,
        seed=sim_seed,
    )
    sim.reset(seed=sim_seed)
    target = tool_position(p, qf)
    scale = np.asarray(p.force_limits, float) * (1.0 if mode == "torque" else 0.2)

    def observe():
        q, qd = sim.plant.state()
        q = q + rng.normal(0.0, s.noise_std) if any(s.noise_std) else q
        qd = qd + rng.normal(0.0, s.velocity_noise_std) if any(s.velocity_noise_std) else qd
        return np.concatenate([q, qd, sim.plant.tool(), target])

    obs, rewards, flags, times = [observe()], [], [], [0.0]
    for a in actions:
        sim.step(1, force=a * scale)
        o = observe()
        e, qd = o[6:9] - o[9:12], o[3:6]
        rewards.append(-(100.0 * float(e @ e) + 0.01 * float(qd @ qd) + 0.001 * float(a @ a)))
        obs.append(o)
        flags.append((False, sim.done))
        times.append(sim.time)
        if sim.done:
            break
    return np.array(obs), np.array(rewards), flags, times


def _episode(env, seed, actions):
    o, info = env.reset(seed=seed)
    obs, rewards, flags, times = [o], [], [], [info["t"]]
    for a in actions:
        o, r, te, tr, info = env.step(a)
        obs.append(o)
        rewards.append(r)
        flags.append((te, tr))
        times.append(info["t"])
        if te or tr:
            break
    return np.array(obs), np.array(rewards), flags, times


@pytest.mark.parametrize(
    "scenario, mode",
    [("reach", "torque"), ("reach", "residual"), ("paper_path", "residual"), ("noisy", "residual")],
)
def test_an_episode_is_the_hand_built_run_of_its_draws(scenario, mode, tmp_path):
    if scenario == "noisy":
        scenario = tmp_path / "noisy_reach.toml"
        scenario.write_text(NOISY)
    rate = None if scenario == "reach" else 200.0  # the noisy file's own rate is 200 Hz
    env = ScaraReachEnv(scenario, action_mode=mode, control_rate=rate)
    steps = int(round(2.0 * env.scenario.sim.control_rate))
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (min(steps, 450) + 1, 3))
    got = _episode(env, 7, actions)
    truth = _by_hand(env.scenario, 7, mode, actions)
    np.testing.assert_array_equal(got[0], truth[0])  # observations
    np.testing.assert_allclose(got[1], truth[1], rtol=1e-12, atol=0.0)
    assert got[2] == truth[2] and got[3] == truth[3]
    if steps <= 450:  # truncated when the 2 s are up, not before, never terminated
        assert len(got[2]) == steps and got[2][-1] == (False, True) and not any(t for f in got[2][:-1] for t in f)
    env.close()


def test_a_bare_arm_scenario_keeps_its_arm_controller_and_rates_and_drops_its_plan():
    sc = load_scenario(scenario_path("paper_path"))
    r = reach_scenario(sc)
    assert r.world == {"type": "reach"} and r.trajectory is None and r.sim.duration is None
    assert (r.params, r.controller, r.controller_settings) == (sc.params, sc.controller, sc.controller_settings)
    assert r.sim == sc.sim.__class__(**{**vars(sc.sim), "duration": None})
    shipped = load_scenario(scenario_path("reach"))
    assert reach_scenario(shipped) is shipped


def test_other_worlds_and_bad_keys_are_refused_by_name():
    with pytest.raises(ValueError, match=r"^shipped scenario 'pick_and_place': world 'pick_and_place' is not a reach"):
        ScaraReachEnv("pick_and_place")
    with pytest.raises(ScenarioError, match=r"^r\.toml: \[world\] margin = 0\.5: must lie in \[0, 0\.45\]$"):
        scenario_from_dict({"world": {"type": "reach", "margin": 0.5}}, source="r.toml")
    with pytest.raises(ScenarioError, match=r"^r\.toml: \[world\] move = 0: must lie in \(0, 60\] s$"):
        scenario_from_dict({"world": {"type": "reach", "move": 0}}, source="r.toml")


def test_a_reach_run_draws_its_pair_from_its_seed_and_its_log_rebuilds_the_world():
    sc = load_scenario(scenario_path("reach")).with_sim(control_rate=200.0)
    log, metrics = runner.run_scenario(sc)
    rng = np.random.default_rng(0)  # [world] seed = 0
    lower, upper = np.asarray(sc.params.lower, float), np.asarray(sc.params.upper, float)
    margin = 0.1 * (upper - lower)
    q0, qf = rng.uniform(lower + margin, upper - margin), rng.uniform(lower + margin, upper - margin)
    assert len(log) == 400  # move + hold = 2 s at 200 Hz, no settling added
    np.testing.assert_array_equal(log.q_ref[0], q0)
    np.testing.assert_array_equal(log.q_ref[-1], qf)  # in the hold
    assert log.meta["start"] == q0.tolist() and log.meta["goal"] == qf.tolist()
    again = world_for_meta(log.meta, sc.params)
    assert isinstance(again, ReachWorld)
    np.testing.assert_array_equal(again.target(), tool_position(sc.params, qf))
    plan = again.plan()
    for t in (0.0, 0.37, 1.0, 1.9):
        np.testing.assert_array_equal(plan.sample(t)[0], Trajectory([Quintic(q0, qf, 1.0), Hold(qf, 1.0)]).sample(t)[0])
    assert metrics["scenario"] == "reach" and "verdict" not in metrics


def test_observation_noise_adds_the_generators_draws_in_place_positions_first():
    terms = ReachTerms((0.1, 0.0, 0.2), (0.0, 0.0, 0.0))
    assert terms.noisy_q and not terms.noisy_qd
    obs = np.arange(12.0)
    terms.observation_noise(obs[0:3], obs[3:6], np.random.default_rng(5))
    twin = np.random.default_rng(5)
    np.testing.assert_array_equal(obs[0:3], np.arange(3.0) + twin.normal(0.0, [0.1, 0.0, 0.2]))
    np.testing.assert_array_equal(obs[3:], np.arange(3.0, 12.0))  # no velocity noise: untouched
    tool, target, qd, a = np.array([0.3, 0.1, 0.2]), np.array([0.25, 0.12, 0.1]), np.array([1.0, -2.0, 0.5]), np.ones(3)
    e = tool - target
    expected = -(100.0 * float(e @ e) + 0.01 * float(qd @ qd) + 0.001 * float(a @ a))
    assert terms.reward(tool.tolist(), target.tolist(), qd.tolist(), a.tolist()) == pytest.approx(expected, rel=1e-12)


def test_the_vector_env_adds_each_rows_noise_as_its_single_env(tmp_path):
    f = tmp_path / "noisy_reach.toml"
    f.write_text(NOISY)
    ve = gymnasium.make_vec("scara_mj/ScaraReach-v0", num_envs=2, vectorization_mode="vector_entry_point", scenario=f)
    singles = [ScaraReachEnv(f) for _ in range(2)]
    o, _ = ve.reset(seed=4)
    np.testing.assert_array_equal(o, [e.reset(seed=4 + i)[0] for i, e in enumerate(singles)])
    rng = np.random.default_rng(1)
    for _ in range(50):
        a = rng.uniform(-0.1, 0.1, (2, 3))
        o, r, *_ = ve.step(a)
        for i, e in enumerate(singles):
            o1, r1, *_ = e.step(a[i])
            np.testing.assert_array_equal(o[i], o1)
            assert r[i] == r1
    ve.close()


def test_a_plant_table_is_the_simulated_robot_and_params_the_controllers_model(tmp_path):
    f = tmp_path / "heavy_reach.toml"
    f.write_text('[world]\ntype = "reach"\n[plant]\npreset = "paper"\npayload_mass = 0.2\n')
    env = ScaraReachEnv(f, control_rate=200.0)
    sc = env.scenario
    for seed in (0, 1):  # the arm built once and reused: still the plant table's
        env.reset(seed=seed)
        assert env.sim.plant.params == sc.plant_params != sc.params
        assert env.sim.model.params == sc.params
    np.testing.assert_array_equal(env.target(), tool_position(sc.params, env.world.q_target))
    env.close()
