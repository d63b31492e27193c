"""The worlds: the task around the arm (its scene, plan, hooks, results, metrics, verdict).

:mod:`.base` holds the :class:`World` base class and the registry (:func:`register_world`,
:func:`world_class`, :func:`world_for_meta`); each shipped world is a module of its own:
:mod:`.bare` (the arm alone along a ``[trajectory]``: the default), :mod:`.reach` (the
reaching task of the Gymnasium environments: a goal drawn per episode), :mod:`.pickplace` (boxes
moved by a real grasp) and :mod:`.inspection` (a probe touching marked points: the small
example of a world of one's own). Importing this package registers the shipped worlds.
"""

from . import bare, inspection, pickplace, reach  # noqa: F401  (the shipped worlds register themselves)
from .bare import BareArm
from .base import WORLD_GROUP, WORLDS, World, check_contacts, register_world, world_class, world_for_meta

__all__ = [
    "World",
    "BareArm",
    "WORLDS",
    "WORLD_GROUP",
    "register_world",
    "world_class",
    "world_for_meta",
    "check_contacts",
]
