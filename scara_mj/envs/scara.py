"""Gymnasium environments on the step-wise simulation core.

``ScaraReach``: drive the tool along a random quintic to a random reachable target and
hold it there. ``ScaraPickPlace``: the pick-and-place world of a scenario (default: the
shipped three-box ``pick_and_place``), its weld grasp and boxes, the plan's reference.

One ``step`` is one control period of the scenario (1 ms for the shipped ones; the
``control_rate`` keyword changes it), simulated by :class:`scara_mj.sim.core.Simulation`
in MuJoCo at the scenario's physics rate.

Action modes (``action_mode=``), an action a in [-1, 1]^3 (an action outside it is clipped
to it, with one warning per environment through ``gymnasium.logger.warn``; a NaN or an
infinite entry is refused):

- ``"torque"``: joint forces a * force_limits (N m, N m, N); no controller.
- ``"residual"``: SDRE's force (the built-in, with the scenario's settings) plus
  ``residual_scale`` * a * force_limits: a learned policy starts from the model-based
  controller (a = 0 reproduces the scenario's SDRE run).
- ``"target"``: joint targets lower + (a + 1) / 2 (upper - lower), tracked by SDRE.

Grasp and release (pick-and-place) happen at the plan's events, as in every run of the
world (the weld switched on when the tool is on the box's top): the action space stays the
three joint forces, and a policy learns to move the arm, not when to close a gripper the
plan already times.

Observation (float64): measured q (3) and qd (3) (with the scenario's sensor noise, drawn
from the environment's seeded generator), the tool position (3, exact), the tool's target
(3: ScaraReach's target; pick-and-place: the plan's reference tool position now) and, for
pick-and-place, 1 while a box is held, else 0.

Reward per step: -(100 ``||tool - target||^2`` [m^2] + 0.01 ``||qd||^2`` + 0.001 ``||a||^2``); for
pick-and-place, +5 in the step of a grasp that took hold and -5 for one that missed, and at
the end of the episode +10 for every box placed within 5 mm (upright).
Termination (Gymnasium's meaning, a terminal state): the simulation failed (a non-finite
state, or MuJoCo reported the physics unstable: then the observation is the last one before
the step, since MuJoCo reset its data); reward -100, ``info["failed"]`` says why.
Truncation: the episode's time is up (ScaraReach 2 s, pick-and-place the plan's duration).

``reset(seed=)`` takes None or an integer >= 0 (a Python or NumPy integer). ``step`` before
the first ``reset`` raises ``gymnasium.error.ResetNeeded`` (as Gymnasium's ``OrderEnforcing``
wrapper does); ``step``, ``reset`` and ``render`` after ``close()`` raise
``gymnasium.error.ClosedEnvironmentError`` (closing twice is fine).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError, ResetNeeded

from ..control.trajectory import Hold, Quintic, Segment, Trajectory
from ..model.kinematics import forward_kinematics
from ..outputs.render import LiveRenderer
from ..scenarios import resolve_scenario
from ..sim.core import Simulation
from ..sim.errors import SimulationError, SimulationUnstable
from ..sim.plants import make_plant
from ..sim.scenario import NO_CONTROLLER, build_simulation, check_scenario, load_scenario, scenario_controller
from ..sim.worlds.pickplace import PickPlaceWorld

__all__ = ["ScaraReachEnv", "ScaraPickPlaceEnv", "ACTION_MODES", "register_envs", "step_reward"]

ACTION_MODES = ("torque", "residual", "target")
W_POS, W_VEL, W_ACT, PLACE_BONUS, GRASP_REWARD, FAIL_REWARD = 100.0, 0.01, 0.001, 10.0, 5.0, -100.0


def step_reward(pos_sq, vel_sq, act_sq):
    """The step's reward from the squared norms of the tool's error (m^2), the joint
    velocities and the action: -(100 pos_sq + 0.01 vel_sq + 0.001 act_sq) (floats or arrays:
    the single and the vector environments both sum it here)."""
    return -(W_POS * pos_sq + W_VEL * vel_sq + W_ACT * act_sq)


def _check_seed(seed, name: str = "seed") -> int | None:
    """One environment's seed as ``reset`` takes it (the single and the vector environments
    both check theirs here).

    Parameters
    ----------
    seed : None, int or numpy integer
        None: a fresh random seed; else an integer >= 0 (a bool is refused).
    name : str
        How the error names the value (``"seed"``, ``"seed[2]"``).

    Returns
    -------
    int or None
        The seed as a Python int (what Gymnasium's seeding takes), or None.

    Raises
    ------
    ValueError
        Anything else, naming ``name`` and the allowed forms.
    """
    if seed is None:
        return None
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)) and seed >= 0:
        return int(seed)
    raise ValueError(f"{name} = {seed!r}: None or an integer >= 0")


class _TargetReference(Segment):
    """The reference of ``target`` mode: a hold at the joint target the last action set
    (:meth:`set`)."""

    label, duration, live = "target", 0.0, True

    def __init__(self, q):
        self.q = np.asarray(q, float).copy()

    def set(self, q) -> None:
        self.q[:] = q

    def sample(self, t):
        return self.q.copy(), np.zeros(3), np.zeros(3)


class _ScaraEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario,
        *,
        action_mode: str = "residual",
        residual_scale: float = 0.2,
        control_rate: float | None = None,
        engine: str = "auto",
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
    ):
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode = {action_mode!r}: choose one of {', '.join(ACTION_MODES)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode = {render_mode!r}: choose None or 'rgb_array'")
        if (
            isinstance(residual_scale, bool)
            or not isinstance(residual_scale, (int, float))
            or not 0 < residual_scale <= 1
        ):
            raise ValueError(f"residual_scale = {residual_scale!r}: must lie in (0, 1]")
        sc = load_scenario(resolve_scenario(scenario))
        if control_rate is not None:
            sc = sc.with_sim(control_rate=float(control_rate))
        self.world = check_scenario(sc)  # the one world of the environment, checked
        scenario_controller(sc)
        self.scenario, self.action_mode, self.residual_scale = sc, action_mode, float(residual_scale)
        if engine not in ("auto", "python", "compiled"):
            raise ValueError(f"engine = {engine!r}: choose one of auto, python, compiled")
        self.engine = engine
        self.render_mode, self.width, self.height = render_mode, int(width), int(height)
        p = sc.params
        self.limits = np.asarray(p.force_limits, float)
        self.lower, self.upper = np.asarray(p.lower, float), np.asarray(p.upper, float)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float64)
        n = 12 + self.world.observation_size
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self.noise = (np.asarray(sc.sim.noise_std, float), np.asarray(sc.sim.velocity_noise_std, float))
        # (public: the vector environment draws the same observation noise)
        self.noisy_q, self.noisy_qd = bool(np.any(self.noise[0])), bool(np.any(self.noise[1]))
        self._obs = np.zeros(n)
        self._obs_arm = self._obs[:9]  # q, qd, tool: written by the simulation's step
        self.force_scale = self.limits * (1.0 if action_mode == "torque" else self.residual_scale)
        self._force_scale_values = self.force_scale.tolist()
        self._world_obs = self.world.observation_size > 0
        self.sim: Any = None  # the Simulation of the episode (made at reset)
        self._renderer = None
        # _ready: reset and not closed, the one check a step makes
        self._ready, self._closed = False, False
        self._clip_warned = False

    # ---- building a simulation (the subclasses say which) ------------------------------------
    def _controller(self):
        return None if self.action_mode == "torque" else scenario_controller(self.scenario)

    def _make_simulation(self, seed: int) -> Simulation:  # pragma: no cover - abstract
        raise NotImplementedError

    def target(self) -> np.ndarray:  # pragma: no cover - abstract
        """The tool target now, (3,) m (the observation's entries 9-11)."""
        raise NotImplementedError

    def mark_failed(self) -> None:
        """The episode's simulation failed (a driver stepping it, such as the vector
        environment, says so): the next step must be a reset."""
        self._failed = True

    # ---- the Gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self._closed:
            raise ClosedEnvironmentError("reset() after close(): this environment is closed; make a new one")
        super().reset(seed=_check_seed(seed))
        sim_seed = int(self.np_random.integers(0, 2**31 - 1))
        self.sim = self._make_simulation(sim_seed)
        self.sim.reset(seed=sim_seed)
        self._failed = False
        self._ready = True
        return self._observation(), self._info()

    def step(self, action):
        if not self._ready:
            if self._closed:
                raise ClosedEnvironmentError("step() after close(): this environment is closed; make a new one")
            raise ResetNeeded("step() before reset(): call reset() first")
        # The action as three Python floats: its checks, its clip and the reward's sums of
        # squares cost less that way than as numpy operations on three numbers, each paying
        # numpy's per-call overhead for three numbers' work (docs/guide/speed.md).
        try:
            a = action if type(action) is np.ndarray and action.dtype == np.float64 else np.asarray(action, np.float64)
            x = a.tolist() if a.shape == (3,) else None
        except (TypeError, ValueError):
            x = None
        # the sum: NaN or +-inf anywhere makes it non-finite
        if x is None or not math.isfinite(x[0] + x[1] + x[2]):
            raise ValueError(f"action = {action!r}: expected 3 finite numbers in [-1, 1] (shape (3,))")
        c = x
        if max(abs(x[0]), abs(x[1]), abs(x[2])) > 1.0:
            if not self._clip_warned:
                # Documented: the action is clipped to the action space; said once per environment.
                gymnasium.logger.warn(
                    f"action {x} lies outside the action space [-1, 1]^3: clipped to it "
                    f"(this warning is given once per environment)"
                )
                self._clip_warned = True
            c = [min(max(v, -1.0), 1.0) for v in x]
        try:
            # the arm's state after the step straight into the observation's first 9 entries
            if self.action_mode != "target":
                s = self._force_scale_values  # torque, or the residual on SDRE
                self.sim.step(1, force=np.array([c[0] * s[0], c[1] * s[1], c[2] * s[2]]), observe=self._obs_arm)
            else:
                a = np.array(c)
                self.target_reference.set(self.lower + 0.5 * (a + 1.0) * (self.upper - self.lower))
                self.sim.step(1, observe=self._obs_arm)
        except SimulationError as e:
            self._failed = True
            if isinstance(e, SimulationUnstable):
                # MuJoCo reset its data: no state follows the step; the observation stays the
                # last one (the state before it)
                obs = self._obs.copy()
            else:
                obs = np.nan_to_num(self._observation(), nan=0.0, posinf=0.0, neginf=0.0)
            return obs, FAIL_REWARD, True, False, {**self._info(), "failed": str(e)}
        obs = self._observation(arm_observed=True)
        o = obs.tolist()
        e0, e1, e2 = o[6] - o[9], o[7] - o[10], o[8] - o[11]
        vel_sq = o[3] * o[3] + o[4] * o[4] + o[5] * o[5]
        reward = step_reward(e0 * e0 + e1 * e1 + e2 * e2, vel_sq, c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
        reward += self.event_reward()
        truncated = self.sim.done
        info = self._info()
        if truncated:
            reward += self.final_bonus(info)
        return obs, reward, False, truncated, info

    def render(self):
        if self._closed:
            raise ClosedEnvironmentError("render() after close(): this environment is closed; make a new one")
        if self.render_mode is None:
            # as Gymnasium's own environments do: say why nothing is returned
            gymnasium.logger.warn(
                "render() called on an environment made without render_mode: nothing to "
                "render; make it with render_mode='rgb_array' (gymnasium.make(id, "
                "render_mode='rgb_array'))"
            )
            return None
        if self.sim is None:
            gymnasium.logger.warn("render() before reset(): nothing to render yet")
            return None
        if self._renderer is None:
            self._renderer = LiveRenderer(self.sim.plant.m, self.width, self.height)
        return self._renderer.frame(self.sim.plant.d, marker=self.target())

    def close(self):
        # closing twice is fine; a closed environment refuses reset, step and render
        self._ready, self._closed = False, True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ---- pieces ----------------------------------------------------------------------------------
    def _observation(self, arm_observed: bool = False) -> np.ndarray:
        """The observation (a copy); ``arm_observed``: the step has written the arm's true q,
        qd and tool point into its first 9 entries (``Simulation.step(observe=...)``)."""
        obs = self._obs
        if not arm_observed:
            self.sim.observe_into(self._obs_arm)
        if self.noisy_q:
            obs[0:3] += self.np_random.normal(0.0, self.noise[0])
        if self.noisy_qd:
            obs[3:6] += self.np_random.normal(0.0, self.noise[1])
        obs[9:12] = self.target()
        if self._world_obs:
            obs[12:] = self.world.observation(self.sim.plant)
        return obs.copy()

    def _info(self) -> dict:
        return {"t": self.sim.time, "action_mode": self.action_mode}

    def final_bonus(self, info: dict) -> float:
        """The reward added at the episode's last step (``info``: the step's info). Default 0."""
        return 0.0

    def event_reward(self) -> float:
        """The reward of this step's world events (a grasp). Default 0."""
        return 0.0


class ScaraReachEnv(_ScaraEnv):
    """Reach a random reachable target along a random quintic (1 s), then hold it (to 2 s).

    Keywords: ``scenario`` (the arm, controller and rates; default the shipped
    ``paper_path``), ``action_mode``, ``residual_scale``, ``control_rate``, ``render_mode``,
    ``width``, ``height`` (of the rgb_array frames), ``engine`` (the simulation core's loop:
    "auto" by default, each step one packed compiled call where the run allows it (no
    sensor noise, no hooks, a built-in law or none), else the Python step; "python" the
    Python step always, whose SDRE differs from the compiled one by rounding (below 1e-9 in
    the states over an episode); the vector environments batch the compiled one).

    The episodes share one MuJoCo arm (``env.sim.plant``): a reset clears its state, so the
    ``Simulation`` of an earlier episode keeps its log but no longer its final state."""

    EPISODE_S, MOVE_S = 2.0, 1.0

    def __init__(self, scenario="paper_path", **kwargs):
        super().__init__(scenario, **kwargs)
        self._plant = None

    def _make_simulation(self, seed: int) -> Simulation:
        s, p = self.scenario.sim, self.scenario.params
        margin = 0.1 * (self.upper - self.lower)
        q0 = self.np_random.uniform(self.lower + margin, self.upper - margin)
        qf = self.np_random.uniform(self.lower + margin, self.upper - margin)
        self.q_target = qf
        self.tool_target = forward_kinematics(p, qf)[:3, 3]
        if self.action_mode == "target":
            self.target_reference = _TargetReference(q0)
            traj: Any = self.target_reference
        else:
            traj = Trajectory(
                [Quintic(q0, qf, self.MOVE_S, label="reach"), Hold(qf, self.EPISODE_S - self.MOVE_S, label="hold")]
            )
        if self._plant is None:
            # one MuJoCo arm for every episode (the reset clears its MjData as a new one
            # starts): building the model again was a large share of a reset
            self._plant = make_plant("mujoco", p, physics_rate=s.physics_rate, integrator=s.integrator)
        return Simulation(
            p,
            self._controller(),
            traj,
            duration=self.EPISODE_S,
            plant=self._plant,
            control_rate=s.control_rate,
            physics_rate=s.physics_rate,
            integrator=s.integrator,
            q0=q0,
            noise_std=s.noise_std,
            velocity_noise_std=s.velocity_noise_std,
            delay_steps=s.delay_steps,
            seed=seed,
            engine=self.engine,
        )

    def target(self) -> np.ndarray:
        """The episode's target point, (3,) m."""
        return self.tool_target


class ScaraPickPlaceEnv(_ScaraEnv):
    """The pick-and-place world of ``scenario`` (default the shipped ``pick_and_place``);
    the episode lasts the plan. Keywords as :class:`ScaraReachEnv`."""

    def __init__(self, scenario="pick_and_place", **kwargs):
        super().__init__(scenario, **kwargs)
        if not isinstance(self.world, PickPlaceWorld):
            raise ValueError(
                f"{self.scenario.source}: ScaraPickPlace needs a pick_and_place world, not {self.world.name!r}"
            )

    def _make_simulation(self, seed: int) -> Simulation:
        ctrl = self._controller()
        target = self.target_reference = _TargetReference(self.world.q0) if self.action_mode == "target" else None
        sim, self.world = build_simulation(
            self.scenario,
            controller=NO_CONTROLLER if ctrl is None else ctrl,
            seed=seed,
            engine=self.engine,
            world=self.world,
            reference=target,
        )
        self._seen_events = 0
        self.plan = self.world.plan()
        return sim

    def target(self) -> np.ndarray:
        """The tool point of the plan now, (3,) m."""
        q_ref = self.plan.sample(self.sim.time)[0]
        return forward_kinematics(self.scenario.params, q_ref)[:3, 3]

    def event_reward(self) -> float:
        """+5 for a grasp that took hold, -5 for one that missed (the tool farther than the
        grasp tolerance from the box's top), in the step where the plan's event fell."""
        new = self.sim.events[self._seen_events :]
        self._seen_events = len(self.sim.events)
        return sum(GRASP_REWARD if ev.get("ok") else -GRASP_REWARD for ev in new if ev.get("kind") == "grasp")

    def final_bonus(self, info: dict) -> float:
        """+PLACE_BONUS for each box placed at the episode's end; ``info["objects"]`` the
        world's results per box."""
        objs = self.world.results(self.sim.plant, self.sim.events)["objects"]
        info["objects"] = objs
        return PLACE_BONUS * sum(o["placed"] for o in objs)


def register_envs() -> None:
    """Register ``scara_mj/ScaraReach-v0`` and ``scara_mj/ScaraPickPlace-v0`` (namespaced ids,
    ``module:Class`` entry points; ``gymnasium.make_vec(..., vectorization_mode=
    "vector_entry_point")`` makes the native vector environments of :mod:`scara_mj.envs.vector`),
    once."""
    for name, cls in (("ScaraReach-v0", "ScaraReach"), ("ScaraPickPlace-v0", "ScaraPickPlace")):
        env_id = f"scara_mj/{name}"
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=f"scara_mj.envs.scara:{cls}Env",
                vector_entry_point=f"scara_mj.envs.vector:{cls}VectorEnv",
            )
