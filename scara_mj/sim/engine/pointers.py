"""Typed views of raw addresses for the compiled engine: an integer address and a shape as a
numba array, with no owner and so no reference count (the caller keeps the memory alive).

numba counts references to an array's memory with atomic operations each time an array
crosses a call; the engine's step loop hands its 40-odd arrays to the law and to the log at
every step, so it takes them as borrowed views built here, once per call.
"""

from __future__ import annotations

import numba
from numba import types as _t
from numba.extending import intrinsic

from ..._numba import njit

__all__ = ["f64_at", "i64_at", "i32_at", "bool_at", "f1", "f2", "f3", "i1", "b1"]


def _pointer_intrinsic(dtype):
    """An intrinsic: an integer address as a typed pointer (what numba.carray takes)."""

    @intrinsic
    def as_pointer(typingctx, addr):
        sig = _t.CPointer(dtype)(_t.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    return as_pointer


f64_at, i64_at, bool_at, i32_at = (_pointer_intrinsic(x) for x in (_t.float64, _t.int64, _t.boolean, _t.int32))


# The accessors of a packed slot (scara_mj.sim.engine.layout): column i of the addresses `a`
# and of the shapes `d` (rows of (ndim,) padded to 3) as a borrowed array.
@njit
def f1(a, d, i):
    """Column i as a float64 array of one dimension."""
    return numba.carray(f64_at(a[i]), (d[i, 0],))


@njit
def f2(a, d, i):
    """Column i as a float64 array of two dimensions."""
    return numba.carray(f64_at(a[i]), (d[i, 0], d[i, 1]))


@njit
def f3(a, d, i):
    """Column i as a float64 array of three dimensions."""
    return numba.carray(f64_at(a[i]), (d[i, 0], d[i, 1], d[i, 2]))


@njit
def i1(a, d, i):
    """Column i as an int64 array of one dimension."""
    return numba.carray(i64_at(a[i]), (d[i, 0],))


@njit
def b1(a, d, i):
    """Column i as a bool array of one dimension."""
    return numba.carray(bool_at(a[i]), (d[i, 0],))
