"""Gymnasium's reset/step/close contract on the single and the vector environments.

Truth: Gymnasium's own ``SyncVectorEnv`` over the single environments (``engine="auto"``,
the vector environment's laws: bit for bit) for ``options={"reset_mask": ...}`` and the
seeds; Gymnasium's error types (``ResetNeeded`` as its ``OrderEnforcing`` raises it,
``ClosedEnvironmentError`` as its ``AsyncVectorEnv`` does); exact messages for bad input.
"""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.error import ClosedEnvironmentError, ResetNeeded  # noqa: E402
from gymnasium.vector import SyncVectorEnv  # noqa: E402

import scara_mj.envs  # noqa: E402,F401  (registers the environments)

REACH, PICK = "scara_mj/ScaraReach-v0", "scara_mj/ScaraPickPlace-v0"


def _vec(env_id, n, **kw):
    return gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def _sync(env_id, n, **kw):
    return SyncVectorEnv([lambda: gymnasium.make(env_id, engine="auto", **kw) for _ in range(n)])


def _assert_same_step(out, ref):
    o, r, te, tr, _ = out
    o1, r1, te1, tr1, _ = ref
    np.testing.assert_array_equal(o, o1)
    np.testing.assert_array_equal(r, r1)
    np.testing.assert_array_equal(te, te1)
    np.testing.assert_array_equal(tr, tr1)


# ---- options={"reset_mask": ...} -------------------------------------------------------------------
# 200 Hz: 400 steps an episode. At step 100 sub-environment 0 restarts (the others' seeds
# ignored); at 400, where 1 and 2 are truncated, only 1 is reset: 2 autoresets at step 401
# (reward 0, its action ignored), and 0 is truncated at 500 and autoresets at 501.
REACH_RESETS = {100: ([True, False, False], [11, 98, 99]), 400: ([False, True, False], 21)}
REACH_ENDS = [(400, 1), (400, 2), (500, 0)]


@pytest.mark.parametrize(
    "env_id, mode, kw, steps, resets, ends",
    [
        (REACH, "torque", {"control_rate": 200.0}, 520, REACH_RESETS, REACH_ENDS),
        (REACH, "residual", {"control_rate": 200.0}, 520, REACH_RESETS, REACH_ENDS),
        (PICK, "residual", {}, 80, {30: ([False, True], [0, 5]), 60: ([True, False], None)}, []),
    ],
)
def test_a_reset_mask_resets_only_its_envs_as_sync_vector_env_does(env_id, mode, kw, steps, resets, ends):
    n = len(next(iter(resets.values()))[0])
    ve, sv = _vec(env_id, n, action_mode=mode, **kw), _sync(env_id, n, action_mode=mode, **kw)
    o, _ = ve.reset(seed=3)
    np.testing.assert_array_equal(o, sv.reset(seed=3)[0])
    rng = np.random.default_rng(0)
    last, seen = o, []
    for k in range(1, steps + 1):
        a = rng.uniform(-1.0, 1.0, (n, 3)) * 0.05
        out = ve.step(a)
        _assert_same_step(out, sv.step(a))
        last = out[0]
        seen += [(k, int(i)) for i in np.flatnonzero(out[2] | out[3])]
        if k in resets:
            mask, seed = resets[k]
            mask = np.array(mask)
            if seed is None:  # fresh random seeds cannot be compared: the same ones given to both
                seed = [7] * n
            # Gymnasium's SyncVectorEnv pops reset_mask from the dict it is given: one each
            opts = {"reset_mask": mask}
            o, info = ve.reset(seed=seed, options=opts)
            o1, info1 = sv.reset(seed=seed, options={"reset_mask": mask.copy()})
            assert "reset_mask" in opts  # ours leaves the caller's options as they were
            np.testing.assert_array_equal(o, o1)
            np.testing.assert_array_equal(o[~mask], last[~mask])  # the others: unchanged
            assert not np.array_equal(o[mask], last[mask])  # the reset ones: a new episode
            np.testing.assert_array_equal(info["_t"], info1["_t"])  # infos of the reset ones
            np.testing.assert_array_equal(info["_t"], mask)
            last = o
    assert seen == ends  # the schedule crossed the episode ends it was written for
    ve.close()
    sv.close()


@pytest.mark.parametrize(
    "mask, got",
    [
        ([True, False], "a list"),
        (np.array([1, 0]), "dtype int64"),
        (np.ones((2, 1), bool), "shape (2, 1)"),
        (np.ones(3, bool), "shape (3,)"),
        (np.zeros(2, bool), "no True entry"),
    ],
)
def test_a_bad_reset_mask_is_refused_by_name(mask, got):
    ve = _vec(REACH, 2)
    ve.reset(seed=0)
    with pytest.raises(ValueError) as e:
        ve.reset(options={"reset_mask": mask})
    assert str(e.value) == (
        f"options['reset_mask']: expected a numpy bool array of shape (2,) with at least one True, got {got}"
    )
    # and Gymnasium refuses each of them too (its own types and words)
    with pytest.raises((TypeError, ValueError)):
        _sync(REACH, 2).reset(options={"reset_mask": mask})
    ve.close()


# ---- step before reset ---------------------------------------------------------------------------------
def test_step_before_reset_raises_reset_needed_as_the_single_env_does():
    a = np.zeros((2, 3))
    with pytest.raises(ResetNeeded):  # Gymnasium's OrderEnforcing on the single environment
        gymnasium.make(REACH).step(a[0])
    with pytest.raises(ResetNeeded, match=r"^step\(\) before reset\(\): call reset\(\) first$"):
        gymnasium.make(REACH).unwrapped.step(a[0])
    ve = _vec(REACH, 2)
    with pytest.raises(ResetNeeded, match=r"^step\(\) before reset\(\): call reset\(\) first$"):
        ve.step(a)
    # a mask that leaves a sub-environment never reset (Gymnasium's SyncVectorEnv cannot
    # even batch that reset's observations): its row is zeros and a step refuses, naming it
    mask = np.array([True, False])
    o, _ = ve.reset(seed=0, options={"reset_mask": mask})
    assert not o[1].any()
    with pytest.raises(ResetNeeded, match=r"sub-environments \[1\] never reset"):
        ve.step(a)
    ve.reset(seed=0, options={"reset_mask": ~mask})
    assert ve.step(a)[1].shape == (2,)  # every one reset now: it steps
    ve.close()


# ---- after close ---------------------------------------------------------------------------------------
def test_a_closed_env_refuses_step_reset_and_render_and_closes_twice():
    for env in (gymnasium.make(REACH, render_mode="rgb_array"), scara_mj.envs.ScaraReachEnv()):
        env.reset(seed=0)
        env.step(np.zeros(3))
        env.close()
        env.close()  # twice: fine
        for call, what in (
            (lambda env=env: env.step(np.zeros(3)), "step"),
            (lambda env=env: env.reset(seed=0), "reset"),
            (env.render, "render"),
        ):
            with pytest.raises(ClosedEnvironmentError) as e:
                call()
            assert str(e.value) == f"{what}() after close(): this environment is closed; make a new one"
    ve = _vec(REACH, 2, render_mode="rgb_array")
    ve.reset(seed=0)
    ve.step(np.zeros((2, 3)))
    ve.close()
    ve.close()
    for call, what in (
        (lambda: ve.step(np.zeros((2, 3))), "step"),
        (lambda: ve.reset(seed=0), "reset"),
        (ve.render, "render"),
    ):
        with pytest.raises(ClosedEnvironmentError) as e:
            call()
        assert str(e.value) == f"{what}() after close(): this vector environment is closed; make a new one"


# ---- actions -------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "i, j, v, text",
    [(2, 1, np.nan, "nan"), (0, 0, np.inf, "inf"), (3, 2, -np.inf, "-inf")],
)
def test_a_non_finite_action_is_named_by_env_and_joint(i, j, v, text):
    ve = _vec(REACH, 4)
    ve.reset(seed=0)
    a = np.zeros((4, 3))
    a[i, j] = v
    if (i, j) != (3, 2):
        a[3, 2] = np.nan  # a later one as well: the first is named
    joint = ("theta1", "theta2", "d3")[j]
    with pytest.raises(ValueError) as e:
        ve.step(a)
    assert str(e.value) == f"action[{i}, {j}] = {text}: actions must be finite (sub-environment {i}, joint {joint})"
    with pytest.raises(ValueError, match=r"^actions: expected \(4, 3\) finite numbers in \[-1, 1\], got 'up'$"):
        ve.step("up")
    with pytest.raises(ValueError, match=r"^actions: expected \(4, 3\) finite numbers in \[-1, 1\], got shape \(3,\)$"):
        ve.step(np.zeros(3))
    ve.close()


# ---- seeds ----------------------------------------------------------------------------------------------
def test_seeds_in_gymnasium_forms_give_sync_vector_env_episodes():
    ve, sv = _vec(REACH, 3), _sync(REACH, 3)
    for seed, same in ((5, 5), (np.int64(5), 5), ([4, 0, 9], [4, 0, 9]), ((4, 0, 9), [4, 0, 9])):
        np.testing.assert_array_equal(ve.reset(seed=seed)[0], sv.reset(seed=same)[0])
    o = ve.reset(seed=[4, None, 9])[0]  # None: a fresh seed for that one alone
    o1 = sv.reset(seed=[4, None, 9])[0]
    np.testing.assert_array_equal(o[[0, 2]], o1[[0, 2]])
    ve.close()
    sv.close()
    env = gymnasium.make(REACH)
    np.testing.assert_array_equal(env.reset(seed=np.int64(5))[0], env.reset(seed=5)[0])
    env.close()


FORMS = "None, an integer >= 0 (sub-environment i gets seed + i) or a list of 3 (integers >= 0 or None)"


@pytest.mark.parametrize(
    "seed, message",
    [
        (1.5, f"seed = 1.5: {FORMS}"),
        ("abc", f"seed = 'abc': {FORMS}"),
        (-1, f"seed = -1: {FORMS}"),
        (True, f"seed = True: {FORMS}"),
        ({"a": 1}, f"seed = {{'a': 1}}: {FORMS}"),
        ([1, 2], f"seed: 2 seeds for 3 environments; give {FORMS}"),
        ([1, 2, 3.0], "seed[2] = 3.0: None or an integer >= 0"),
        ([1, -2, 3], "seed[1] = -2: None or an integer >= 0"),
    ],
)
def test_a_bad_vector_seed_is_refused_by_name(seed, message):
    ve = _vec(REACH, 3)
    with pytest.raises(ValueError) as e:
        ve.reset(seed=seed)
    assert str(e.value) == message
    ve.close()


@pytest.mark.parametrize("seed", [1.5, "abc", -1, True, [1]])
def test_a_bad_single_seed_is_refused_by_name(seed):
    env = gymnasium.make(REACH)
    with pytest.raises(ValueError) as e:
        env.reset(seed=seed)
    assert str(e.value) == f"seed = {seed!r}: None or an integer >= 0"
    env.close()
