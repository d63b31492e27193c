"""The Gymnasium environments: Gymnasium's own checker, reproducible seeds, the residual mode
reproducing the controller's run, frames, vector environments, bad input."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import scara_mj.envs  # noqa: E402,F401  (registers the environments)
from scara_mj.sim import simulate  # noqa: E402

IDS = ["scara_mj/ScaraReach-v0", "scara_mj/ScaraPickPlace-v0"]


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", ["torque", "residual", "target"])
def test_gymnasium_env_checker_passes(env_id, mode):
    env = gymnasium.make(env_id, action_mode=mode)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_the_same_seed_gives_the_same_episode_bit_for_bit(env_id):
    def episode():
        env = gymnasium.make(env_id, action_mode="residual")
        obs, _ = env.reset(seed=7)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(60):
            obs, r, *_ = env.step(rng.uniform(-1, 1, 3))
            out.append(np.append(obs, r))
        env.close()
        return out

    a, b = episode(), episode()
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    env = gymnasium.make(env_id)
    o1, _ = env.reset(seed=1)
    o2, _ = env.reset(seed=2)
    if env_id.endswith("Reach-v0"):
        assert not np.array_equal(o1, o2)  # another random target


def test_a_zero_residual_reproduces_the_sdre_run():
    env = gymnasium.make("scara_mj/ScaraReach-v0", action_mode="residual").unwrapped
    env.reset(seed=3)
    sim = env.sim
    steps = 300
    qs = []
    for _ in range(steps):
        env.step(np.zeros(3))
        qs.append(sim.state[0])
    sc = env.scenario
    ref = simulate(
        sc.params,
        "sdre",
        sim.trajectory,
        duration=steps / sc.sim.control_rate,
        q0=sim.q_init,
        control_rate=sc.sim.control_rate,
        physics_rate=sc.sim.physics_rate,
        seed=sim.seed,
        engine="compiled",
    )
    # The env's log is the core's; after step k the plant is at the log's row k + 1.
    np.testing.assert_allclose(sim.log.q[:steps], ref.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array(qs[:-1]), ref.q[1:], rtol=0, atol=1e-9)


def test_a_zero_residual_reproduces_the_pick_and_place_run():
    from scara_mj.sim.scenario import run

    env = gymnasium.make("scara_mj/ScaraPickPlace-v0", action_mode="residual").unwrapped
    env.reset(seed=0)
    for _ in range(2500):  # past the first grasp (at 1.4 s)
        env.step(np.zeros(3))
    ref = run(env.scenario, duration=2.5, seed=env.sim.seed)
    np.testing.assert_allclose(env.sim.log.q, ref.q, rtol=0, atol=1e-9)
    assert env.sim.events and env.sim.events[0]["kind"] == "grasp" and env.sim.events[0]["ok"]


@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_frames_are_not_blank_and_change(env_id):
    env = gymnasium.make(env_id, action_mode="torque", render_mode="rgb_array", width=160, height=128)
    env.reset(seed=0)
    f0 = env.render()
    for _ in range(150):
        env.step(np.array([1.0, -1.0, 0.0]))
    f1 = env.render()
    env.close()
    assert f0.shape == (128, 160, 3) and f0.dtype == np.uint8 and f0.std() > 10
    assert np.abs(f1.astype(float) - f0).mean() > 0.5


@pytest.mark.parametrize("action", [np.zeros(2), np.array([np.nan, 0, 0]), np.array([np.inf, 0, 0]), "up"])
def test_bad_actions_are_refused_by_name(action):
    env = gymnasium.make("scara_mj/ScaraReach-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action = "):
        env.step(action)


def test_bad_keywords_are_refused_by_name():
    with pytest.raises(ValueError, match="action_mode = 'velocity'"):
        gymnasium.make("scara_mj/ScaraReach-v0", action_mode="velocity")
    with pytest.raises(TypeError, match="colour"):
        gymnasium.make("scara_mj/ScaraReach-v0", colour="red")
    with pytest.raises(ValueError, match="render_mode = 'ascii'"):
        scara_mj.envs.ScaraReachEnv(render_mode="ascii")
    with pytest.raises(ValueError, match="residual_scale = 2"):
        scara_mj.envs.ScaraReachEnv(residual_scale=2)


def test_vector_environments():
    from gymnasium.vector import AsyncVectorEnv, SyncVectorEnv

    fns = [lambda: gymnasium.make("scara_mj/ScaraReach-v0", action_mode="residual") for _ in range(2)]
    for cls in (SyncVectorEnv, AsyncVectorEnv):
        envs = cls(fns)
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2, 12)
        for _ in range(5):
            obs, r, term, trunc, _ = envs.step(np.zeros((2, 3)))
        assert r.shape == (2,) and not term.any() and np.all(np.isfinite(obs))
        envs.close()
