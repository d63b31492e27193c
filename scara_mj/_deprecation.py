"""Spellings of an earlier version that still work for one release (a scenario key, a keyword,
an attribute, a method renamed): each use says, in one line, the spelling to write instead
(the lowest layer: imports nothing of the package).

From Python the line is a ``DeprecationWarning`` pointed at the caller's own line (the first
frame outside the package); inside :func:`renamed_said_by` (the command line) it is handed
to a function that prints it, once per message.
"""

from __future__ import annotations

import contextlib
import sys
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

__all__ = ["renamed", "renamed_said_by"]

_HERE = str(Path(__file__).resolve().parent)
_SAYERS: list[Callable[[str], None]] = []


def _outside_level() -> int:
    """The ``stacklevel`` of the innermost frame outside the package, seen from the caller of
    :func:`renamed` (2 is that caller itself)."""
    level, f = 2, sys._getframe(2)
    while f.f_back is not None and str(Path(f.f_code.co_filename).resolve()).startswith(_HERE):
        f, level = f.f_back, level + 1
    return level


def renamed(old: str, new: str, why: str = "") -> None:
    """Say that ``old`` is spelled ``new`` now (``old`` still works, for one release).

    Parameters
    ----------
    old : str
        The earlier spelling as the user wrote it: ``"shipped scenario 'x': [sim] plant"``.
    new : str
        What to write instead: ``"[sim] physics"``.
    why : str
        Optional words on the change, appended in brackets.
    """
    text = f"{old} is deprecated: use {new}" + (f" ({why})" if why else "")
    if _SAYERS:
        _SAYERS[-1](text)
        return
    warnings.warn(text, DeprecationWarning, stacklevel=_outside_level())


@contextlib.contextmanager
def renamed_said_by(say: Callable[[str], None]) -> Iterator[None]:
    """While the block runs, each earlier spelling used is handed to ``say`` (once per
    message) instead of warned: the command line prints it as one line of its own.

    Parameters
    ----------
    say : callable
        Called with the message (one line, naming the new spelling).
    """
    seen: set[str] = set()

    def once(text: str) -> None:
        if text not in seen:
            seen.add(text)
            say(text)

    _SAYERS.append(once)
    try:
        yield
    finally:
        _SAYERS.remove(once)
