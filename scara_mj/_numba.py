"""numba, as every compiled kernel of the package uses it (the lowest layer: imports nothing
of the package).

``njit`` compiles with ``cache=True`` and ``fastmath=False`` (the kernels must give the
numpy results to the last bits that matter); numba is a core dependency.
:func:`flush_stale_cache` works around numba keying a function's cache by its own file only.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import sysconfig
import warnings
from pathlib import Path
from types import FrameType
from typing import Any

import numba

__all__ = [
    "njit",
    "njit_inline",
    "njit_internal",
    "AddressCall",
    "request_install",
    "install_requested",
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


def njit(f):
    return numba.njit(cache=True, fastmath=False)(f)


def njit_internal(f):
    """For a function only compiled code calls: numba builds it no entry point from Python
    (nor a C one), a third of what a small function costs to compile. Calling it from Python
    raises."""
    return numba.njit(cache=True, fastmath=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)(f)


def njit_inline(f):
    """Inlined into its callers at numba's IR level: a constant size argument reaches LLVM,
    and a function with one compiled caller is not compiled a second time in it."""
    return numba.njit(cache=True, fastmath=False, inline="always")(f)


class AddressCall:
    """A C function (``numba.cfunc`` of signature ``sig``) that compiled code calls through an
    address set at run time, so that its callers do not contain it.

    numba links the whole code of a compiled callee into each compiled caller and optimizes it
    there again: a large kernel called from several cached functions is compiled once per
    caller on a first run. Called through an address, it is compiled once (its own cfunc);
    the callers hold an indirect call. The address lives in an 8-byte cell that the process's
    linker knows as ``symbol`` (registered here, at import), so the callers can be cached
    like any function calling a C library: each process resolves the name when it loads them.
    :meth:`install` compiles ``pyfunc`` as the cfunc and stores its address (once per process,
    before compiled code calls :attr:`call`); until then :attr:`call` returns ``missing``
    without calling. Needs numba. The C function must not raise: numba's C wrapper would
    print the exception and return 0.

    ``call`` is an intrinsic taking one tuple: the arguments of ``sig``, each C pointer
    (``types.CPointer``) given as a C-contiguous array of its element type (its data is
    passed), numbers cast to the C type.
    """

    def __init__(self, symbol: str, pyfunc, sig, missing: int):
        import llvmlite.binding as llvm
        import numpy as np
        from numba.core.caching import FunctionCache

        self.symbol, self.pyfunc, self.sig = symbol, pyfunc, sig
        self._cell = np.zeros(1, dtype=np.uint64)  # the address; kept alive with this object
        llvm.add_symbol(symbol, self._cell.ctypes.data)
        self.call = _address_call_intrinsic(symbol, sig, missing)
        self.cfunc: Any = None  # the numba.cfunc, once installed
        self._cache = FunctionCache(pyfunc)  # the cfunc's cache, for flush_stale_cache
        self._child: subprocess.Popen | None = None  # a process compiling it into the cache
        _ADDRESS_CALLS[symbol] = self

    def cached(self) -> bool:
        """Whether numba's cache holds this C function for this machine and source, so that
        :meth:`install` loads it instead of compiling it."""
        from numba.core import sigutils
        from numba.core.registry import cpu_target
        from numba.core.typing import signature

        try:
            args, ret = sigutils.normalize_signature(self.sig)
            key = self._cache._index_key(signature(ret, *args), cpu_target.target_context.codegen())
            return key in self._cache._cache_file._load_index()
        except Exception:  # noqa: BLE001 - another numba's cache layout: say not cached
            return False

    def install(self) -> None:
        """Compile ``pyfunc`` as a cfunc of the signature (or load it from numba's cache) and
        store its address; later calls return at once. When :func:`request_install` started a
        process compiling it, wait for that process first and load what it cached."""
        if self.cfunc is None:
            if self._child is not None:
                _wait(self._child)
                self._child = None
            self.cfunc = numba.cfunc(self.sig, cache=True)(self.pyfunc)
            self._cell[0] = self.cfunc.address


_ADDRESS_CALLS: dict[str, AddressCall] = {}  # by symbol: what a compiling child installs
_REQUESTED: list[AddressCall] = []  # requested, not yet installed (install_requested)

# The child's program: import each module (which makes its AddressCalls), install the symbols.
# The child's program (argv: the folder holding this copy of the package, then
# module:symbol pairs): import this copy (put first on the path only when another would be
# found), import each module (which makes its AddressCalls), install the symbols.
_CHILD = (
    "import importlib, importlib.util, os, sys\n"
    "root = sys.argv[1]\n"
    f"spec = importlib.util.find_spec({__name__.split('.')[0]!r})\n"
    "if spec is None or os.path.dirname(os.path.dirname(spec.origin)) != root:\n"
    "    sys.path.insert(0, root)\n"
    "for pair in sys.argv[2:]:\n"
    "    module, symbol = pair.split(':')\n"
    "    importlib.import_module(module)\n"
    f"    importlib.import_module({__name__!r})._ADDRESS_CALLS[symbol].install()\n"
)
_CHILD_TIMEOUT_S = 900.0


def request_install(calls) -> None:
    """The C functions ``calls`` (:class:`AddressCall`) will be needed: those numba's cache
    lacks are compiled now by one child process, into the cache, while this process goes on
    (compiling the loop that calls them, say); :func:`install_requested` or each one's
    :meth:`~AddressCall.install` waits for it and loads them. numba compiles one function at a
    time per process: a second process is what lets a first run compile on two cores. If the
    child fails, the install compiles here as it would have."""
    todo = [c for c in calls if c.cfunc is None and c not in _REQUESTED]
    if not todo:
        return
    _REQUESTED.extend(todo)
    cold = [c for c in todo if c._child is None and not c.cached()]
    if not cold:
        return
    from numba.core import event

    # The listeners of numba's compile event (the first-run notice) hear of it here, where the
    # compile starts, not in the child.
    event.start_event("numba:compile", data={"dispatcher": None})
    event.end_event("numba:compile", data={"dispatcher": None})
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        child = subprocess.Popen(
            [sys.executable, "-c", _CHILD, root, *(f"{c.pyfunc.__module__}:{c.symbol}" for c in cold)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:  # no process to be had: install compiles here
        return
    for c in cold:
        c._child = child


def install_requested() -> None:
    """Install every C function :func:`request_install` was asked for (a compiled caller is
    about to run): wait for the child compiling them, if any, and load them."""
    while _REQUESTED:
        _REQUESTED.pop().install()


def _wait(child: subprocess.Popen) -> None:
    """Wait for a compiling child (killed after a generous limit: the install then compiles
    here)."""
    try:
        child.wait(timeout=_CHILD_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def _address_call_intrinsic(symbol, sig, missing):
    from llvmlite import ir
    from numba.core import cgutils, types
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array

    @intrinsic
    def call(typingctx, args):
        if not isinstance(args, types.BaseTuple) or len(args) != len(sig.args):
            return None
        for a, want in zip(args, sig.args):
            if isinstance(want, types.CPointer):
                if not (isinstance(a, types.Array) and a.layout == "C" and a.dtype == want.dtype):
                    return None  # (numba reports the call as not typable)
            elif not isinstance(a, (types.Integer, types.Float, types.Boolean)):
                return None
        call_sig = sig.return_type(args)

        def codegen(context, builder, signature, vals):
            (tup,) = vals
            cvals = []
            for i, (a, want) in enumerate(zip(signature.args[0], sig.args)):
                v = builder.extract_value(tup, i)
                cvals.append(
                    make_array(a)(context, builder, v).data
                    if isinstance(want, types.CPointer)
                    else context.cast(builder, v, a, want)
                )
            cell = builder.module.globals.get(symbol)
            if cell is None:
                cell = ir.GlobalVariable(builder.module, ir.IntType(64), name=symbol)
            addr = builder.load(cell)
            ret = context.get_value_type(sig.return_type)
            fnty = ir.FunctionType(ret, [context.get_value_type(t) for t in sig.args])
            out = cgutils.alloca_once_value(builder, ir.Constant(ret, missing))
            with builder.if_then(builder.icmp_unsigned("!=", addr, ir.Constant(addr.type, 0)), likely=True):
                builder.store(builder.call(builder.inttoptr(addr, fnty.as_pointer()), cvals), out)
            return builder.load(out)

        return call_sig, codegen

    return call


def flush_stale_cache(dispatchers, deps, tag: str) -> None:
    """numba's cache of a function is keyed by its own file only: a kernel compiled with an
    older version of a module it calls would load unchanged after that module changed.
    Keep a stamp of the dependencies (``deps``: files) next to the cache of ``dispatchers``
    and flush their caches when it differs."""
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
        frozen = name.startswith("<") and name not in ("<string>", "<stdin>")  # python -c / stdin: the user's
        if not (name.startswith((here, stdlib)) or frozen or "numba" in Path(name).parts):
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
    _ANNOUNCING[0] += 1
    try:
        with _at_first_compile(lambda: print(message, file=stream if stream is not None else sys.stderr, flush=True)):
            yield
    finally:
        _ANNOUNCING[0] -= 1
