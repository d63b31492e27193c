"""numba, as every compiled kernel of the package uses it (the lowest layer: imports nothing
of the package).

``njit`` compiles with ``cache=True`` and ``fastmath=False`` (the kernels must give the
numpy results to the last bits that matter); without numba it returns the function
unchanged, so the same code runs as Python. :func:`flush_stale_cache` works around numba
keying a function's cache by its own file only.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

__all__ = [
    "HAVE_NUMBA",
    "njit",
    "njit_inline",
    "flush_stale_cache",
    "announce_compiling",
    "compiling_unannounced",
    "COMPILING_NOTICE",
]

COMPILING_NOTICE = (
    "compiling the numba kernels: this happens once (after installing or upgrading); "
    "later runs load them from numba's cache"
)

try:
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - numba is a core dependency
    numba = None  # type: ignore[assignment]
    HAVE_NUMBA = False


def njit(f):
    return numba.njit(cache=True, fastmath=False)(f) if HAVE_NUMBA else f


def njit_inline(f):
    """Inlined into its callers at numba's IR level, so a constant size argument reaches LLVM."""
    return numba.njit(cache=True, fastmath=False, inline="always")(f) if HAVE_NUMBA else f


def flush_stale_cache(dispatchers, deps, tag: str) -> None:
    """numba's cache of a function is keyed by its own file only: a kernel compiled with an
    older version of a module it calls would load unchanged after that module changed.
    Keep a stamp of the dependencies (``deps``: files) next to the cache of ``dispatchers``
    and flush their caches when it differs."""
    if not HAVE_NUMBA:
        return
    try:
        deps = [Path(p) for p in deps]
        stamp = ";".join(f"{p.name}:{p.stat().st_mtime_ns}:{p.stat().st_size}" for p in deps)
        marker = Path(dispatchers[0]._cache._cache_path) / f"{tag}.deps"
        old = marker.read_text() if marker.exists() else None
        if old != stamp:
            for d in dispatchers:
                d._cache.flush()
            marker.write_text(stamp)
    except (OSError, AttributeError):  # unwritable cache or another numba: compile as usual
        pass


_UNANNOUNCED = [0]  # > 0: inside compiling_unannounced()


@contextlib.contextmanager
def compiling_unannounced():
    """A block whose compilations :func:`announce_compiling` does not announce: a copy
    compiled on purpose each time (not cached), which the notice's "this happens once"
    would misdescribe."""
    _UNANNOUNCED[0] += 1
    try:
        yield
    finally:
        _UNANNOUNCED[0] -= 1


def _numba_internal(dispatcher) -> bool:
    """Whether ``dispatcher`` compiles a function of numba itself (not one of ours)."""
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", None) or ""
    return module == "numba" or module.startswith("numba.")


@contextlib.contextmanager
def announce_compiling(stream=None, message: str = COMPILING_NOTICE):
    """While the block runs, say once on ``stream`` (default stderr) that numba is compiling.

    A first run spends seconds compiling kernels with nothing else to show; numba announces
    each compilation (not a load from its cache) as a ``numba:compile`` event, and the
    listener installed here for the block only prints one line at the first of them that
    compiles a kernel of the package or a plug-in. numba's own helpers (the typed lists a
    batch of simulations is handed in, the implementations of numpy functions) are compiled
    in every process, in a fraction of a second each, and cannot be cached: they are not
    what the line is about."""
    if not HAVE_NUMBA:
        yield
        return
    from numba.core import event

    class _Once(event.Listener):
        said = False

        def on_start(self, ev):
            if not self.said and not _UNANNOUNCED[0] and not _numba_internal(ev.data.get("dispatcher")):
                self.said = True
                print(message, file=stream if stream is not None else sys.stderr, flush=True)

        def on_end(self, ev):
            pass

    with event.install_listener("numba:compile", _Once()):
        yield
