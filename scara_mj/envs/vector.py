"""Native vector environments: N arms stepped together in one parallel compiled call.

``gymnasium.make_vec("scara_mj/ScaraReach-v0", num_envs=64,
vectorization_mode="vector_entry_point")`` (or ``"scara_mj/ScaraPickPlace-v0"``) gives a
:class:`ScaraReachVectorEnv` / :class:`ScaraPickPlaceVectorEnv`: the single environments'
episodes (targets, plans, rewards, observations, action modes; see
:mod:`scara_mj.envs.scara`), each sub-environment a single environment whose task
(``env.task``: the reach world, or pick-and-place's terms) gives the targets, the observation
noise and the event rewards, the physics and the built-in laws of every sub-environment in
one numba call per step on ``threads`` threads (:class:`scara_mj.sim.engine.Stepper`), no
Python per sub-environment except where an episode ends or a hook acts.

Action: (num_envs, 3) in [-1, 1] (clipped, one warning; a NaN or an infinite entry is
refused, naming it). Observation: (num_envs, n), each row what the single environment
observes. Rewards, terminations, truncations: (num_envs,). Episode end: Gymnasium 1.x's
next-step autoreset (``metadata["autoreset_mode"]``): the step after a sub-environment
terminated or was truncated resets it, returns its first observation with reward 0 and
both flags False, and ignores its action. ``reset(options={"reset_mask": m})`` (m a numpy
bool array of shape (num_envs,)) resets only the sub-environments where m is True, as
Gymnasium's ``SyncVectorEnv`` does: the others keep their state, their last observation
and a pending autoreset. Seeds: ``reset(seed=s)`` seeds sub-environment i with s + i (a
list: one each, an entry None or an integer >= 0), as ``SyncVectorEnv`` does. ``step``
before the first ``reset`` raises ``gymnasium.error.ResetNeeded``; ``step``, ``reset`` and
``render`` after ``close()`` raise ``gymnasium.error.ClosedEnvironmentError`` (closing twice
is fine). A sub-environment whose simulation failed terminates as the single one does
(reward -100, the observation of a blow-up the one before it) and ``infos["failed"]``
(with its mask ``infos["_failed"]``) holds why. ``render()``: the ``rgb_array`` frames of
``render_envs`` (default the first), a tuple.

Arguments: ``num_envs``, ``threads`` (default every core), ``render_envs``, and the single
environment's keywords (``scenario``, ``action_mode``, ``residual_scale``, ``control_rate``,
``render_mode``, ``width``, ``height``).

Each sub-environment follows the single one (default ``engine="auto"``: its laws compiled)
to the last bit; the single environment's ``engine="python"`` differs from it by the
compiled SDRE's rounding (below 1e-9 in the joint states over an episode). Version history:
v0, the first (since then: ``reset_mask``, the refusals before ``reset`` and after
``close``).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .._blas import single_threaded_blas
from .._numba import njit
from ..model.kinematics import tool_positions
from ..model.params import JOINT_NAMES
from ..sim.engine import Stepper
from ..sim.errors import SimulationUnstable
from ..sim.worlds.reach import step_reward
from .scara import FAIL_REWARD, ScaraPickPlaceEnv, ScaraReachEnv, _check_seed

__all__ = ["ScaraReachVectorEnv", "ScaraPickPlaceVectorEnv"]

_step_reward = njit(step_reward)  # the reach task's formula, compiled for the loop below


@njit
def _rewards_into(obs, a, out):
    """Each row's step reward from its observation (tool 6:9, target 9:12, qd 3:6) and
    action: the squared norms of :meth:`ReachTerms.reward <scara_mj.sim.worlds.reach.ReachTerms.reward>`,
    summed in its order (one compiled call for every row instead of a dozen numpy operations)."""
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
        self.batch = Stepper(num_envs, threads)
        self._scale = one.force_scale
        self._mode = one.action_mode
        self._needs_reset = np.zeros(num_envs, bool)  # the next step resets it (its episode ended)
        self._was_reset = np.zeros(num_envs, bool)  # reset at least once (a mask may leave some out)
        self._ready = False  # every sub-environment reset, and not closed: the one check a step makes
        self._targets = np.zeros((num_envs, 3))
        self._obs = np.zeros((num_envs, one.observation_space.shape[0]))
        self._r = np.zeros(num_envs)
        self._clip_warned = False
        self._noisy = one.task.noisy_q or one.task.noisy_qd
        self._dt = 1.0 / one.scenario.sim.control_rate

    # ---- reset ----------------------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        """Reset every sub-environment, or those of ``options["reset_mask"]``.

        Parameters
        ----------
        seed : None, int or list
            None: fresh random seeds; an integer s >= 0: sub-environment i gets s + i; a list
            (or tuple) of ``num_envs`` entries, each None or an integer >= 0.
        options : dict, optional
            ``"reset_mask"``: a numpy bool array of shape (num_envs,) with at least one True;
            only those sub-environments reset (with their seeds), the others keep their
            state, their observation (returned as the last step returned it) and a pending
            autoreset. The other options go to each sub-environment's ``reset``.

        Returns
        -------
        obs : ndarray, shape (num_envs, n)
        infos : dict
            ``"t"`` (s, 0 where reset) and its mask ``"_t"``: the sub-environments reset.

        Raises
        ------
        ValueError
            A seed or a mask of another form (named).
        gymnasium.error.ClosedEnvironmentError
            After :meth:`close`.
        """
        if self.closed:
            raise ClosedEnvironmentError("reset() after close(): this vector environment is closed; make a new one")
        n = self.num_envs
        seeds = self._seeds(seed)
        mask = None
        if options is not None and "reset_mask" in options:
            mask = self._reset_mask(options["reset_mask"])
            options = {k: v for k, v in options.items() if k != "reset_mask"}  # the caller's dict untouched
        rows = range(n) if mask is None else np.flatnonzero(mask)
        for i in rows:
            if self.batch.sims[i] is not None:
                self.batch.sync(int(i))  # an episode cut short: its Simulation keeps its whole log
            self._reset_one(int(i), seeds[i], options)
        done = np.ones(n, bool) if mask is None else mask.copy()
        self._needs_reset[done] = False
        self._was_reset |= done
        self._ready = bool(self._was_reset.all())
        infos = {"t": np.zeros(n), "_t": done}
        return self._obs.copy(), infos

    def _seeds(self, seed) -> list:
        """``reset``'s seed as one per sub-environment (Gymnasium's forms), or a ValueError."""
        n = self.num_envs
        forms = f"None, an integer >= 0 (sub-environment i gets seed + i) or a list of {n} (integers >= 0 or None)"
        if seed is None:
            return [None] * n
        if isinstance(seed, (list, tuple)) or (isinstance(seed, np.ndarray) and seed.ndim == 1):
            if len(seed) != n:
                raise ValueError(f"seed: {len(seed)} seeds for {n} environments; give {forms}")
            return [_check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
        try:
            s0 = _check_seed(seed)
        except ValueError:
            s0 = None  # (seed is not None here)
        if s0 is None:
            raise ValueError(f"seed = {seed!r}: {forms}")
        return [s0 + i for i in range(n)]

    def _reset_mask(self, mask) -> np.ndarray:
        """``options["reset_mask"]`` checked as Gymnasium's vector environments check it."""
        n = self.num_envs
        if not isinstance(mask, np.ndarray):
            got = f"a {type(mask).__name__}"
        elif mask.dtype != np.bool_:
            got = f"dtype {mask.dtype}"
        elif mask.shape != (n,):
            got = f"shape {mask.shape}"
        elif not mask.any():
            got = "no True entry"
        else:
            return mask
        raise ValueError(
            f"options['reset_mask']: expected a numpy bool array of shape ({n},) with at least one True, got {got}"
        )

    def _reset_one(self, i: int, seed, options=None) -> None:
        env = self.envs[i]
        with single_threaded_blas():  # see scara_mj._blas: a reset solves small CAREs
            obs, _ = env.reset(seed=seed, options=options)
        self.batch.set(i, env.sim)
        self._obs[i] = obs
        self._targets[i] = env.target()

    # ---- step -----------------------------------------------------------------------------------
    def step(self, actions):
        if not self._ready:
            self._refuse_step()
        a = self._checked_actions(actions)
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
                env.target_reference.set(env.lower + 0.5 * (a[i] + 1.0) * (env.upper - env.lower))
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
                env.task.observation_noise(obs[i, 0:3], obs[i, 3:6], env.np_random)
        idx = np.arange(n) if every else rows
        self._update_targets(idx)
        obs[rows, 9:12] = self._targets[rows]
        self._world_observation(idx, obs)
        r = self._r
        _rewards_into(obs, a, r)  # the single environment's sums, in its order
        extra = self._event_rewards(idx)
        rewards[rows] = r[rows] if extra is None else r[rows] + extra
        for i in failed:
            self.envs[i].mark_failed()
            obs[i] = before[i] if i in before else np.nan_to_num(obs[i], nan=0.0, posinf=0.0, neginf=0.0)
            rewards[i], terminated[i] = FAIL_REWARD, True
        ended = b.k >= b.n_steps
        if ended.any() or failed:
            ended &= go & ~terminated
            truncated[ended] = True
            for i in np.flatnonzero(ended | terminated):
                b.sync(i)  # the episode's last state in its plant (results, a render)
            for i in np.flatnonzero(ended):
                env = self.envs[i]
                rewards[i] += env.task.final_reward(env.sim.plant, env.sim.events)[0]
        self._needs_reset = terminated | truncated
        infos = {"t": b.k * self._dt, "_t": np.ones(n, bool)}
        if failed:  # why, per failed sub-environment (Gymnasium's vector info: values and a mask)
            why, mask = np.full(n, None, dtype=object), np.zeros(n, bool)
            for i in failed:
                why[i], mask[i] = str(errors[i]), True
            infos["failed"], infos["_failed"] = why, mask
        return obs.copy(), rewards, terminated, truncated, infos

    def _checked_actions(self, actions):
        """``actions`` as a (num_envs, 3) float array inside the action box: refused when not
        finite or of another shape, clipped (one warning) when outside [-1, 1]."""
        try:
            a = (
                actions
                if type(actions) is np.ndarray and actions.dtype == np.float64
                else np.asarray(actions, np.float64)
            )
        except (TypeError, ValueError):
            a = None
        # one reduction for both checks: the largest |a| is NaN or inf if any entry is
        big = float(np.abs(a).max()) if a is not None and a.shape == (self.num_envs, 3) else math.nan
        if not math.isfinite(big):
            self._refuse_actions(actions, a)
        if not self._clip_warned and big > 1.0:
            gymnasium.logger.warn(
                "actions outside the action space [-1, 1]^3: clipped to it (this warning is given once)"
            )
            self._clip_warned = True
            a = np.clip(a, -1.0, 1.0)
        elif self._clip_warned:
            a = np.clip(a, -1.0, 1.0)
        return a

    def _refuse_step(self):
        if self.closed:
            raise ClosedEnvironmentError("step() after close(): this vector environment is closed; make a new one")
        never = np.flatnonzero(~self._was_reset).tolist()
        if len(never) == self.num_envs:
            raise ResetNeeded("step() before reset(): call reset() first")
        raise ResetNeeded(
            f"step() with sub-environments {never} never reset (a reset_mask left them out): reset them first"
        )

    def _refuse_actions(self, actions, a):
        shape = (self.num_envs, 3)
        if a is None or a.shape != shape:
            got = f"shape {a.shape}" if a is not None else repr(actions)
            raise ValueError(f"actions: expected {shape} finite numbers in [-1, 1], got {got}")
        i, j = (int(x) for x in np.argwhere(~np.isfinite(a))[0])
        raise ValueError(
            f"action[{i}, {j}] = {a[i, j]}: actions must be finite (sub-environment {i}, joint {JOINT_NAMES[j]})"
        )

    # ---- what the worlds add ----------------------------------------------------------------------
    def _update_targets(self, rows) -> None:
        """Targets that move during an episode (pick-and-place: the plan's tool point now)."""

    def _world_observation(self, rows, obs) -> None:
        """The world's entries of the observation (pick-and-place: a box held)."""

    def _event_rewards(self, rows) -> np.ndarray | None:
        """Rewards of the world's events in this step, per row of ``rows`` (None: none, the
        reach world's; asking its task each row would cost Python per sub-environment)."""
        return None

    # ---- rendering and closing ----------------------------------------------------------------------
    def render(self):
        if self.closed:
            raise ClosedEnvironmentError("render() after close(): this vector environment is closed; make a new one")
        if self.render_mode is None:
            gymnasium.logger.warn("render() called on a vector environment made without render_mode='rgb_array'")
            return None
        for i in self.render_envs:
            self.batch.sync(i)
        return tuple(self.envs[i].render() for i in self.render_envs)

    def close_extras(self, **kwargs):
        self._ready = False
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
        # each task's own count of this step's grasps (it remembers what it saw)
        return np.array([float(self.envs[i].task.event_reward(self.envs[i].sim.events)) for i in rows])
