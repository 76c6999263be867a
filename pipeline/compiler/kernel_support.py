"""Helpers the generated kernels call (numba intrinsics); see pipeline/compiler.py.

`pool_view(pool, start, shape)` is a C-contiguous view of `shape` into a pool, starting at
element `start`, built without a memory-info pointer: the pools outlive every kernel call, so
the views need no reference counting. With the block functions inlined into the kernel, the
compiler then sees every array's meminfo as null and removes all incref/decref pairs, and a
literal shape (a signal buffer's width) lets it fold the blocks' width loops. Slicing with
`.reshape` instead costs an atomic refcount per view and a helper call per reshape.

`pool_bytes(block, offset, count, dtype)` is the same kind of view, 1-D, of `count` elements
of `dtype` at byte `offset` of a uint8 block: the pools share one block, so the kernel takes
one array argument instead of four.
"""
from numba.core import cgutils, types
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array


@intrinsic
def pool_view(typingctx, pool, start, shape):
    if not (isinstance(pool, types.Array) and pool.ndim == 1 and isinstance(shape, types.BaseTuple)
            and all(isinstance(t, types.Integer) for t in shape)):
        return None
    nd = len(shape)
    result = types.Array(pool.dtype, nd, "C")

    def codegen(context, builder, sig, args):
        src = make_array(sig.args[0])(context, builder, value=args[0])
        data = builder.gep(src.data, [args[1]])
        dims = [context.cast(builder, d, t, types.intp)
                for d, t in zip(cgutils.unpack_tuple(builder, args[2], nd), sig.args[2])]
        itemsize = context.get_constant(types.intp,
                                        context.get_abi_sizeof(context.get_data_type(pool.dtype)))
        strides, acc = [], itemsize
        for d in reversed(dims):
            strides.append(acc)
            acc = builder.mul(acc, d)
        view = make_array(result)(context, builder)
        populate_array(view, data=data, shape=dims, strides=strides[::-1], itemsize=itemsize,
                       meminfo=None)
        return view._getvalue()

    return result(pool, start, shape), codegen


@intrinsic
def pool_bytes(typingctx, block, offset, count, dtype):
    if not (isinstance(block, types.Array) and block.ndim == 1 and block.dtype == types.uint8
            and isinstance(offset, types.Integer) and isinstance(count, types.Integer)
            and isinstance(dtype, types.NumberClass)):
        return None
    elem = dtype.instance_type
    result = types.Array(elem, 1, "C")

    def codegen(context, builder, sig, args):
        src = make_array(sig.args[0])(context, builder, value=args[0])
        offset = context.cast(builder, args[1], sig.args[1], types.intp)
        elem_type = context.get_data_type(elem)
        data = builder.bitcast(builder.gep(src.data, [offset]), elem_type.as_pointer())
        count = context.cast(builder, args[2], sig.args[2], types.intp)
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(elem_type))
        view = make_array(result)(context, builder)
        populate_array(view, data=data, shape=[count], strides=[itemsize], itemsize=itemsize,
                       meminfo=None)
        return view._getvalue()

    return result(block, offset, count, dtype), codegen
