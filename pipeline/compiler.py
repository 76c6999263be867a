"""Compilation: one generated numba kernel per node (the analogue of building an xPC target).

For a node, the compiler

1. lays out every array the node needs in three pools (float64 `F`, int64 `I`, bool `B`):
   each block's `data()` constants and `state()`, one buffer per signal (the current sample of
   every output port), and the frames that go in and out of the node. A layout vector `L` holds
   the offsets and shapes; pools and `L` share one memory block `M`, so the kernel is called
   as `kernel(M, k0, n)` whatever the graph;
2. generates the kernel's Python source: a prologue that carves named views out of the pools,
   then a loop over the frame's samples that, at each sample k, copies inputs arriving at their
   ticks, runs every block's output function in sorted order (slower blocks on their ticks:
   Simulink single-tasking multirate), then every update function, then copies outgoing signals
   into their frames;
3. writes the source to the kernel cache under a name derived from its content (which includes
   a hash of every block's source code) and imports it, so numba's own on-disk cache lets an
   unchanged graph start without compiling.

Parameter values live in the pools, not in the code: two subjects' profiles share one kernel.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .block import ParamError, port_arg
from .errors import Diagnostic, UserError
from .model import Model

POOLS = {"f": np.float64, "i": np.int64, "b": np.bool_}
POOL_NAMES = {"f": "F", "i": "I", "b": "B"}
DTYPE_POOL = {"float64": "f", "int64": "i", "bool": "b"}
KERNEL_FORMAT = 4   # bump when the generated code's conventions change
#: The pools live in one byte block, passed to the kernel as its only array: numba unboxes
#: each array argument on every call (~30 ns each), a quarter of a frame call's cost.
#: Block layout: a header of 6 int64 (byte offset and length of F, I, B), then L (the entries'
#: offsets and shapes) at byte HEADER_BYTES, then F, I and B, each starting on an ALIGN boundary.
ALIGN = 64
HEADER_BYTES = 64


def cache_dir() -> Path:
    root = os.environ.get("REHABFLOW_CACHE_DIR")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rehabflow"


@dataclass
class Entry:
    """One array (or scalar) in a pool."""

    var: str          # variable name in the kernel
    pool: str         # "f", "i" or "b"
    start: int
    shape: tuple      # () for a scalar
    lidx: int         # index of its first element in L
    literal: tuple = ()   # per dimension: is its size written into the code (structural)?

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1


class Layout:
    def __init__(self):
        self.entries: dict[str, Entry] = {}
        self.chunks = {p: [] for p in POOLS}
        self.sizes = {p: 0 for p in POOLS}
        self.L: list[int] = []

    def add(self, var: str, value, literal=()) -> Entry:
        """Place `value` in its pool. `literal` marks dimensions whose size is structural (a
        signal's width): the kernel's code states them, so the compiler can unroll on them."""
        if isinstance(value, np.ndarray) and value.ndim == 0:
            raise TypeError(f"{var}: a 0-d array cannot be state; use a 1-element array")
        arr = np.asarray(value)
        pool = _pool_of(arr, var)
        arr = np.ascontiguousarray(arr, dtype=POOLS[pool])
        scalar = np.ndim(value) == 0 and not isinstance(value, np.ndarray)
        start = self.sizes[pool]
        shape = () if scalar else arr.shape
        entry = Entry(var, pool, start, shape, len(self.L),
                      tuple(literal) + (False,) * (len(shape) - len(literal)))
        self.L.append(start)
        if not scalar:
            self.L.append(start + arr.size)
            self.L.extend(arr.shape if arr.ndim > 1 else ())
        self.chunks[pool].append(arr.ravel())
        self.sizes[pool] += arr.size
        self.entries[var] = entry
        return entry

    def pools(self) -> dict[str, np.ndarray]:
        """The memory block "m" holding everything, and views of its parts: the pools "f",
        "i", "b" (at least one element each) and the offsets "l"."""
        parts = {"l": np.asarray(self.L or [0], dtype=np.int64)}
        for pool, chunks in self.chunks.items():
            data = np.concatenate(chunks) if chunks else np.zeros(0, POOLS[pool])
            parts[pool] = data.astype(POOLS[pool]) if data.size else np.zeros(1, POOLS[pool])
        offsets, end = {}, HEADER_BYTES
        for name in ("l", "f", "i", "b"):
            offsets[name] = end
            end = -(-(end + parts[name].nbytes) // ALIGN) * ALIGN
        raw = np.zeros(end + ALIGN, np.uint8)
        skip = -raw.ctypes.data % ALIGN                    # the block itself starts aligned
        block = raw[skip:skip + end]
        out = {"m": block}
        for name, part in parts.items():
            view = block[offsets[name]:offsets[name] + part.nbytes].view(part.dtype)
            view[:] = part
            out[name] = view
        header = block[:48].view(np.int64)
        for i, name in enumerate(("f", "i", "b")):
            header[2 * i], header[2 * i + 1] = offsets[name], parts[name].size
        return out

    def block_prologue(self) -> list[str]:
        """The kernel's first lines: the pools and L as views of the memory block M."""
        return ["    H = pool_bytes(M, 0, 6, np.int64)",
                f"    L = pool_bytes(M, {HEADER_BYTES}, {max(len(self.L), 1)}, np.int64)",
                "    F = pool_bytes(M, H[0], H[1], np.float64)",
                "    I = pool_bytes(M, H[2], H[3], np.int64)",
                "    B = pool_bytes(M, H[4], H[5], np.bool_)"]

    def view(self, pools: dict, var: str) -> np.ndarray:
        e = self.entries[var]
        flat = pools[e.pool][e.start:e.start + e.size]
        return flat.reshape(e.shape) if e.shape else flat

    def prologue_line(self, e: Entry) -> str:
        P = POOL_NAMES[e.pool]
        if not e.shape:
            return f"    {e.var} = {P}[L[{e.lidx}]]"
        dims = []
        for d, size in enumerate(e.shape):
            if e.literal[d]:
                dims.append(str(size))
            elif len(e.shape) == 1:
                dims.append(f"L[{e.lidx + 1}] - L[{e.lidx}]")
            else:
                dims.append(f"L[{e.lidx + 2 + d}]")
        return f"    {e.var} = pool_view({P}, L[{e.lidx}], ({', '.join(dims)},))"


def _pool_of(arr: np.ndarray, var: str) -> str:
    kind = arr.dtype.kind
    if kind == "f":
        return "f"
    if kind in "iu":
        return "i"
    if kind == "b":
        return "b"
    raise TypeError(f"{var}: arrays of dtype {arr.dtype} cannot go into a kernel "
                    "(use float64, int64 or bool)")


@dataclass
class Port:
    """A signal entering or leaving a node, framed at its own rate."""

    signal: tuple
    width: int
    dtype: str
    ratio: int        # base-rate samples per sample of this signal
    frame_var: str
    counter: int      # index into the node's counter array
    #: samples accumulate over several calls (a tap only listeners read) until the runtime
    #: drains the port; otherwise each call starts the frame afresh
    batched: bool = False


@dataclass
class NodePlan:
    model: Model
    node: str
    blocks: list
    inputs: list = field(default_factory=list)
    outputs: list = field(default_factory=list)
    layout: Layout = field(default_factory=Layout)
    source: str = ""
    block_vars: dict = field(default_factory=dict)   # block -> {data/state name: var}
    signal_vars: dict = field(default_factory=dict)  # signal -> var
    state_vars: list = field(default_factory=list)
    data_vars: list = field(default_factory=list)
    io_blocks: list = field(default_factory=list)   # I/O blocks of the node (Python, outside the kernel)
    uses_stop: bool = False                          # a block of the node can end the run
    ahead: list = field(default_factory=list)       # Ports of signals sent one frame ahead
    max_frame: int = 1


def frames_capacity(n: int, ratio: int) -> int:
    return -(-n // ratio)


def ahead_signals(model: Model, frame: int) -> set:
    """Signals between nodes sent one frame ahead: outputs of blocks that know at least a
    frame of their future from their state (a delay of N ≥ frame samples)."""
    out = set()
    for (dst, _), src in model.driver.items():
        producer = model.blocks[src[0]]
        if producer.node == model.blocks[dst].node or "ahead" not in producer.cls.functions():
            continue
        if producer.inst.lookahead() >= frames_capacity(frame, model.ratio(src[0])):
            out.add(src)
    return out


def plan_node(model: Model, node: str, outputs: list[tuple], max_frame: int, ahead=(),
              batched=(), batch_samples: int = 0) -> NodePlan:
    """Lay out a node's arrays. `outputs` are the signals produced here that leave the node;
    `ahead` those among them sent one frame ahead (a delay's output carrying feedback to another
    node: after each frame the kernel also writes the next frame's samples, known from state);
    `batched` those among them that collect up to `batch_samples` base samples over several
    calls before the runtime drains them (taps read by listeners only: no per-frame work).

    I/O blocks stay outside the kernel: a source's outputs enter it as input frames, and every
    signal a sink consumes leaves it as an output frame.
    """
    names = model.nodes[node]
    members = [model.blocks[b] for b in names]
    plan = NodePlan(model, node, [b for b in members if not b.cls.io], max_frame=max_frame)
    plan.io_blocks = [b for b in members if b.cls.io]
    for b in plan.io_blocks:
        if b.inputs and b.outputs:
            raise TypeError(f"I/O block type {b.cls.type} has inputs and outputs: "
                            "an I/O block is a source or a sink")
    lay = plan.layout
    errors = []
    for bi, info in enumerate(plan.blocks):
        try:
            data, state = block_arrays(info)
        except ParamError as exc:
            errors.append(_param_diagnostic(info, exc))
            continue
        clash = set(data) & set(state)
        if clash:
            raise TypeError(f"block {info.cls.type}: {sorted(clash)} are both data and state")
        plan.block_vars[info.name] = {}
        for kind, items in (("data", data), ("state", state)):
            for key, value in items.items():
                var = f"b{bi}_{key}"
                lay.add(var, value)
                plan.block_vars[info.name][key] = var
                (plan.state_vars if kind == "state" else plan.data_vars).append(var)
    if errors:
        raise UserError(errors)
    signal_index = 0

    def signal_var(sig):
        nonlocal signal_index
        sb = model.blocks[sig[0]]
        var = f"s{signal_index}"
        signal_index += 1
        lay.add(var, np.zeros(sb.out_widths[sig[1]], dtype=_np_dtype(sb.out_dtypes[sig[1]])), (True,))
        plan.signal_vars[sig] = var
        return var

    for info in plan.blocks:
        for o in info.outputs:
            signal_var((info.name, o.name))
    external = []
    for info in plan.blocks + [b for b in plan.io_blocks if b.inputs]:
        for p in info.inputs:
            src = model.driver[(info.name, p.name)]
            if src not in plan.signal_vars:
                signal_var(src)
                external.append(src)
    sink_inputs = [model.driver[(b.name, p.name)] for b in plan.io_blocks for p in b.inputs]
    outputs = list(dict.fromkeys(list(outputs) + sink_inputs))
    batched = set(batched) - set(sink_inputs) - set(ahead)     # sinks read each frame
    for sig in outputs:   # an I/O source's output wanted elsewhere passes through the kernel
        if sig not in plan.signal_vars:
            signal_var(sig)
            external.append(sig)
    counter = 0
    for kind, signals in (("x", external), ("y", outputs)):
        for j, sig in enumerate(signals):
            sb = model.blocks[sig[0]]
            width, dtype = sb.out_widths[sig[1]], sb.out_dtypes[sig[1]]
            ratio = model.ratio(sig[0])
            var = f"{kind}{j}"
            batch = kind == "y" and sig in batched
            span = max(max_frame, batch_samples) if batch else max_frame
            lay.add(var, np.zeros((frames_capacity(span, ratio) + batch, width), _np_dtype(dtype)),
                    (False, True))
            port = Port(sig, width, dtype, ratio, var, counter, batch)
            (plan.inputs if kind == "x" else plan.outputs).append(port)
            counter += 1
    for j, sig in enumerate(ahead):
        info = model.blocks[sig[0]]
        ratio = model.ratio(sig[0])
        rows = frames_capacity(max_frame, ratio)
        if "ahead" not in info.cls.functions() or info.inst.lookahead() < rows:
            raise ValueError(f"{sig[0]} cannot send {rows} samples ahead")
        var = f"a{j}"
        lay.add(var, np.zeros((rows, info.out_widths[sig[1]]), _np_dtype(info.out_dtypes[sig[1]])),
                (False, True))
        plan.ahead.append(Port(sig, info.out_widths[sig[1]], info.out_dtypes[sig[1]], ratio, var, -1))
    lay.add("counters", np.zeros(max(counter, 1), np.int64), (True,))
    lay.add("current", np.zeros(1, np.int64), (True,))
    lay.add("stop", np.zeros(1, np.int64), (True,))
    plan.source = generate_source(plan)
    return plan


def block_arrays(info) -> tuple[dict, dict]:
    """A block's data() and state(); from the on-disk cache for blocks that allow it."""
    if not info.cls.cache_data:
        return info.inst.data(info.ctx), info.inst.state(info.ctx)
    from .registry import library_hash
    ctx = info.ctx
    key_text = repr((info.cls.type, library_hash(), ctx.rate, ctx.base_rate,
                     sorted(ctx.in_widths.items()), sorted(ctx.out_widths.items()),
                     sorted(ctx.in_dtypes.items()), sorted(ctx.out_dtypes.items()),
                     [(p.name, _param_key(getattr(info.inst.p, p.name))) for p in info.cls.params]))
    path = cache_dir() / "data" / f"{hashlib.sha256(key_text.encode()).hexdigest()[:24]}.npz"
    if path.exists():
        try:
            with np.load(path, allow_pickle=False) as stored:
                return _unpack(stored, "d:"), _unpack(stored, "s:")
        except (OSError, ValueError, KeyError):
            pass          # a damaged entry: compute it again
    data, state = info.inst.data(ctx), info.inst.state(ctx)
    arrays = {f"d:{k}": np.asarray(v) for k, v in data.items()}
    arrays.update({f"s:{k}": np.asarray(v) for k, v in state.items()})
    scalars = [k for k, v in {**{f"d:{k}": v for k, v in data.items()},
                              **{f"s:{k}": v for k, v in state.items()}}.items()
               if np.ndim(v) == 0 and not isinstance(v, np.ndarray)]
    arrays["@scalars"] = np.asarray(scalars, dtype=str)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)
    return data, state


def _param_key(value):
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.shape, hashlib.sha256(value.tobytes()).hexdigest())
    return repr(value)


def _unpack(stored, prefix: str) -> dict:
    scalars = set(stored["@scalars"].tolist())
    out = {}
    for name in stored.files:
        if name.startswith(prefix):
            value = stored[name]
            out[name[len(prefix):]] = value.item() if name in scalars else value
    return out


def _param_diagnostic(info, exc: ParamError) -> Diagnostic:
    loc = info.flat.params[exc.param].loc if exc.param in info.flat.params else info.flat.loc
    what = f"parameter '{exc.param}' of {info.cls.type}" if exc.param else info.cls.type
    return Diagnostic(f"{what}: {exc.message}", loc, block=info.name, allowed=exc.allowed)


def _np_dtype(dtype: str):
    return {"float64": np.float64, "int64": np.int64, "bool": np.bool_}[dtype]


# --------------------------------------------------------------------- code generation
def generate_source(plan: NodePlan) -> str:
    model = plan.model
    lines = [f"# rehabflow kernel, node '{plan.node}' of graph '{model.name}' (generated: do not edit)",
             f"# format {KERNEL_FORMAT}; numba {_numba_version()}; block sources:"]
    types = {}
    for info in plan.blocks:
        types.setdefault(info.cls, f"T{len(types)}")
    from .registry import library_hash
    lines.append(f"# block library {library_hash()}")
    for cls, alias in types.items():
        lines.append(f"#   {cls.type} {cls.__module__} {cls.source_hash()}")
    lines += ["import numpy as np", "from numba import njit",
              "from pipeline.kernel_support import pool_bytes, pool_view"]
    for cls, alias in types.items():
        lines.append(f"from {cls.__module__} import {cls.__name__} as {alias}")
        for fn in cls.functions():
            lines.append(f"{alias}_{fn} = {alias}.{fn}")
    lines += ["", "", "@njit(cache=True, error_model='numpy', nogil=True, boundscheck=False)",
              "def kernel(M, k0, n):"]
    lines += plan.layout.block_prologue()
    lines += [plan.layout.prologue_line(e) for e in plan.layout.entries.values()]
    ports = plan.inputs + plan.outputs
    # frame counters live in locals (registers) and are stored for the runtime on return
    lines += [f"    c{p.counter} = counters[{p.counter}]" if p.batched else f"    c{p.counter} = 0"
              for p in ports]
    store = [f"counters[{p.counter}] = c{p.counter}" for p in ports]
    lines.append("    for i in range(n):")
    lines.append("        k = k0 + i")
    body = []
    for port in plan.inputs:
        body += _tick(port.ratio, [
            f"for j in range({port.width}):",
            f"    {plan.signal_vars[port.signal]}[j] = {port.frame_var}[c{port.counter}, j]",
            f"c{port.counter} += 1"])
    uses_stop = False
    for phase in ("output", "update"):
        for bi, info in enumerate(plan.blocks):
            fns = info.cls.functions()
            fn = "step" if (phase == "output" and "step" in fns) else phase
            if fn not in fns:
                continue
            args = [_arg(plan, bi, info, name) for name in fns[fn]]
            uses_stop |= "stop" in fns[fn]
            call = f"{types[info.cls]}_{fn}({', '.join(args)})"
            # which block failed is recorded only before functions that can raise at all
            attribution = [f"current[0] = {bi}"] if fn in info.cls.raising_functions() else []
            body += _tick(model.ratio(info.name), attribution + [call])
    for port in plan.outputs:
        copy = [f"for j in range({port.width}):",
                f"    {port.frame_var}[c{port.counter}, j] = {plan.signal_vars[port.signal]}[j]",
                f"c{port.counter} += 1"]
        if port.batched:   # never past the end, even if a caller forgets to drain the batch
            copy = [f"if c{port.counter} < {port.frame_var}.shape[0]:"] + ["    " + line for line in copy]
        body += _tick(port.ratio, copy)
    plan.uses_stop = uses_stop
    if uses_stop:
        body += ["if stop[0] != 0:"] + ["    " + line for line in store] + ["    return i + 1"]
    lines += ["        " + line for line in body]
    index = {info.name: bi for bi, info in enumerate(plan.blocks)}
    for port in plan.ahead:       # the next frame of delays feeding other nodes, from their state
        info = model.blocks[port.signal[0]]
        bi = index[info.name]
        args = [port.frame_var if name == port_arg(port.signal[1], False) else _arg(plan, bi, info, name)
                for name in info.cls.functions()["ahead"]]
        lines.append(f"    {types[info.cls]}_ahead({', '.join(args)})")
    lines += ["    " + line for line in store]
    lines += ["    return n", ""]
    return "\n".join(lines)


def _tick(ratio: int, statements: list[str]) -> list[str]:
    if ratio == 1:
        return statements
    return [f"if k % {ratio} == 0:"] + ["    " + s for s in statements]


def _arg(plan: NodePlan, bi: int, info, name: str) -> str:
    ratio = plan.model.ratio(info.name)
    if name == "k":
        return "k" if ratio == 1 else f"k // {ratio}"
    if name == "stop":
        return "stop"
    grouped = [p for p in info.inputs if p.group == name]
    if grouped:
        items = [plan.signal_vars[plan.model.driver[(info.name, p.name)]] for p in grouped]
        return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"
    grouped_out = [o for o in info.outputs if o.group == name]
    if grouped_out:
        items = [plan.signal_vars[(info.name, o.name)] for o in grouped_out]
        return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"
    for p in info.inputs:
        if port_arg(p.name, True) == name and not p.group:
            return plan.signal_vars[plan.model.driver[(info.name, p.name)]]
    for o in info.outputs:
        if port_arg(o.name, False) == name:
            return plan.signal_vars[(info.name, o.name)]
    var = plan.block_vars[info.name].get(name)
    if var is None:
        raise TypeError(f"block type {info.cls.type}: its functions take '{name}', which is no port, "
                        "no entry of data()/state(), nor k/stop")
    return var


def _numba_version() -> str:
    import numba
    return numba.__version__


# ---------------------------------------------------------------------- the kernel cache
@dataclass
class Kernel:
    function: object
    path: Path
    cached: bool          # loaded from numba's on-disk cache, no compilation
    seconds: float        # time to load or compile


def kernel_signature():
    from numba import types
    return types.int64(types.Array(types.uint8, 1, "C"), types.int64, types.int64)   # (M, k0, n)


def load_kernel(source: str) -> Kernel:
    """Import (and compile, unless numba's cache has it) the kernel for this source."""
    digest = hashlib.sha256(f"{sys.version}\n{source}".encode()).hexdigest()[:20]
    directory = cache_dir() / "kernels"
    directory.mkdir(parents=True, exist_ok=True)
    name = f"rf_kernel_{digest}"
    path = directory / f"{name}.py"
    if not path.exists():
        # write once, atomically: rewriting would change the mtime numba's cache checks
        tmp = directory / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(source, encoding="utf-8")
        os.replace(tmp, path)
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    fn = module.kernel
    start = time.perf_counter()
    if not fn.overloads:
        fn.compile(kernel_signature())
    seconds = time.perf_counter() - start
    cached = sum(fn.stats.cache_hits.values()) > 0 if hasattr(fn, "stats") else False
    return Kernel(fn, path, cached, seconds)
