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
import sysconfig
import warnings
from pathlib import Path
from types import FrameType

__all__ = [
    "HAVE_NUMBA",
    "njit",
    "njit_inline",
    "flush_stale_cache",
    "announce_compiling",
    "compiling_unannounced",
    "COMPILING_NOTICE",
    "CompilingWarning",
    "warn_compiling",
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
_ANNOUNCING = [0]  # > 0: inside announce_compiling() (the command line says it itself)
_WARNED = [False]  # CompilingWarning issued in this process


class CompilingWarning(UserWarning):
    """numba is compiling the package's kernels (the first run after installing): issued once
    per process by the Python API; silence it with
    ``warnings.filterwarnings("ignore", category=scara_mj.CompilingWarning)``."""


def _caller_outside() -> tuple[str, int]:
    """The file and line of the innermost frame outside numba and this package (the user's
    call that compiles), for the warning to point at."""
    here = str(Path(__file__).resolve().parent)
    stdlib = sysconfig.get_paths()["stdlib"]
    f: FrameType | None = sys._getframe(1)
    while f is not None:
        name = f.f_code.co_filename
        if not (name.startswith((here, stdlib, "<")) or "numba" in Path(name).parts):
            return name, f.f_lineno
        f = f.f_back
    return "<scara_mj>", 0


@contextlib.contextmanager
def warn_compiling():
    """While the block runs, issue :class:`CompilingWarning` once per process at the first
    compilation of a kernel of the package or a plug-in (not a load from numba's cache), so
    a first ``run()`` from Python does not sit silent for the seconds it compiles. Inside
    :func:`announce_compiling` (the command line) nothing more is said."""
    if _WARNED[0] or _ANNOUNCING[0]:
        yield
        return

    def say():
        if not _WARNED[0]:
            _WARNED[0] = True
            filename, lineno = _caller_outside()
            warnings.warn_explicit(COMPILING_NOTICE, CompilingWarning, filename, lineno)

    with _at_first_compile(say):
        yield


@contextlib.contextmanager
def _at_first_compile(say):
    """While the block runs, call ``say()`` at the first compilation (numba's
    ``numba:compile`` event; a load from the cache is none) of a function that is not
    numba's own, outside :func:`compiling_unannounced`."""
    from numba.core import event

    class _Once(event.Listener):
        said = False

        def on_start(self, ev):
            if not self.said and not _UNANNOUNCED[0] and not _numba_internal(ev.data.get("dispatcher")):
                self.said = True
                say()

        def on_end(self, ev):
            pass

    with event.install_listener("numba:compile", _Once()):
        yield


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
    _ANNOUNCING[0] += 1
    try:
        with _at_first_compile(lambda: print(message, file=stream if stream is not None else sys.stderr, flush=True)):
            yield
    finally:
        _ANNOUNCING[0] -= 1
