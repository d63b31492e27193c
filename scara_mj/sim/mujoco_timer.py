"""MuJoCo's step timers switched off for a block of work.

MuJoCo's Python bindings install a C timer as ``mjcb_time`` when ``mujoco`` is imported:
every ``mj_step`` then reads the clock about thirty times, to fill ``MjData.timer`` (the
time spent in each stage of the step). On the arm's model those reads are a sizeable share
of an ``mj_step`` (docs/guide/speed.md has the figures); with no timer the same physics, bit
for bit, takes that much less. ``mujoco.set_mjcb_time`` can only install a Python callable
(much slower still), not clear the slot, so :func:`timers_off` writes the C slot itself.

The library never does this on import. :func:`timers_off` is a scoped switch: inside it,
``mjcb_time`` is NULL (``MjData.timer`` stays zero) and the bindings' timer is put back when
the last block that switched it off ends. It leaves a timer that the user installed
(``mujoco.get_mjcb_time()`` not None) alone. The command line (``scara-mj``) runs its
simulating commands inside it (the process is its own); ``scara-mj bench`` does not, so that
its physics floors are MuJoCo's as shipped, and reports the gain apart.

The slot is global to the process: other threads' ``mj_step`` calls made while a block is
active are timed from it too (their ``MjData.timer`` reads zero or a partial time then).
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
from collections.abc import Iterator

import mujoco

from .libmujoco import libmujoco_path

__all__ = ["timers_off", "timers_state"]

_LOCK = threading.Lock()
_DEPTH = 0
_SAVED: int | None = None
_SLOT: ctypes.c_void_p | None = None


def _slot() -> ctypes.c_void_p | None:
    """The C variable ``mjcb_time`` of the loaded libmujoco, or None (not found)."""
    global _SLOT
    if _SLOT is None:
        path = libmujoco_path()
        if path is None:
            return None
        try:
            _SLOT = ctypes.c_void_p.in_dll(ctypes.CDLL(path), "mjcb_time")
        except (OSError, ValueError):
            return None
    return _SLOT


def timers_state() -> str:
    """``"on"`` (a C timer installed: the bindings' default), ``"off"`` (none) or
    ``"user"`` (a Python callable installed with ``mujoco.set_mjcb_time``)."""
    if mujoco.get_mjcb_time() is not None:
        return "user"
    slot = _slot()
    return "on" if slot is None or slot.value else "off"


@contextlib.contextmanager
def timers_off() -> Iterator[None]:
    """A block in which MuJoCo's step timers are off (see the module text); nested and
    concurrent blocks (threads) share one switch, restored when the last ends."""
    global _DEPTH, _SAVED
    slot = _slot()
    with _LOCK:
        if _DEPTH == 0:
            # only the bindings' C timer is taken away, never a callable the user installed
            _SAVED = None
            if slot is not None and slot.value and mujoco.get_mjcb_time() is None:
                _SAVED = slot.value
                slot.value = None
        _DEPTH += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH -= 1
            if _DEPTH == 0 and _SAVED is not None and slot is not None:
                if not slot.value:  # (unless someone installed another timer meanwhile)
                    slot.value = _SAVED
                _SAVED = None
