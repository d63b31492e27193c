"""Native vector environments and the step batch under them.

Truth: the single environments (``gymnasium.make``) stepped one by one with the same
actions and seeds; with ``engine="auto"`` (their laws compiled, as in the batch) the
observations must agree to the last bit, with their default Python step to 1e-9.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import scara_mj.envs  # noqa: F401  (registers the environments)
from scara_mj.scenarios import scenario_path
from scara_mj.sim.engine import Stepper
from scara_mj.sim.scenario import build_simulation, load_scenario

REACH, PICK = "scara_mj/ScaraReach-v0", "scara_mj/ScaraPickPlace-v0"


def _pair(env_id, n, mode, engine="auto", **kw):
    ve = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", action_mode=mode, **kw)
    singles = [gymnasium.make(env_id, action_mode=mode, engine=engine, **kw) for _ in range(n)]
    return ve, singles


def _run(ve, singles, steps, seed=3, scale=0.05, atol=0.0):
    n = len(singles)
    obs, info = ve.reset(seed=seed)
    ref = np.array([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs, ref)
    rng = np.random.default_rng(0)
    pending = np.zeros(n, bool)  # a single environment whose episode ended: reset at the next step
    ends = 0
    for _ in range(steps):
        a = rng.uniform(-1.0, 1.0, (n, 3)) * scale
        o, r, te, tr, info = ve.step(a)
        for i, e in enumerate(singles):
            if pending[i]:
                o1, r1, te1, tr1 = e.reset()[0], 0.0, False, False
                pending[i] = False
            else:
                o1, r1, te1, tr1, _ = e.step(a[i])
                pending[i] = te1 or tr1
                ends += int(te1 or tr1)
            np.testing.assert_allclose(o[i], o1, rtol=0, atol=atol)
            # the same sums in the same order: the same reward to the bit (within atol when
            # the single environment steps in Python)
            assert r[i] == r1 if atol == 0.0 else abs(r[i] - r1) <= 1e-12 * max(1.0, abs(r1)) + atol, (r[i], r1)
            assert (te[i], tr[i]) == (te1, tr1)
    return ends


@pytest.mark.parametrize("mode", ["torque", "residual", "target"])
def test_reach_vector_env_follows_the_single_envs_bit_for_bit_across_autoreset(mode):
    # 200 Hz: 400 steps an episode, so 450 steps cross the next-step autoreset
    ve, singles = _pair(REACH, 3, mode, control_rate=200.0)
    assert ve.unwrapped.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    assert _run(ve, singles, 450, scale=1.0 if mode == "target" else 0.05) == 3
    assert ve.unwrapped.batch.state_storage == "state rows"
    assert ve.observation_space.shape == (3, 12) and ve.action_space.shape == (3, 3)
    ve.close()


@pytest.mark.parametrize("mode", ["torque", "residual"])
def test_pick_and_place_vector_env_through_its_grasp(mode):
    ve, singles = _pair(PICK, 2, mode)
    _run(ve, singles, 1700, scale=0.02)
    u = ve.unwrapped
    assert u.batch.state_storage == "own MjData"  # hooks change each scene's weld: no shared model
    if mode == "residual":  # SDRE holds the box: the grasp took hold in both
        assert all(any(ev.get("kind") == "grasp" for ev in e.sim.events) for e in u.envs)
    ve.close()


def test_against_the_python_step_of_the_single_env_within_1e9():
    ve, singles = _pair(REACH, 2, "residual", engine="python", control_rate=500.0)
    _run(ve, singles, 300, atol=1e-9)


def test_seeds_shapes_and_rendering():
    ve = gymnasium.make_vec(
        REACH, num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array", width=64, height=48
    )
    a, _ = ve.reset(seed=[5, 9])
    b, _ = ve.reset(seed=5)  # seed + i: 5, 6
    assert np.array_equal(a[0], b[0]) and not np.array_equal(a[1], b[1])
    with pytest.raises(ValueError, match=r"actions: expected \(2, 3\)"):
        ve.step(np.zeros(3))
    with pytest.raises(ValueError, match="actions"):
        ve.step(np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="3 seeds for 2 environments"):
        ve.unwrapped.reset(seed=[1, 2, 3])
    ve.step(np.zeros((2, 3)))
    frames = ve.render()
    assert len(frames) == 1 and frames[0].shape == (48, 64, 3) and frames[0].std() > 0
    ve.close()
    with pytest.raises(ValueError, match="num_envs = 0"):
        gymnasium.make_vec(REACH, num_envs=0, vectorization_mode="vector_entry_point")


def test_a_step_batch_of_different_arms_runs_each_on_its_own_mjdata():
    sc = load_scenario(scenario_path("paper_path"))
    sims = []
    for i in range(3):
        s, _ = build_simulation(sc, plant_params=sc.params.with_payload(0.05 * i), seed=i, engine="auto")
        s.reset()
        sims.append(s)
    b = Stepper(3, threads=2)
    for i, s in enumerate(sims):
        b.set(i, s)
    ref = []
    for i in range(3):
        s, _ = build_simulation(sc, plant_params=sc.params.with_payload(0.05 * i), seed=i, engine="auto")
        s.reset()
        ref.append(s)
    for k in range(200):
        b.force[:] = 0.01 * np.sin(k / 10.0)
        assert not any(b.step(np.ones(3, bool)))
        for r in ref:
            r.step(1, force=np.full(3, 0.01 * np.sin(k / 10.0)))
    assert b.state_storage == "own MjData"
    b.sync_all()  # the simulations' own counters and logs follow lazily
    for s, r in zip(b.sims, ref):
        for f in ("q", "qd", "tau", "tau_cmd", "tool"):
            np.testing.assert_array_equal(getattr(s.log, f), getattr(r.log, f))
    with pytest.raises(ValueError, match="n = 0"):
        Stepper(0)


def test_a_slot_past_its_run_steps_alone_and_grows_its_log():
    ve = gymnasium.make_vec(REACH, num_envs=2, vectorization_mode="vector_entry_point", control_rate=100.0)
    ve.reset(seed=1)
    b = ve.unwrapped.batch
    n = int(b.n_steps[0])
    for _ in range(n + 5):  # past the end: no write outside the log, the Python step takes over
        b.force[:] = 0.0
        assert not any(b.step(np.ones(2, bool)))
    s = b.sims[0]
    assert s.k == n + 5 and len(s.log.t) == n + 5 and np.isfinite(s.log.q).all()
    np.testing.assert_array_equal(b.q[0], s.plant.state()[0])


def test_state_rows_step_as_each_slot_on_its_own_mjdata_to_the_bit(monkeypatch):
    """The two ways a stepper holds its slots' states (rows of one array through one MjData a
    thread, or each slot's own MjData) step the same reaching episodes: the same observations
    and logs, bit for bit."""

    def run(shared):
        monkeypatch.setattr(Stepper, "__init__", _with_shared(shared))
        ve = gymnasium.make_vec(REACH, num_envs=3, vectorization_mode="vector_entry_point", action_mode="residual")
        ve.reset(seed=5)
        rng = np.random.default_rng(1)
        obs = [ve.step(rng.uniform(-0.1, 0.1, (3, 3)))[0] for _ in range(60)]
        b = ve.unwrapped.batch
        assert b.state_storage == ("state rows" if shared else "own MjData")
        b.sync_all()
        return np.array(obs), [e.sim.log.tau.copy() for e in ve.unwrapped.envs]

    init = Stepper.__init__

    def _with_shared(shared):
        def patched(self, n, threads=1, shared_model=None, wall_time=False):
            init(self, n, threads, shared, wall_time)

        return patched

    o1, t1 = run(True)
    o2, t2 = run(False)
    np.testing.assert_array_equal(o1, o2)
    for a, b in zip(t1, t2):
        np.testing.assert_array_equal(a, b)
