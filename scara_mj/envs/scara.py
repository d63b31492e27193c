"""Gymnasium environments on the step-wise simulation core.

``ScaraReach``: the reach world of a scenario (:mod:`scara_mj.sim.worlds.reach`; default: the
shipped ``reach``): the tool along a random quintic to a random reachable target, held there.
``ScaraPickPlace``: the pick-and-place world of a scenario (default: the shipped three-box
``pick_and_place``), its weld grasp and boxes, the plan's reference. Both are built as every
run is: scenario -> world (:func:`scara_mj.sim.scenario.check_scenario`, once per environment)
-> :func:`scara_mj.sim.scenario.build_simulation` (at each reset).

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

Reward per step (the task's :class:`~scara_mj.sim.worlds.reach.ReachTerms`, ``env.task``): -(100
``||tool - target||^2`` [m^2] + 0.01 ``||qd||^2`` + 0.001 ``||a||^2``); for pick-and-place, +5
in the step of a grasp that took hold and -5 for one that missed, and at the end of the
episode +10 for every box placed within 5 mm (upright).
Termination (Gymnasium's meaning, a terminal state): the simulation failed (a non-finite
state, or MuJoCo reported the physics unstable: then the observation is the last one before
the step, since MuJoCo reset its data); reward -100, ``info["failed"]`` says why.
Truncation: the episode's time is up (the plan's duration: ScaraReach's move and hold, 2 s
by default; pick-and-place its plan's).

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

from ..control.trajectory import Segment, Trajectory
from ..model.kinematics import forward_kinematics
from ..model.params import ScaraParams
from ..outputs.render import LiveRenderer
from ..scenarios import resolve_scenario
from ..sim.core import Simulation
from ..sim.errors import SimulationError, SimulationUnstable
from ..sim.scenario import NO_CONTROLLER, Scenario, build_simulation, check_scenario, load_scenario, scenario_controller
from ..sim.worlds.pickplace import PickPlaceWorld
from ..sim.worlds.reach import KEYS as REACH_KEYS
from ..sim.worlds.reach import W_ACT as W_ACT  # the reward's weights, importable from here as before
from ..sim.worlds.reach import W_POS as W_POS
from ..sim.worlds.reach import W_VEL as W_VEL
from ..sim.worlds.reach import ReachTerms, ReachWorld, reach_scenario, step_reward

__all__ = ["ScaraReachEnv", "ScaraPickPlaceEnv", "ACTION_MODES", "register_envs", "step_reward"]

ACTION_MODES = ("torque", "residual", "target")
PLACE_BONUS, GRASP_REWARD, FAIL_REWARD = 10.0, 5.0, -100.0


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


class PickPlaceTerms(ReachTerms):
    """ScaraPickPlace's task: the reaching task's reward and observation noise toward the
    plan's tool point now, +-GRASP_REWARD for each grasp and PLACE_BONUS for each box placed.

    Parameters
    ----------
    params : ScaraParams
        The scenario's arm (the plan's tool point is computed on it).
    noise_std, velocity_noise_std : sequences of 3 floats
        The observation noise (:class:`~scara_mj.sim.worlds.reach.ReachTerms`).

    Attributes
    ----------
    world : PickPlaceWorld or None
        The episode's world (:meth:`begin`).
    plan : Trajectory or None
        Its plan.
    """

    def __init__(self, params: ScaraParams, noise_std=(0.0, 0.0, 0.0), velocity_noise_std=(0.0, 0.0, 0.0)):
        super().__init__(noise_std, velocity_noise_std)
        self.params = params
        self.world: PickPlaceWorld | None = None
        self.plan: Trajectory | None = None
        self.seen = 0  # the run's events already rewarded

    def begin(self, world: PickPlaceWorld, plan: Trajectory) -> None:
        """A new episode: its world (the grasp's) and plan; no event rewarded yet."""
        self.world, self.plan, self.seen = world, plan, 0

    def target(self, t: float) -> np.ndarray:
        """The tool point of the plan at ``t`` (s), (3,) m."""
        assert self.plan is not None, "begin() first"
        q_ref = self.plan.sample(t)[0]
        return forward_kinematics(self.params, q_ref)[:3, 3]

    def event_reward(self, events) -> float:
        """+5 for a grasp that took hold, -5 for one that missed (the tool farther than the
        grasp tolerance from the box's top), among the events since the last call."""
        new = events[self.seen :]
        self.seen = len(events)
        return sum(GRASP_REWARD if ev.get("ok") else -GRASP_REWARD for ev in new if ev.get("kind") == "grasp")

    def final_reward(self, plant, events) -> tuple[float, dict]:
        """PLACE_BONUS for each box placed, and ``{"objects": ...}``: the world's results per
        box (for the last step's info)."""
        assert self.world is not None, "begin() first"
        objs = self.world.results(plant, events)["objects"]
        return PLACE_BONUS * sum(o["placed"] for o in objs), {"objects": objs}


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
        sc = self._task_scenario(sc)
        self.world = check_scenario(sc)  # the one world of the environment, checked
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
        self.task: ReachTerms = self._make_task()
        self._noisy = self.task.noisy_q or self.task.noisy_qd
        self._obs = np.zeros(n)
        self._obs_arm = self._obs[:9]  # q, qd, tool: written by the simulation's step
        self.force_scale = self.limits * (1.0 if action_mode == "torque" else self.residual_scale)
        self._force_scale_values = self.force_scale.tolist()
        self._world_obs = self.world.observation_size > 0
        self.sim: Any = None  # the Simulation of the episode (made at reset)
        self.target_reference: _TargetReference | None = None  # target mode's reference (made at reset)
        self._renderer = None
        # _ready: reset and not closed, the one check a step makes
        self._ready, self._closed = False, False
        self._clip_warned = False

    # ---- building a simulation (the subclasses say which task) -------------------------------
    def _task_scenario(self, sc: Scenario) -> Scenario:
        """The scenario as this environment's task (checked by the subclass). Default: as given."""
        return sc

    def _make_task(self) -> ReachTerms:  # pragma: no cover - abstract
        raise NotImplementedError

    def _make_simulation(self, seed: int) -> Simulation:  # pragma: no cover - abstract
        raise NotImplementedError

    def _build(self, seed: int, physics: str | None = None, reuse_plant=None) -> tuple[Simulation, Any]:
        """The episode's simulation and world by :func:`~scara_mj.sim.scenario.build_simulation`
        from the environment's scenario and world (``physics``, ``reuse_plant``: as it takes
        them)."""
        ctrl = None if self.action_mode == "torque" else scenario_controller(self.scenario)
        if self.action_mode == "target":
            self.target_reference = _TargetReference(self.world.q0)
        return build_simulation(
            self.scenario,
            controller=NO_CONTROLLER if ctrl is None else ctrl,
            physics=physics,
            reuse_plant=reuse_plant,
            seed=seed,
            engine=self.engine,
            world=self.world,
            reference=self.target_reference,
        )

    def target(self) -> np.ndarray:
        """The tool target now, (3,) m (the observation's entries 9-11: the task's)."""
        return self.task.target(self.sim.time)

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
        task = self.task
        reward = task.reward(o[6:9], o[9:12], o[3:6], c)
        reward += task.event_reward(self.sim.events)
        truncated = self.sim.done
        info = self._info()
        if truncated:
            bonus, extra = task.final_reward(self.sim.plant, self.sim.events)
            info.update(extra)
            reward += bonus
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
        if self._noisy:
            self.task.observation_noise(obs[0:3], obs[3:6], self.np_random)
        obs[9:12] = self.task.target(self.sim.time)
        if self._world_obs:
            obs[12:] = self.world.observation(self.sim.plant)
        return obs.copy()

    def _info(self) -> dict:
        return {"t": self.sim.time, "action_mode": self.action_mode}


class ScaraReachEnv(_ScaraEnv):
    """The reach world of ``scenario`` (:class:`~scara_mj.sim.worlds.reach.ReachWorld`): a random
    reachable target, reached along a random quintic (``[world] move``, 1 s), then held (to
    ``move + hold``, 2 s); a new start and target at each reset, from the seed.

    Keywords: ``scenario`` (the shipped ``reach`` by default; a reach scenario, or a bare-arm
    one such as ``paper_path``, whose arm, controller and ``[sim]`` settings are used with the
    reach world's default keys), ``action_mode``, ``residual_scale``, ``control_rate``,
    ``render_mode``, ``width``, ``height`` (of the rgb_array frames), ``engine`` (the
    simulation core's loop: "auto" by default, each step one packed compiled call where the
    run allows it (no sensor noise, no hooks, a built-in law or none), else the Python step;
    "python" the Python step always, whose SDRE differs from the compiled one by rounding
    (below 1e-9 in the states over an episode); the vector environments batch the compiled
    one). The physics is MuJoCo's whatever the scenario's ``[sim] plant``.

    The episodes share one MuJoCo arm (``env.sim.plant``): a reset clears its state, so the
    ``Simulation`` of an earlier episode keeps its log but no longer its final state."""

    #: The default episode's length and move, s (the reach world's default keys).
    EPISODE_S = REACH_KEYS["move"].default + REACH_KEYS["hold"].default
    MOVE_S = REACH_KEYS["move"].default

    def __init__(self, scenario="reach", **kwargs):
        super().__init__(scenario, **kwargs)
        self._plant = None

    def _task_scenario(self, sc):
        return reach_scenario(sc)

    def _make_task(self) -> ReachTerms:
        assert isinstance(self.world, ReachWorld)  # (reach_scenario made the scenario a reach one)
        return self.world  # the reach world is the task's terms

    def _make_simulation(self, seed: int) -> Simulation:
        assert isinstance(self.task, ReachWorld)
        self.task.new_episode(self.np_random)
        # one MuJoCo arm for every episode (the reset clears its MjData as a new one starts):
        # building the model again was a large share of a reset
        sim, _ = self._build(seed, physics="mujoco", reuse_plant=self._plant)
        self._plant = sim.plant
        return sim


class ScaraPickPlaceEnv(_ScaraEnv):
    """The pick-and-place world of ``scenario`` (default the shipped ``pick_and_place``);
    the episode lasts the plan. Keywords as :class:`ScaraReachEnv`."""

    def __init__(self, scenario="pick_and_place", **kwargs):
        super().__init__(scenario, **kwargs)
        if not isinstance(self.world, PickPlaceWorld):
            raise ValueError(
                f"{self.scenario.source}: ScaraPickPlace needs a pick_and_place world, not {self.world.name!r}"
            )

    def _make_task(self) -> ReachTerms:
        s = self.scenario.sim
        return PickPlaceTerms(self.scenario.params, s.noise_std, s.velocity_noise_std)

    def _make_simulation(self, seed: int) -> Simulation:
        sim, world = self._build(seed)
        assert isinstance(world, PickPlaceWorld) and isinstance(self.task, PickPlaceTerms)
        self.world, self.plan = world, world.plan()
        self.task.begin(world, self.plan)
        return sim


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
