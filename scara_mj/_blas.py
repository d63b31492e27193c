"""BLAS on one thread where the package's own threads compute (the lowest layer: imports
nothing of the package).

OpenBLAS keeps its worker threads spinning for tens of ms after a call that woke them:
measured here, 48 ms of a core burnt in the 50 ms after 64 of scipy's CARE solves (6 states;
a 6 x 6 numpy product, ``np.linalg.solve`` or ``scipy.linalg.schur`` of that size left none
spinning). Next to numba's threads stepping many arms (a vector
environment, a threaded batch) those spinning threads take cores away, and a stepped batch
waits a scheduler tick (4 ms) for its preempted thread: vector steps of 5-8 ms instead of
0.85. The Python work that runs between those parallel calls (resets, reference solves,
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
    ``ThreadpoolController.limit``, about 11 us to enter and leave), the previous limits
    restored after. A no-op without threadpoolctl."""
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
