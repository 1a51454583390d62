"""A software prefetch for the nearest kernels: ask for a cache line a pixel or two before it is read.

A random pixel's candidates (lookup.best_candidate) are one line of the
voxel table and, through it, the lines of K samples, both far apart in
tables of ~0.3 MB each that the other cores' work keeps evicting: two
dependent cache misses that the out-of-order core cannot overlap with the
microsecond of search between them. ``prefetch`` is LLVM's
``llvm.prefetch`` (a hint: no fault, no result), so the kernel can ask for
the next pixels' lines while it solves this one.
"""

from __future__ import annotations

import numba as nb
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def _prefetch(typingctx, array, index):
    """llvm.prefetch (read, keep in all cache levels) of the element ``array[index]``, index a tuple of ints."""

    def codegen(context, builder, signature, args):
        array_type, index_type = signature.args
        view = context.make_array(array_type)(context, builder, args[0])
        indices = [
            context.cast(builder, value, kind, types.intp)
            for value, kind in zip(cgutils.unpack_tuple(builder, args[1], len(index_type)), index_type)
        ]
        pointer = cgutils.get_item_pointer(context, builder, array_type, view, indices, wraparound=False)
        byte_pointer = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        hint = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [byte_pointer, i32, i32, i32]), "llvm.prefetch.p0"
        )
        read, keep, data = ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)
        builder.call(hint, [builder.bitcast(pointer, byte_pointer), read, keep, data])
        return context.get_dummy_value()

    return types.void(array, index), codegen


if nb.config.DISABLE_JIT:  # intrinsics do not run as Python; a hint may be dropped

    def _prefetch(array, index):
        return None


@nb.njit(cache=True, inline="always")
def prefetch(array, index):
    """Hint that ``array[index]`` (a tuple of in-bounds ints, one per axis) is read soon; no effect on results."""
    _prefetch(array, index)
