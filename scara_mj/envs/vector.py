"""Native vector environments: N arms stepped together in one parallel compiled call.

``gymnasium.make_vec("scara_mj/ScaraReach-v0", num_envs=64,
vectorization_mode="vector_entry_point")`` (or ``"scara_mj/ScaraPickPlace-v0"``) gives a
:class:`ScaraReachVectorEnv` / :class:`ScaraPickPlaceVectorEnv`: the single environments'
episodes (targets, plans, rewards, observations, action modes; see
:mod:`scara_mj.envs.scara`), the physics and the built-in laws of every sub-environment in
one numba call per step on ``threads`` threads (:class:`scara_mj.sim.batch.StepBatch`), no
Python per sub-environment except where an episode ends or a hook acts.

Action: (num_envs, 3) in [-1, 1] (clipped, one warning). Observation: (num_envs, n), each
row what the single environment observes. Rewards, terminations, truncations: (num_envs,).
Episode end: Gymnasium 1.x's next-step autoreset (``metadata["autoreset_mode"]``): the step
after a sub-environment terminated or was truncated resets it, returns its first
observation with reward 0 and both flags False, and ignores its action. Seeds:
``reset(seed=s)`` seeds sub-environment i with s + i (a list: one each), as Gymnasium's
``SyncVectorEnv`` does. A sub-environment whose simulation failed terminates as the single
one does (reward -100, the observation of a blow-up the one before it) and
``infos["failed"]`` (with its mask ``infos["_failed"]``) holds why. ``render()``: the
``rgb_array`` frames of ``render_envs`` (default the first), a tuple.

Arguments: ``num_envs``, ``threads`` (default every core), ``render_envs``, and the single
environment's keywords (``scenario``, ``action_mode``, ``residual_scale``, ``control_rate``,
``render_mode``, ``width``, ``height``).

Each sub-environment follows the single one (default ``engine="auto"``: its laws compiled)
to the last bit; the single environment's ``engine="python"`` differs from it by the
compiled SDRE's rounding (below 1e-9 in the joint states over an episode). Version history:
v0, the first.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .._blas import single_threaded_blas
from .._numba import njit
from ..model.kinematics import tool_positions
from ..sim.batch import StepBatch
from ..sim.errors import SimulationUnstable
from .scara import FAIL_REWARD, ScaraPickPlaceEnv, ScaraReachEnv, step_reward

__all__ = ["ScaraReachVectorEnv", "ScaraPickPlaceVectorEnv"]

_step_reward = njit(step_reward)  # the one formula, compiled for the loop below


@njit
def _rewards_into(obs, a, out):
    """Each row's step reward from its observation (tool 6:9, target 9:12, qd 3:6) and
    action: the single environment's squared norms, summed in its order (one compiled call
    for every row instead of a dozen numpy operations)."""
    for i in range(obs.shape[0]):
        e0, e1, e2 = obs[i, 6] - obs[i, 9], obs[i, 7] - obs[i, 10], obs[i, 8] - obs[i, 11]
        v0, v1, v2 = obs[i, 3], obs[i, 4], obs[i, 5]
        a0, a1, a2 = a[i, 0], a[i, 1], a[i, 2]
        out[i] = _step_reward(e0 * e0 + e1 * e1 + e2 * e2, v0 * v0 + v1 * v1 + v2 * v2, a0 * a0 + a1 * a1 + a2 * a2)


class _ScaraVectorEnv(VectorEnv):
    env_class: Any = None
    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, *, threads: int | None = None, render_envs=(0,), **kwargs):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or not 1 <= num_envs <= 65536:
            raise ValueError(f"num_envs = {num_envs!r}: an integer in [1, 65536]")
        kwargs.pop("max_episode_steps", None)  # set by the registry; the episodes end themselves
        self.envs = [self.env_class(engine="auto", **kwargs) for _ in range(num_envs)]
        one = self.envs[0]
        self.num_envs = num_envs
        self.render_mode = one.render_mode
        self.render_envs = tuple(int(i) for i in render_envs)
        if any(not 0 <= i < num_envs for i in self.render_envs):
            raise ValueError(f"render_envs = {render_envs!r}: indices in [0, {num_envs})")
        self.single_action_space, self.single_observation_space = one.action_space, one.observation_space
        self.action_space = batch_space(one.action_space, num_envs)
        self.observation_space = batch_space(one.observation_space, num_envs)
        self.batch = StepBatch(num_envs, threads)
        self._scale = one._force_scale
        self._mode = one.action_mode
        self._needs_reset = np.ones(num_envs, bool)
        self._targets = np.zeros((num_envs, 3))
        self._obs = np.zeros((num_envs, one.observation_space.shape[0]))
        self._r = np.zeros(num_envs)
        self._clip_warned = False
        self._noisy = one._noisy_q or one._noisy_qd
        self._dt = 1.0 / one.scenario.sim.control_rate

    # ---- reset ----------------------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds for {self.num_envs} environments")
        infos: dict = {}
        for i, s in enumerate(seeds):
            self._reset_one(i, s, options)
        self._needs_reset[:] = False
        infos = {"t": np.zeros(self.num_envs), "_t": np.ones(self.num_envs, bool)}
        return self._obs.copy(), infos

    def _reset_one(self, i: int, seed, options=None) -> None:
        env = self.envs[i]
        with single_threaded_blas():  # see scara_mj._blas: a reset solves small CAREs
            obs, _ = env.reset(seed=seed, options=options)
        self.batch.set(i, env.sim)
        self._obs[i] = obs
        self._targets[i] = env._target()

    # ---- step -----------------------------------------------------------------------------------
    def step(self, actions):
        a = actions if type(actions) is np.ndarray and actions.dtype == np.float64 else np.asarray(actions, np.float64)
        # one reduction for both checks: the largest |a| is NaN or inf if any entry is
        big = float(np.abs(a).max()) if a.shape == (self.num_envs, 3) else math.nan
        if not math.isfinite(big):
            raise ValueError(f"actions: expected ({self.num_envs}, 3) finite numbers in [-1, 1], got shape {a.shape}")
        if not self._clip_warned and big > 1.0:
            gymnasium.logger.warn(
                "actions outside the action space [-1, 1]^3: clipped to it (this warning is given once)"
            )
            self._clip_warned = True
            a = np.clip(a, -1.0, 1.0)
        elif self._clip_warned:
            a = np.clip(a, -1.0, 1.0)
        n = self.num_envs
        rewards = np.zeros(n)
        terminated, truncated = np.zeros(n, bool), np.zeros(n, bool)
        restart = self._needs_reset
        if restart.any():
            for i in np.flatnonzero(restart):
                self._reset_one(i, None)
        go = ~restart
        b = self.batch
        if self._mode == "target":
            for i in np.flatnonzero(go):
                env = self.envs[i]
                env._target_ref.set(env.lower + 0.5 * (a[i] + 1.0) * (env.upper - env.lower))
            b.force[:] = 0.0
        else:
            np.multiply(a, self._scale, out=b.force)
        errors = b.step(go)
        obs = self._obs
        failed = [i for i, e in enumerate(errors) if e is not None] if errors.count(None) != n else []
        # a blow-up: MuJoCo reset that sub-environment's data, so its row keeps the last
        # observation (the state before the step), as the single environment does
        before = {i: obs[i].copy() for i in failed if isinstance(errors[i], SimulationUnstable)}
        every = bool(go.all())
        rows = slice(None) if every else np.flatnonzero(go)
        obs[rows, 0:3], obs[rows, 3:6], obs[rows, 6:9] = b.q[rows], b.qd[rows], b.tool[rows]
        if self._noisy:
            for i in np.flatnonzero(go):
                env = self.envs[i]
                if env._noisy_q:
                    obs[i, 0:3] += env.np_random.normal(0.0, env.noise[0])
                if env._noisy_qd:
                    obs[i, 3:6] += env.np_random.normal(0.0, env.noise[1])
        idx = np.arange(n) if every else rows
        self._update_targets(idx)
        obs[rows, 9:12] = self._targets[rows]
        self._world_observation(idx, obs)
        r = self._r
        _rewards_into(obs, a, r)  # the single environment's sums, in its order
        extra = self._event_rewards(idx)
        rewards[rows] = r[rows] if extra is None else r[rows] + extra
        for i in failed:
            self.envs[i]._failed = True
            obs[i] = before[i] if i in before else np.nan_to_num(obs[i], nan=0.0, posinf=0.0, neginf=0.0)
            rewards[i], terminated[i] = FAIL_REWARD, True
        ended = b.k >= b.n_steps
        if ended.any() or failed:
            ended &= go & ~terminated
            truncated[ended] = True
            for i in np.flatnonzero(ended | terminated):
                b.sync(i)  # the episode's last state in its plant (results, a render)
            for i in np.flatnonzero(ended):
                rewards[i] += self.envs[i]._final_bonus({})
        self._needs_reset = terminated | truncated
        infos = {"t": b.k * self._dt, "_t": np.ones(n, bool)}
        if failed:  # why, per failed sub-environment (Gymnasium's vector info: values and a mask)
            why, mask = np.full(n, None, dtype=object), np.zeros(n, bool)
            for i in failed:
                why[i], mask[i] = str(errors[i]), True
            infos["failed"], infos["_failed"] = why, mask
        return obs.copy(), rewards, terminated, truncated, infos

    # ---- what the worlds add ----------------------------------------------------------------------
    def _update_targets(self, rows) -> None:
        """Targets that move during an episode (pick-and-place: the plan's tool point now)."""

    def _world_observation(self, rows, obs) -> None:
        """The world's entries of the observation (pick-and-place: a box held)."""

    def _event_rewards(self, rows) -> np.ndarray | None:
        """Rewards of the world's events in this step, per row of ``rows`` (None: none)."""
        return None

    # ---- rendering and closing ----------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() called on a vector environment made without render_mode='rgb_array'")
            return None
        for i in self.render_envs:
            self.batch.sync(i)
        return tuple(self.envs[i].render() for i in self.render_envs)

    def close_extras(self, **kwargs):
        for env in self.envs:
            env.close()


class ScaraReachVectorEnv(_ScaraVectorEnv):
    """``num_envs`` :class:`~scara_mj.envs.scara.ScaraReachEnv` episodes stepped together."""

    env_class = ScaraReachEnv


class ScaraPickPlaceVectorEnv(_ScaraVectorEnv):
    """``num_envs`` :class:`~scara_mj.envs.scara.ScaraPickPlaceEnv` episodes stepped together."""

    env_class = ScaraPickPlaceEnv

    def _update_targets(self, rows) -> None:
        if len(rows) == 0:
            return
        t = self.batch.k[rows] * self._dt
        q_ref = np.array([self.envs[i].plan.sample(float(ti))[0] for i, ti in zip(rows, t)])
        self._targets[rows] = tool_positions(self.envs[0].scenario.params, q_ref)

    def _world_observation(self, rows, obs) -> None:
        for i in rows:  # a box held: the world's grasp state (hooks ran with the simulation told)
            env = self.envs[i]
            obs[i, 12:] = env.world.observation(env.sim.plant)

    def _event_rewards(self, rows) -> np.ndarray:
        # the single environment's own count of this step's grasps (it remembers what it saw)
        return np.array([float(self.envs[i]._event_reward()) for i in rows])
