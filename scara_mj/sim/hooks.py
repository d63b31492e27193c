"""Hooks: what a world does to the plant between control steps (grasp, release, a conveyor's
push), the extension point of :class:`scara_mj.sim.core.Simulation`'s ``before_step``."""

from __future__ import annotations

import math

__all__ = ["Hook", "as_hook"]


class Hook:
    """Base class of hooks.

    ``__call__(t, plant, controller)`` runs before the control step at time ``t`` (s) and
    returns the events it caused (a dict, a list of dicts, or None); the core adds them to
    the log's ``events``. ``next_time(t)`` is the earliest time >= ``t`` at which the hook
    has something to do (``math.inf``: nothing more): the compiled engine runs without
    stopping until then.

    Attributes
    ----------
    acts_every_step : bool
        Declared by the class: True (default) when the hook must run before every control
        step (the run then takes the Python step); a hook whose ``next_time`` says when it
        acts sets it False, and the compiled engine stops only at those times.
    """

    acts_every_step: bool = True

    def __call__(self, t: float, plant, controller):
        return None

    def next_time(self, t: float) -> float:
        """The earliest time >= ``t`` (s) at which the hook acts; default ``t``: every step."""
        return t


class _CallableHook(Hook):
    """A plain callable ``f(t, plant, controller)`` as a :class:`Hook` (run every step,
    unless it has its own ``next_time``)."""

    def __init__(self, f):
        self.f = f
        nt = getattr(f, "next_time", None)
        self._next = nt if callable(nt) else None
        self.acts_every_step = self._next is None

    def __call__(self, t, plant, controller):
        return self.f(t, plant, controller)

    def next_time(self, t):
        return self._next(t) if self._next is not None else t

    def __repr__(self):
        return repr(self.f)


def as_hook(h) -> Hook:
    """``h`` as a :class:`Hook` (a callable is adapted)."""
    if isinstance(h, Hook):
        return h
    if not callable(h):
        raise ValueError(f"hook {h!r}: expected a Hook or a callable hook(t, plant, controller)")
    return _CallableHook(h)


def never() -> float:
    """``next_time`` of a hook with nothing left to do."""
    return math.inf
