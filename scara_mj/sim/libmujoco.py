"""Where the MuJoCo shared library of the installed ``mujoco`` package lies (the compiled
loop calls its functions by name; :mod:`scara_mj.sim.mujoco_timer` writes one of its
variables)."""

from __future__ import annotations

import glob
import os

import mujoco

__all__ = ["libmujoco_path"]


def libmujoco_path() -> str | None:
    """The path of libmujoco next to the ``mujoco`` package, or None if not found."""
    here = os.path.dirname(mujoco.__file__)
    for pat in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        hits = sorted(glob.glob(os.path.join(here, pat)))
        if hits:
            return hits[0]
    return None
