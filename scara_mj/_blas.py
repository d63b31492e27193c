"""BLAS on one thread where the package's own threads compute (the lowest layer: imports
nothing of the package).

OpenBLAS keeps its worker threads spinning after a call that woke them (scipy's CARE solves
do; a numpy product, ``np.linalg.solve`` or ``scipy.linalg.schur`` of the same small size
does not). Next to numba's threads stepping many arms (a vector environment, a threaded
batch) those spinning threads take cores away, and a stepped batch waits a scheduler tick
for its preempted thread, far longer than the step itself (docs/guide/speed.md has the
figures). The Python work that runs between those parallel calls (resets, reference solves,
hand-overs) is therefore done with BLAS limited to one thread, through threadpoolctl,
scoped: the caller's setting is back when the block ends. Nothing changes on import.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Any

__all__ = ["single_threaded_blas"]

_CONTROLLER: Any = None  # a ThreadpoolController, or False without threadpoolctl
_LOCK = threading.Lock()


def single_threaded_blas():
    """A context manager: BLAS libraries limited to one thread inside it (threadpoolctl's
    ``ThreadpoolController.limit``, cheap enough to bracket each stretch of Python work
    between parallel calls), the previous limits restored after. A no-op without
    threadpoolctl."""
    global _CONTROLLER
    if _CONTROLLER is None:
        with _LOCK:
            if _CONTROLLER is None:
                try:
                    from threadpoolctl import ThreadpoolController

                    # made at the first use, after numpy and scipy loaded their BLAS
                    _CONTROLLER = ThreadpoolController()
                except ImportError:  # pragma: no cover - a core dependency
                    _CONTROLLER = False
    if _CONTROLLER is False:
        return contextlib.nullcontext()
    return _CONTROLLER.limit(limits=1, user_api="blas")
