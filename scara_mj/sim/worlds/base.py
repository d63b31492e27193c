"""Worlds: the task around the arm, the extension point for a new kind of scenario. This
module holds the base class and the registry; the worlds themselves are its neighbours.

A world owns its scene (the MuJoCo model: the arm alone, or the arm with boxes and pads),
its plan (the reference trajectory), its hooks (what it does between control steps: grasp
and release), what it measures after a run, and its verdict. The scenario's build and run
steps (:mod:`scara_mj.sim.scenario`), the demo, the CLI and the Gymnasium environments ask
the world; none of them knows which world it is.

Shipped worlds: ``bare_arm`` (:mod:`scara_mj.sim.worlds.bare`, the arm alone, along a
``[trajectory]`` of any registered type: the default), ``pick_and_place``
(:mod:`scara_mj.sim.worlds.pickplace`) and ``inspection``
(:mod:`scara_mj.sim.worlds.inspection`, a probe touching marked points: the small example of
a world of one's own). A new world is one module with a :class:`World` subclass and a
:func:`register_world` call (or an entry point of the group ``scara_mj.worlds``, or
``[world] type = "package.module:Class"`` in the scenario).

The arm passes through everything unless a world says otherwise: :attr:`World.contacts`
names the arm's bodies that touch the scene, and :meth:`World.scene_model` builds the scene
(free boxes, pads) with them colliding. ``examples/push_box`` is a world of that kind (the
tool pushes a box across the table).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ..._deprecation import renamed
from ...control.trajectory import Trajectory
from ...model.mjcf import SceneObject, ScenePad, build_model, check_colliding
from ...model.params import ScaraParams
from ...plugins import find_plugin
from ...schema import Field

__all__ = [
    "World",
    "WORLDS",
    "WORLD_GROUP",
    "register_world",
    "world_class",
    "world_for_meta",
    "check_contacts",
]

WORLD_GROUP = "scara_mj.worlds"


class World:
    """Base class of worlds. A subclass sets ``name`` and ``keys`` and implements
    :meth:`from_scenario`, :meth:`plan` and :attr:`q0`; every other member has a default.

    Attributes
    ----------
    name : str
        The ``[world] type`` string (class attribute, like all below).
    keys : Mapping[str, Field]
        The schema (``key -> Field``) of the ``[world]`` table (``type`` aside).
    uses_trajectory : bool
        The scenario has a ``[trajectory]`` table the world plans with (the bare arm).
    needs_scene : bool
        The world needs the MuJoCo plant (a scene with contacts or sites); the analytic plant
        is refused.
    keeps_qpos_full : bool
        The log records the whole ``qpos`` (``log.qpos_full``: free bodies, videos replay
        them). A subclass setting ``keeps_qpos``, its spelling of earlier versions, still
        works until the next release (with a deprecation warning).
    observation_size : int
        Entries the world adds to an environment's observation.
    settle_time : float
        Seconds the run goes on after the plan's end unless ``[sim] duration`` says.
    contacts : tuple of str
        The arm's bodies (of ``"link1"``, ``"link2"``, ``"quill"``) whose geoms collide with
        the table and the scene's objects in :meth:`scene_model` (and the default
        :meth:`scene`); ``("quill",)`` makes the quill and its gripper push what they meet.
        Default ``()``: the arm passes through everything (every shipped world).
    doc : str
        One line for the documentation.
    """

    name: ClassVar[str] = ""
    keys: ClassVar[Mapping[str, Field]] = {}
    uses_trajectory: ClassVar[bool] = False
    needs_scene: ClassVar[bool] = True
    keeps_qpos_full: ClassVar[bool] = False
    observation_size: ClassVar[int] = 0
    settle_time: ClassVar[float] = 0.5
    contacts: ClassVar[tuple[str, ...]] = ()
    doc: ClassVar[str] = ""

    params: ScaraParams

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "keeps_qpos" in cls.__dict__ and "keeps_qpos_full" not in cls.__dict__:  # an earlier version's
            renamed(f"{cls.__name__}.keeps_qpos", f"{cls.__name__}.keeps_qpos_full", "the same flag")
            cls.keeps_qpos_full = bool(cls.__dict__["keeps_qpos"])

    # ---- construction ----------------------------------------------------------------------
    @classmethod
    def from_scenario(cls, sc) -> World:
        """The world of scenario ``sc`` (its ``world`` table checked against :attr:`keys`,
        ``sc.params``, ``sc.sim``); ValueError naming the key when it cannot be."""
        raise NotImplementedError(f"world {cls.name!r}: from_scenario")

    def with_params(self, params: ScaraParams) -> World:
        """The same world on other parameters (the plant's, when they differ from the
        scenario's). Default: a shallow copy with ``params`` replaced."""
        import copy

        w = copy.copy(self)
        w.params = params
        return w

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any], params: ScaraParams) -> World:
        """The world again from what :meth:`meta` wrote into a log (to render it)."""
        raise NotImplementedError(f"world {cls.name!r}: from_meta (its logs cannot be rendered)")

    # ---- what a run needs --------------------------------------------------------------------
    @property
    def q0(self) -> np.ndarray:
        """The initial joint position (3,)."""
        raise NotImplementedError

    def plan(self) -> Trajectory:
        """The reference of the run."""
        raise NotImplementedError

    def scene(self, physics_rate: float, integrator: str):
        """The MuJoCo model of the scene (``mujoco.MjModel``), or None: the arm alone, built
        from the parameters by the plant (the default when :attr:`contacts` is empty; with
        contacts, the default is :meth:`scene_model` of the arm alone)."""
        return self.scene_model(physics_rate, integrator) if self.contacts else None

    def scene_model(
        self,
        physics_rate: float,
        integrator: str,
        *,
        objects: tuple[SceneObject, ...] = (),
        pads: tuple[ScenePad, ...] = (),
        **options,
    ):
        """The arm on its table with ``objects`` and ``pads``, the bodies of :attr:`contacts`
        colliding: the helper a :meth:`scene` builds with.

        Parameters
        ----------
        physics_rate : float
            Physics steps per second, Hz (the model's timestep is its inverse).
        integrator : str
            MuJoCo's integrator: "RK4", "Euler", "implicit" or "implicitfast".
        objects : tuple of SceneObject
            Free boxes (a free joint and a mass each): gravity, the table, each other and
            the colliding arm bodies move them.
        pads : tuple of ScenePad
            Coloured discs on the table (visual only).
        **options
            Any other keyword of :func:`scara_mj.model.mjcf.mjcf_text` (``sleep``, ...).

        Returns
        -------
        mujoco.MjModel

        Raises
        ------
        ValueError
            :attr:`contacts` names something that is not an arm body (or an option is out
            of its range).
        """
        contacts = check_contacts(self.name, self.contacts)
        return build_model(
            self.params,
            timestep=1.0 / physics_rate,
            integrator=integrator,
            objects=tuple(objects),
            pads=tuple(pads),
            colliding=contacts,
            **options,
        )

    def hooks(self, plant) -> list:
        """The hooks (:class:`~scara_mj.sim.hooks.Hook`) the world runs on ``plant``. Default: none."""
        return []

    # ---- what it says about a run ------------------------------------------------------------
    def meta(self, plan: Trajectory) -> dict:
        """What the log's ``meta`` records of the world: its name, and enough for
        :meth:`from_meta` to rebuild the scene."""
        return {"world": self.name}

    def results(self, plant, events) -> dict:
        """After a run (or at its failure), from the plant's final state and the hooks'
        events: entries for the log's ``meta`` (e.g. ``{"objects": [...]}``). Default: none."""
        return {}

    def metrics(self, log) -> dict:
        """Fields this world adds to metrics.json (from the log). Default: none."""
        return {}

    def verdict(self, metrics: Mapping[str, Any]) -> dict | None:
        """``{"passed": bool, "text": str}``: the run's acceptance check, or None (default)."""
        return None

    def observation(self, plant) -> np.ndarray:
        """:attr:`observation_size` entries an environment appends to its observation."""
        return np.zeros(0)

    def describe(self) -> str:
        """A few words for a command's header line."""
        return self.name


WORLDS: dict[str, type[World]] = {}


def check_contacts(name: str, contacts) -> tuple[str, ...]:
    """``contacts`` of world ``name`` as a tuple of arm body names; ValueError naming the world
    and the attribute otherwise (:func:`scara_mj.model.mjcf.check_colliding`)."""
    return check_colliding(contacts, f"world {name!r}: contacts")


def register_world(cls: type[World]) -> type[World]:
    """Register a :class:`World` subclass under its ``name`` (usable as a class decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, World)):
        raise ValueError(f"register_world({cls!r}): expected a subclass of scara_mj.sim.worlds.World")
    if not isinstance(cls.name, str) or not cls.name.isidentifier():
        raise ValueError(f"world {cls.__name__}: name = {cls.name!r}: use letters, digits and _")
    check_contacts(cls.name, cls.contacts)
    WORLDS[cls.name] = cls
    return cls


def world_class(spec: str, search=()) -> type[World]:
    """The world a ``[world] type`` names: a registered name, an entry point of
    :data:`WORLD_GROUP`, or ``package.module:Class``."""
    obj = find_plugin(spec, WORLDS, WORLD_GROUP, "world", search)
    if not (isinstance(obj, type) and issubclass(obj, World)):
        raise ValueError(f"world {spec!r}: {obj!r} is not a subclass of scara_mj.sim.worlds.World")
    return obj


def world_for_meta(meta: Mapping[str, Any], params: ScaraParams) -> World:
    """The world a log was recorded in (its ``meta["world"]``; a log without one: the bare
    arm, or a pick-and-place log of an earlier version, which recorded ``objects_spec``)."""
    name = meta.get("world") or ("pick_and_place" if meta.get("objects_spec") else "bare_arm")
    spec = meta.get("world_spec", name)
    search = [meta["world_path"]] if meta.get("world_path") else ()
    return world_class(name if name in WORLDS else spec, search).from_meta(meta, params)
