"""Planning a node: which blocks run in its kernel, which signals enter and leave it, and the
arrays all of them need (laid out by `layout`).
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field

import numpy as np

from ..block import ParamError
from ..errors import Diagnostic, UserError
from ..paths import cache_dir
from ..block.function_cache import library_hash
from ..validation import Model, sends_ahead
from .binding import bind_block, placeholder_shape
from .codegen import generate_source
from .layout import Layout, np_dtype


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
    #: drains the ports, all batched ones at once (those of one rate share the kernel's
    #: counter); otherwise each call starts the frame afresh
    batched: bool = False


@dataclass
class NodePlan:
    """Everything known about one node before its kernel is generated: its compiled blocks in
    sorted order and its I/O blocks, the signals that enter and leave it (`inputs`, `outputs`,
    and those sent a frame `ahead`), where each array lives (`layout`), what each block
    function's arguments bind to (`bindings`, `block_vars`, `signal_vars`), and the kernel's
    source once generated."""

    model: Model
    node: str
    blocks: list
    inputs: list = field(default_factory=list)
    outputs: list = field(default_factory=list)
    layout: Layout = field(default_factory=Layout)
    source: str = ""
    block_vars: dict = field(default_factory=dict)   # block -> {data/state name: var}
    bindings: dict = field(default_factory=dict)     # block -> {argument: Binding}
    signal_vars: dict = field(default_factory=dict)  # signal -> var
    state_vars: list = field(default_factory=list)
    data_vars: list = field(default_factory=list)
    io_blocks: list = field(default_factory=list)   # I/O blocks of the node (Python, outside the kernel)
    uses_stop: bool = False                          # a block of the node can end the run
    ahead: list = field(default_factory=list)       # Ports of signals sent one frame ahead
    max_frame: int = 1

    def block_classes(self) -> list:
        """The block types whose compiled functions the kernel calls."""
        return list(dict.fromkeys(info.cls for info in self.blocks))


def frames_capacity(n: int, ratio: int) -> int:
    return -(-n // ratio)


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
    layout = plan.layout
    errors = []
    for index, info in enumerate(plan.blocks):
        try:
            data, state = block_arrays(info)
        except ParamError as exc:
            errors.append(_param_diagnostic(info, exc))
            continue
        plan.bindings[info.name] = bind_block(info, data, state)
        plan.block_vars[info.name] = {}
        for kind, items in (("data", data), ("state", state)):
            for key, value in items.items():
                var = f"b{index}_{key}"
                layout.add(var, value)
                plan.block_vars[info.name][key] = var
                (plan.state_vars if kind == "state" else plan.data_vars).append(var)
        for arg, binding in plan.bindings[info.name].items():
            if binding.kind == "absent":        # zeros read, or written and never read
                width, dtype = placeholder_shape(binding.port)
                var = f"b{index}_absent_{arg}"
                layout.add(var, np.zeros(width, np_dtype(dtype)), (True,))
                plan.block_vars[info.name][arg] = var
    if errors:
        raise UserError(errors)
    signal_index = 0

    def signal_var(sig):
        nonlocal signal_index
        producer = model.blocks[sig[0]]
        var = f"s{signal_index}"
        signal_index += 1
        layout.add(var, np.zeros(producer.out_widths[sig[1]], dtype=np_dtype(producer.out_dtypes[sig[1]])), (True,))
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
            producer = model.blocks[sig[0]]
            width, dtype = producer.out_widths[sig[1]], producer.out_dtypes[sig[1]]
            ratio = model.ratio(sig[0])
            var = f"{kind}{j}"
            batch = kind == "y" and sig in batched
            span = max(max_frame, batch_samples) if batch else max_frame
            layout.add(var, np.zeros((frames_capacity(span, ratio) + batch, width), np_dtype(dtype)),
                    (False, True))
            port = Port(sig, width, dtype, ratio, var, counter, batch)
            (plan.inputs if kind == "x" else plan.outputs).append(port)
            counter += 1
    for j, sig in enumerate(ahead):
        info = model.blocks[sig[0]]
        ratio = model.ratio(sig[0])
        rows = frames_capacity(max_frame, ratio)
        if not sends_ahead(info, model.base_rate, max_frame):
            raise ValueError(f"{sig[0]} cannot send {rows} samples ahead")
        var = f"a{j}"
        layout.add(var, np.zeros((rows, info.out_widths[sig[1]]), np_dtype(info.out_dtypes[sig[1]])),
                (False, True))
        plan.ahead.append(Port(sig, info.out_widths[sig[1]], info.out_dtypes[sig[1]], ratio, var, -1))
    layout.add("counters", np.zeros(max(counter, 1), np.int64), (True,))
    layout.add("current", np.zeros(1, np.int64), (True,))
    layout.add("stop", np.zeros(1, np.int64), (True,))
    plan.source = generate_source(plan)
    return plan


def block_arrays(info) -> tuple[dict, dict]:
    """A block's data() and state(); from the on-disk cache for blocks that allow it."""
    if not info.cls.cache_data:
        return info.inst.data(info.ctx), info.inst.state(info.ctx)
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
