"""Helpers the generated kernels call (numba intrinsics); see pipeline/compiler.py.

`pool_entry(pool, L, lidx, shape)` is one entry of a node's memory: a scalar of the pool, or a
C-contiguous view of `shape` starting at element L[lidx], built without a memory-info pointer.
The pools outlive every kernel call, so the views need no reference counting. With the block
functions inlined into the kernel, the compiler then sees every array's meminfo as null and
removes all incref/decref pairs, and a literal size (a signal buffer's width) lets it fold the
blocks' width loops; a size of -1 is read from L. Slicing with `.reshape` instead costs an atomic
refcount per view and a helper call per reshape. One intrinsic per entry, rather than indexing
L and the pool in the kernel's code: the main job's kernel has ~400 entries, and typing and
lowering their ~800 getitems (numba tries every getitem overload on each) took a third of its
compile.

`pool_bytes(block, offset, count, dtype)` is the same kind of view, 1-D, of `count` elements
of `dtype` at byte `offset` of a uint8 block: the pools share one block, so the kernel takes
one array argument instead of four.

`write_rows(frames, row, signals)` copies each signal's sample into row `row` of its frame, and
`read_row(signal, frame, row)` one input frame's row into its signal: the kernel's copies
between signals and frames, as the elements' bytes. Written as indexing (`y[c, j] = s[j]`), a
kernel with every signal tapped had two getitem/setitem statements per signal and sample, and
typing and lowering those (each indexing tries numba's overloads, and lowers its index checks)
took about as long as the rest of a small kernel's compile.
"""
from numba.core import cgutils, types
from numba.extending import intrinsic
from numba.np.arrayobj import load_item


@intrinsic
def pool_bytes(typingctx, block, offset, count, dtype):
    if not (isinstance(block, types.Array) and block.ndim == 1 and block.dtype == types.uint8
            and isinstance(offset, types.Integer) and isinstance(count, types.Integer)
            and isinstance(dtype, types.NumberClass)):
        return None
    elem = dtype.instance_type
    result = types.Array(elem, 1, "C")

    def codegen(context, builder, sig, args):
        offset = context.cast(builder, args[1], sig.args[1], types.intp)
        elem_type = context.get_data_type(elem)
        start = builder.gep(_field(context, builder, sig.args[0], args[0], "data"), [offset])
        data = builder.bitcast(start, elem_type.as_pointer())
        count = context.cast(builder, args[2], sig.args[2], types.intp)
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(elem_type))
        return _array_value(context, builder, result, data, [count], [itemsize], itemsize)

    return result(block, offset, count, dtype), codegen


@intrinsic
def pool_entry(typingctx, pool, layout, lidx, shape):
    """Entry `lidx` of the layout vector: a scalar of the pool (shape ()) or a C-contiguous view
    of `shape` starting at element L[lidx]; a size of -1 is read from L (1-D: L[lidx+1] - L[lidx],
    n-D: L[lidx+2+d]). One call instead of two to four getitems, a subtraction and a tuple."""
    if not (isinstance(pool, types.Array) and pool.ndim == 1 and isinstance(layout, types.Array)
            and layout.ndim == 1 and layout.dtype == types.int64 and isinstance(lidx, types.Integer)
            and isinstance(shape, types.BaseTuple) and all(isinstance(t, types.Integer) for t in shape)):
        return None
    nd = len(shape)
    result = pool.dtype if nd == 0 else types.Array(pool.dtype, nd, "C")

    def codegen(context, builder, sig, args):
        pool_data = _field(context, builder, sig.args[0], args[0], "data")
        offsets = _field(context, builder, sig.args[1], args[1], "data")
        first = context.cast(builder, args[2], sig.args[2], types.intp)

        def at(offset):                           # L[lidx + offset]
            index = builder.add(first, context.get_constant(types.intp, offset))
            return builder.load(builder.gep(offsets, [index]))

        start = at(0)
        data = builder.gep(pool_data, [start])
        if nd == 0:
            return load_item(context, builder, sig.args[0], data)
        minus_one = context.get_constant(types.intp, -1)
        dims = []
        for d, (size, size_type) in enumerate(zip(cgutils.unpack_tuple(builder, args[3], nd), sig.args[3])):
            size = context.cast(builder, size, size_type, types.intp)
            stored = builder.sub(at(1), start) if nd == 1 else at(2 + d)
            dims.append(builder.select(builder.icmp_signed("==", size, minus_one), stored, size))
        itemsize = context.get_constant(types.intp,
                                        context.get_abi_sizeof(context.get_data_type(pool.dtype)))
        strides, acc = [], itemsize
        for d in reversed(dims):
            strides.append(acc)
            acc = builder.mul(acc, d)
        return _array_value(context, builder, result, data, dims, strides[::-1], itemsize)

    return result(pool, layout, lidx, shape), codegen


def _field(context, builder, array_type, value, name):
    """One field of an array's struct value, without copying the struct to the stack."""
    position = context.data_model_manager[array_type].get_field_position(name)
    return builder.extract_value(value, position)


def _array_value(context, builder, array_type, data, dims, strides, itemsize):
    """The struct value of a view without memory-info (meminfo and parent null), built in
    registers: populate_array builds it in a stack slot, and with ~400 entries in the main
    job's kernel those slots made LLVM's SROA pass the largest part of its compile."""
    model = context.data_model_manager[array_type]
    value = cgutils.get_null_value(model.get_value_type())
    nitems = context.get_constant(types.intp, 1)
    for d in dims:
        nitems = builder.mul(nitems, d)
    intp = context.get_value_type(types.intp)
    fields = {"nitems": nitems, "itemsize": itemsize, "data": data,
              "shape": cgutils.pack_array(builder, dims, ty=intp),
              "strides": cgutils.pack_array(builder, strides, ty=intp)}
    for name, field in fields.items():
        value = builder.insert_value(value, field, model.get_field_position(name))
    return value


@intrinsic
def write_rows(typingctx, frames, row, signals):
    """Row `row` of each frame (2-D, C-contiguous) := its signal's sample (1-D, of the frame's
    width and dtype); the frames and the signals are tuples, paired in order."""
    if not (isinstance(frames, types.BaseTuple) and isinstance(signals, types.BaseTuple)
            and len(frames) == len(signals) and isinstance(row, types.Integer)
            and all(_is_frame(f) and _is_signal(s, f) for f, s in zip(frames, signals))):
        return None

    def codegen(context, builder, sig, args):
        row = context.cast(builder, args[1], sig.args[1], types.intp)
        frames = cgutils.unpack_tuple(builder, args[0], len(sig.args[0]))
        signals = cgutils.unpack_tuple(builder, args[2], len(sig.args[2]))
        for frame_type, frame, signal_type, signal in zip(sig.args[0], frames, sig.args[2], signals):
            width = _dim(context, builder, frame_type, frame, 1)
            _copy_elements(builder, _row(context, builder, frame_type, frame, row, width),
                           _field(context, builder, signal_type, signal, "data"), width)
        return context.get_dummy_value()

    return types.none(frames, row, signals), codegen


@intrinsic
def read_row(typingctx, signal, frame, row):
    """signal (1-D, of the frame's width and dtype) := row `row` of the frame (2-D, C-contiguous)."""
    if not (_is_frame(frame) and _is_signal(signal, frame) and isinstance(row, types.Integer)):
        return None

    def codegen(context, builder, sig, args):
        signal, frame, row = args
        row = context.cast(builder, row, sig.args[2], types.intp)
        width = _dim(context, builder, sig.args[1], frame, 1)
        _copy_elements(builder, _field(context, builder, sig.args[0], signal, "data"),
                       _row(context, builder, sig.args[1], frame, row, width), width)
        return context.get_dummy_value()

    return types.none(signal, frame, row), codegen


def _is_frame(t) -> bool:
    return isinstance(t, types.Array) and t.ndim == 2 and t.layout == "C"


def _is_signal(t, frame) -> bool:
    return isinstance(t, types.Array) and t.ndim == 1 and t.layout == "C" and t.dtype == frame.dtype


def _dim(context, builder, array_type, value, d):
    return builder.extract_value(_field(context, builder, array_type, value, "shape"), d)


def _row(context, builder, frame_type, frame, row, width):
    """Pointer to the first element of row `row` of a C-contiguous 2-D frame `width` wide."""
    return builder.gep(_field(context, builder, frame_type, frame, "data"), [builder.mul(row, width)])


def _copy_elements(builder, dst, src, count):
    """dst[j] = src[j] for j < count, element by element in the arrays' data type (a bool's byte
    as it is): the widths are constants once the views are built, so LLVM unrolls it."""
    with cgutils.for_range(builder, count) as loop:
        builder.store(builder.load(builder.gep(src, [loop.index])), builder.gep(dst, [loop.index]))
