"""The reaching world: the tool driven from a random start to a random goal and held there.

An episode: a start and a goal, each drawn uniformly in the joint ranges shrunk by
``margin`` of their span at each end; a quintic from the start to the goal in ``move`` s,
then a hold at the goal for ``hold`` s. A run of a reach scenario draws the pair from its
``[world] seed``; an environment (``scara_mj/ScaraReach-v0``, single and vector) draws a
new pair at each reset from its own seeded generator (:meth:`ReachWorld.new_episode`).

Scenario (the shipped ``reach``)::

    [world]
    type = "reach"
    move = 1.0      # s from the start to the goal
    hold = 1.0      # s at the goal
    margin = 0.1    # share of each joint's range left out at each end
    seed = 0        # of the start and goal of a run

What an environment asks of its task is :class:`ReachTerms`: the target (the goal's tool
point), the step's reward, the observation noise (the scenario's sensor noise on the
measured q and qd), the rewards of the world's events (none here) and of the episode's end
(none here). The reach world is those terms; ScaraPickPlace's terms reuse its reward and
noise toward the plan's moving tool point.

A bare-arm scenario becomes a reaching one by :func:`reach_scenario` (its arm, controller
and ``[sim]`` settings kept): how ScaraReach takes ``scenario="paper_path"``.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ...control.trajectory import Hold, Quintic, Trajectory
from ...model.kinematics import tool_position
from ...model.params import ScaraParams
from ...schema import Field
from .bare import BareArm
from .base import World, register_world

__all__ = ["ReachWorld", "ReachTerms", "KEYS", "W_POS", "W_VEL", "W_ACT", "step_reward", "reach_scenario"]

#: The weights of the step reward: the tool's squared error (1/m^2), the joint velocities'
#: squared norm and the action's.
W_POS, W_VEL, W_ACT = 100.0, 0.01, 0.001

#: The keys of a ``[world]`` table of type ``reach``.
KEYS = {
    "move": Field("pos", default=1.0, high=60.0, unit="s", doc="duration of the quintic from the start to the goal"),
    "hold": Field("nonneg", default=1.0, high=3600.0, unit="s", doc="time held at the goal after the move"),
    "margin": Field(
        "unit",
        default=0.1,
        high=0.45,
        doc="share of each joint's range left out at each end when the start and the goal are drawn",
    ),
    "seed": Field(
        "int", default=0, doc="seed of a run's start and goal (an environment draws a new pair at each reset)"
    ),
}


def step_reward(pos_sq, vel_sq, act_sq):
    """The reaching task's step reward from three squared norms.

    Parameters
    ----------
    pos_sq : float or ndarray
        ``||tool - target||^2``, m^2.
    vel_sq : float or ndarray
        ``||qd||^2`` of the measured joint velocities, (rad/s)^2 and (m/s)^2 summed.
    act_sq : float or ndarray
        ``||a||^2`` of the (clipped) action, dimensionless.

    Returns
    -------
    float or ndarray
        ``-(W_POS pos_sq + W_VEL vel_sq + W_ACT act_sq)`` (the single environment sums floats
        here, the vector environment compiles it for its rows).
    """
    return -(W_POS * pos_sq + W_VEL * vel_sq + W_ACT * act_sq)


class ReachTerms:
    """The terms of a reaching task an environment is built from: the target, the step's
    reward, the observation noise and the rewards of events and of the episode's end.

    The reward and the noise are the reaching task's own; :meth:`target` is the subclass's
    (:class:`ReachWorld`: the goal's tool point; ScaraPickPlace: the plan's tool point now),
    and the event rewards default to none.

    Parameters
    ----------
    noise_std : sequence of 3 floats
        Standard deviation of the noise on the observed q (rad, rad, m); zeros: none.
    velocity_noise_std : sequence of 3 floats
        Standard deviation of the noise on the observed qd (rad/s, rad/s, m/s); zeros: none.

    Attributes
    ----------
    noise : tuple of two ndarrays, shape (3,)
        ``(noise_std, velocity_noise_std)`` as float arrays.
    noisy_q, noisy_qd : bool
        Whether any entry of the positions' (velocities') noise is non-zero.
    """

    def __init__(self, noise_std=(0.0, 0.0, 0.0), velocity_noise_std=(0.0, 0.0, 0.0)):
        self.noise = (np.asarray(noise_std, float), np.asarray(velocity_noise_std, float))
        self.noisy_q, self.noisy_qd = bool(np.any(self.noise[0])), bool(np.any(self.noise[1]))

    def target(self, t: float) -> np.ndarray:
        """The tool's target at time ``t`` (s), shape (3,), m."""
        raise NotImplementedError

    def reward(self, tool: Sequence[float], target: Sequence[float], qd: Sequence[float], action) -> float:
        """The step's reward, :func:`step_reward` of the three squared norms.

        Parameters
        ----------
        tool, target : sequences of 3 floats
            The tool point and its target, m.
        qd : sequence of 3 floats
            The observed joint velocities (rad/s, rad/s, m/s).
        action : sequence of 3 floats
            The action as applied (clipped to [-1, 1]).

        Returns
        -------
        float
            The reward (each square summed in the order of the vector environment's rows).
        """
        e0, e1, e2 = tool[0] - target[0], tool[1] - target[1], tool[2] - target[2]
        vel_sq = qd[0] * qd[0] + qd[1] * qd[1] + qd[2] * qd[2]
        act_sq = action[0] * action[0] + action[1] * action[1] + action[2] * action[2]
        return step_reward(e0 * e0 + e1 * e1 + e2 * e2, vel_sq, act_sq)

    def observation_noise(self, q: np.ndarray, qd: np.ndarray, rng: np.random.Generator) -> None:
        """Add the sensor noise to an observation's ``q`` and ``qd``, in place.

        Parameters
        ----------
        q, qd : ndarray, shape (3,)
            Views of the observation's measured positions and velocities; each gets
            ``rng.normal(0, std)`` added when its noise is non-zero (positions first).
        rng : numpy.random.Generator
            The environment's seeded generator.
        """
        if self.noisy_q:
            q += rng.normal(0.0, self.noise[0])
        if self.noisy_qd:
            qd += rng.normal(0.0, self.noise[1])

    def event_reward(self, events: Sequence[Mapping[str, Any]]) -> float:
        """The reward of the world's events since the last call (``events``: the run's so
        far). Default: 0 (the reach world has none)."""
        return 0.0

    def final_reward(self, plant, events: Sequence[Mapping[str, Any]]) -> tuple[float, dict]:
        """The reward of the episode's end and what it adds to the last step's info, from the
        plant's final state and the run's events. Default: ``(0.0, {})``."""
        return 0.0, {}


@register_world
class ReachWorld(World, ReachTerms):
    """A random start and goal, a quintic between them, a hold at the goal (see the module's
    docstring); the keys of its ``[world]`` table are :data:`KEYS`.

    Parameters
    ----------
    params : ScaraParams
        The arm (its joint ranges bound the draw; the goal's tool point is computed on it).
    move : float
        s, the quintic's duration (> 0).
    hold : float
        s, the hold at the goal (>= 0).
    margin : float
        Share of each joint's range left out at each end, in [0, 0.45].
    seed : int
        Seed of the first pair, drawn here (a run's; an environment draws its own).
    noise_std, velocity_noise_std : sequences of 3 floats
        The observation noise (:class:`ReachTerms`).

    Attributes
    ----------
    q_start, q_target : ndarray, shape (3,)
        The episode's start and goal joint positions (rad, rad, m).
    tool_target : ndarray, shape (3,)
        The goal's tool point, m.
    """

    name = "reach"
    keys = KEYS
    needs_scene = False
    settle_time = 0.0  # the episode ends with its hold
    doc = "the tool from a random start to a random goal (a quintic), then held there"

    def __init__(
        self,
        params: ScaraParams,
        move: float = KEYS["move"].default,
        hold: float = KEYS["hold"].default,
        margin: float = KEYS["margin"].default,
        seed: int = KEYS["seed"].default,
        noise_std=(0.0, 0.0, 0.0),
        velocity_noise_std=(0.0, 0.0, 0.0),
    ):
        ReachTerms.__init__(self, noise_std, velocity_noise_std)
        self.params, self.move, self.hold = params, float(move), float(hold)
        self.margin, self.seed = float(margin), int(seed)
        self._plan: Trajectory | None = None
        self.new_episode(np.random.default_rng(self.seed))

    @classmethod
    def from_scenario(cls, sc) -> ReachWorld:
        """The world of a scenario's ``[world]`` table, its noise the ``[sim]`` table's, the
        run's pair drawn from ``[world] seed``."""
        kw = {k: sc.world[k] for k in KEYS if k in sc.world}
        return cls(sc.params, **kw, noise_std=sc.sim.noise_std, velocity_noise_std=sc.sim.velocity_noise_std)

    @classmethod
    def from_meta(cls, meta, params) -> ReachWorld:
        """The world of a logged run (its start and goal as the log recorded them)."""
        w = cls(params, meta.get("move", KEYS["move"].default), meta.get("hold", KEYS["hold"].default))
        w.set_episode(meta.get("start", np.zeros(3)), meta.get("goal", np.zeros(3)))
        return w

    def with_params(self, params: ScaraParams) -> ReachWorld:
        """The same episode on other parameters (the goal's tool point computed on them)."""
        w = copy.copy(self)
        w.params = params
        w.set_episode(self.q_start, self.q_target)
        return w

    # ---- the episode -----------------------------------------------------------------------
    def new_episode(self, rng: np.random.Generator) -> None:
        """Draw a new start and goal from ``rng`` (the start first), each uniform in the joint
        ranges shrunk by ``margin`` of their span at each end.

        Parameters
        ----------
        rng : numpy.random.Generator
            An environment's seeded generator (a run's: ``default_rng([world] seed)``).
        """
        lower, upper = np.asarray(self.params.lower, float), np.asarray(self.params.upper, float)
        margin = self.margin * (upper - lower)
        q0 = rng.uniform(lower + margin, upper - margin)
        qf = rng.uniform(lower + margin, upper - margin)
        self.set_episode(q0, qf)

    def set_episode(self, q_start, q_target) -> None:
        """Set the episode's start and goal joint positions ((3,) each, rad, rad, m)."""
        self.q_start, self.q_target = np.asarray(q_start, float), np.asarray(q_target, float)
        self.tool_target = tool_position(self.params, self.q_target)
        self._plan = None

    @property
    def q0(self) -> np.ndarray:
        return self.q_start

    def plan(self) -> Trajectory:
        """The quintic from the start to the goal (``move`` s, label "reach"), then the hold
        at the goal (``hold`` s, label "hold")."""
        if self._plan is None:
            self._plan = Trajectory(
                [
                    Quintic(self.q_start, self.q_target, self.move, label="reach"),
                    Hold(self.q_target, self.hold, label="hold"),
                ]
            )
        return self._plan

    def target(self, t: float = 0.0) -> np.ndarray:
        """The goal's tool point, shape (3,), m (the same all the episode: ``t`` unused)."""
        return self.tool_target

    # ---- what it says about a run ----------------------------------------------------------
    def meta(self, plan) -> dict:
        """The start, the goal and the timing (to rebuild the episode from the log)."""
        return {
            "world": self.name,
            "start": self.q_start.tolist(),
            "goal": self.q_target.tolist(),
            "move": self.move,
            "hold": self.hold,
        }

    def describe(self) -> str:
        """The goal's tool point."""
        return f"reach to the tool point {np.round(self.tool_target, 4).tolist()} m"


def reach_scenario(sc):
    """The scenario ``sc`` as a reaching task.

    Parameters
    ----------
    sc : Scenario
        A reach scenario (returned as it is), or a bare-arm one: its arm, controller and
        ``[sim]`` settings are kept, its ``[trajectory]`` and its ``[sim] duration`` (the
        trajectory's) dropped, and the reach world of the default keys put in.

    Returns
    -------
    Scenario

    Raises
    ------
    ValueError
        Another world (its scene and plan are not a reaching task), naming the scenario.
    """
    if sc.world_type == ReachWorld.name:
        return sc
    if sc.world_type != BareArm.name:
        raise ValueError(
            f"{sc.source}: world {sc.world_type!r} is not a reaching task: give a reach scenario "
            f"([world] type = 'reach') or a bare-arm one (its arm, controller and [sim] settings are used)"
        )
    return replace(sc, world={"type": ReachWorld.name}, trajectory=None, sim=replace(sc.sim, duration=None))
