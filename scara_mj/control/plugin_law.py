"""A plug-in controller's law in the compiled engine: a numba kernel of one fixed signature.

The built-in laws are data the engine knows (:mod:`.laws`). A plug-in hands the engine its
own compiled law instead: :meth:`Controller.compiled_law` returns a :class:`PluginLaw`, whose
``kernel`` is a function of the signature :data:`PLUGIN_SIGNATURE`::

    status = kernel(t, dt, q, qd, rq, rqd, rqdd, constants, params, state, u)

    t, dt      float64   time of the step and the control period, s
    q, qd      (3,)      the measured joint state (noise included), rad, rad, m and rates
    rq, rqd, rqdd (3,)   the reference at t
    constants  (N,)      the controller model's packed constants
                         (:mod:`scara_mj.model.closed_form`: ``terms_into`` gives M, C, G there)
    params     (p,)      the plug-in's parameters (gains), read only
    state      (s,)      the plug-in's state (integrals, filters), updated in place and
                         shared with the controller's Python side
    u          (3,)      out: the joint forces, N m, N m, N
    status     int64     0; anything else hands this step to the controller's ``__call__``
                         (nothing of ``state`` may have changed then)

Decorate it with :func:`plugin_kernel` (``numba.njit`` with that signature, cached). The
engine calls it as a first-class function, so a plug-in costs one indirect call per step,
not a compilation of the loop. The controller's Python ``__call__`` stays the reference:
check both engines agree with :func:`scara_mj.sim.plugin_check.check_plugin` (step by step;
numba checks no array bounds in the engine, so it also runs a bounds-checked copy of the
kernel). The kernel does not raise (an exception cannot leave numba's C wrapper of it: the
engine notices it after the call and stops the run at that step, the log kept up to it, as
the Python engine keeps it when ``__call__`` raises); it returns a non-zero status.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from numba import types as _t

__all__ = ["PluginLaw", "PLUGIN_SIGNATURE", "plugin_kernel", "check_plugin_law", "check_diagnostic_names"]

_arr = _t.float64[::1]
#: The signature of a plug-in kernel (see the module's docstring).
PLUGIN_SIGNATURE = _t.int64(_t.float64, _t.float64, _arr, _arr, _arr, _arr, _arr, _arr, _arr, _arr, _arr)


def plugin_kernel(f):
    """``numba.njit`` with :data:`PLUGIN_SIGNATURE` and ``cache=True``: a plug-in's kernel.
    The result is callable from Python too (with float64 arrays), e.g. from ``__call__``.

    A kernel defined in a file (a module, a script, a notebook cell) is compiled once and
    loaded from numba's cache afterwards; one defined in code that has no file (``exec`` of
    a string) cannot be cached and is compiled in every process that defines it."""
    try:
        return numba.njit(PLUGIN_SIGNATURE, cache=True)(f)
    except RuntimeError as e:  # numba finds no cache locator for source without a file
        if "cannot cache function" not in str(e):
            raise
        return numba.njit(PLUGIN_SIGNATURE)(f)


@dataclass
class PluginLaw:
    """A plug-in's law for the compiled engine (see the module's docstring).

    kernel : a :func:`plugin_kernel` function
    constants : (N_CONSTANTS,) the controller model's packed constants (``model.constants``)
    params : (p,) float64, the kernel's parameters
    state : (s,) float64, the kernel's state, updated in place (shared with the controller)
    diag_names : names of state entries logged every step as diagnostics
    diag_index : (len(diag_names),) their indices in ``state``
    """

    kernel: Any
    constants: np.ndarray
    params: np.ndarray
    state: np.ndarray
    diag_names: tuple = ()
    diag_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _vector(name: str, a, label: str) -> np.ndarray:
    if type(a) is not np.ndarray or a.dtype != np.float64 or a.ndim != 1 or not a.flags.c_contiguous:
        raise ValueError(
            f"controller {label!r}: PluginLaw.{name} must be a 1-D C-contiguous float64 numpy array "
            f"(it is shared with the kernel, not copied), got {type(a).__name__}"
            + (f" {a.dtype} {a.shape}" if isinstance(a, np.ndarray) else "")
        )
    return a


def check_plugin_law(law: PluginLaw, label: str, n_constants: int) -> None:
    """Refuse a :class:`PluginLaw` the engine cannot run, naming the field: a kernel that is
    not a numba function, arrays of the wrong type (they are shared, not copied), diagnostics
    that do not index the state."""
    if numba is None or not isinstance(law.kernel, numba.core.registry.CPUDispatcher):
        raise ValueError(
            f"controller {label!r}: PluginLaw.kernel must be a numba function of the plug-in "
            f"signature (decorate it with scara_mj.control.plugin_law.plugin_kernel), got "
            f"{type(law.kernel).__name__}"
        )
    _vector("constants", law.constants, label)
    if law.constants.shape != (n_constants,):
        raise ValueError(
            f"controller {label!r}: PluginLaw.constants has shape {law.constants.shape}; expected "
            f"({n_constants},): the model's packed constants (self.model.constants)"
        )
    _vector("params", law.params, label)
    _vector("state", law.state, label)
    idx = np.asarray(law.diag_index)
    if len(law.diag_names) != len(idx) or (len(idx) and (idx.min() < 0 or idx.max() >= len(law.state))):
        raise ValueError(
            f"controller {label!r}: PluginLaw.diag_names {tuple(law.diag_names)} and diag_index "
            f"{idx.tolist()}: one index into state (length {len(law.state)}) per name"
        )


def check_diagnostic_names(law: PluginLaw, python_names, label: str) -> None:
    """Refuse a plug-in whose Python ``diagnostics()`` and ``PluginLaw.diag_names`` name
    different diagnostics: the Python and the compiled engine would log different columns.

    Parameters
    ----------
    law : PluginLaw
        The controller's compiled law.
    python_names : iterable of str
        The names the controller's ``diagnostics()`` gives.
    label : str
        The controller's name, for the message.

    Raises
    ------
    ValueError
        One line naming both lists.
    """
    a, b = tuple(python_names), tuple(law.diag_names)
    if set(a) != set(b):
        raise ValueError(
            f"controller {label!r}: diagnostics() gives {a} but its PluginLaw.diag_names are {b}: the "
            "Python and the compiled engine would log different columns; name the same diagnostics in both"
        )
