"""Typed views of raw addresses for the compiled engine: an integer address and a shape as a
numba array, with no owner and so no reference count (the caller keeps the memory alive).

numba counts references to an array's memory with atomic operations each time an array
crosses a call; the engine's step loop hands its 40-odd arrays to the law and to the log at
every step, so it takes them as borrowed views built here, once per call.
"""

from __future__ import annotations

from numba import types as _t
from numba.extending import intrinsic

__all__ = ["i32_at", "view_f1", "view_f2", "view_f3", "view_i1", "view_b1"]


def _pointer_intrinsic(dtype):
    """An intrinsic: an integer address as a typed pointer (what numba.carray takes)."""

    @intrinsic
    def as_pointer(typingctx, addr):
        sig = _t.CPointer(dtype)(_t.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    return as_pointer


#: An int32 address as a pointer (MuJoCo's warning counters, read by the kernel)
i32_at = _pointer_intrinsic(_t.int32)


def _view_intrinsic(dtype, ndim: int):
    """An intrinsic: (address, shape row) -> a C-contiguous array view of ``ndim`` dimensions
    of ``dtype`` with no owner. It fills numba's array structure directly (what
    ``numba.carray`` does after checking its arguments: those checks, and the formatted
    messages of their errors, cost seconds of compilation in every function that used it)."""
    aryty = _t.Array(dtype, ndim, "C")

    @intrinsic
    def view(typingctx, addr, shape):
        sig = aryty(_t.intp, _t.Array(_t.int64, 1, "C"))

        def codegen(context, builder, signature, args):
            from numba.np.arrayobj import make_array, populate_array

            ptr = builder.inttoptr(args[0], context.get_value_type(_t.CPointer(dtype)))
            shape_ary = make_array(signature.args[1])(context, builder, args[1])
            dims = [builder.load(builder.gep(shape_ary.data, [context.get_constant(_t.intp, j)])) for j in range(ndim)]
            item = context.get_abi_sizeof(context.get_data_type(dtype))
            strides, acc = [], context.get_constant(_t.intp, item)
            for j in reversed(range(ndim)):  # C order: the last dimension is contiguous
                strides.insert(0, acc)
                acc = builder.mul(acc, dims[j])
            out = make_array(aryty)(context, builder)
            populate_array(
                out, data=ptr, shape=dims, strides=strides, itemsize=context.get_constant(_t.intp, item),
                meminfo=None,
            )  # fmt: skip
            return out._getvalue()

        return sig, codegen

    return view


# The views of a packed slot's columns (scara_mj.sim.engine.layout): the address and the
# shape row (padded to 3) of column i, ``view_f2(a[i], d[i])``.
view_f1, view_f2, view_f3 = (_view_intrinsic(_t.float64, n) for n in (1, 2, 3))
view_i1, view_b1 = _view_intrinsic(_t.int64, 1), _view_intrinsic(_t.boolean, 1)
