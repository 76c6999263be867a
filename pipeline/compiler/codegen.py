"""The kernel's source code: a prologue that carves named views out of the pools, then a
loop over the frame's samples that, at each sample k, copies inputs arriving at their ticks,
runs every block's output function in sorted order (slower blocks on their ticks: Simulink
single-tasking multirate), then every update function, then copies outgoing signals into their
frames.
"""
from __future__ import annotations

from itertools import groupby
from typing import TYPE_CHECKING

import numba

from ..block import port_arg
from ..block.function_cache import library_hash

if TYPE_CHECKING:
    from .plan import NodePlan

KERNEL_FORMAT = 7   # bump when the generated code's conventions change


def generate_source(plan: NodePlan) -> str:
    model = plan.model
    lines = [f"# rehabflow kernel, node '{plan.node}' of graph '{model.name}' (generated: do not edit)",
             f"# format {KERNEL_FORMAT}; numba {_numba_version()}; block sources:"]
    types = {}
    for info in plan.blocks:
        types.setdefault(info.cls, f"T{len(types)}")
    lines.append(f"# block library {library_hash()}")
    for cls, alias in types.items():
        lines.append(f"#   {cls.type} {cls.__module__} {cls.source_hash()}")
    lines += ["import numpy as np", "from numba import njit",
              "from pipeline.compiler.kernel_support import pool_bytes, pool_entry, read_row, write_rows"]
    for cls, alias in types.items():
        lines.append(f"from {cls.__module__} import {cls.__name__} as {alias}")
        for fn in cls.functions():
            lines.append(f"{alias}_{fn} = {alias}.compiled_function({fn!r}).dispatcher")
    lines += ["", "", "@njit(cache=True, error_model='numpy', nogil=True, boundscheck=False)",
              "def kernel(M, k0, n):"]
    lines += plan.layout.block_prologue()
    lines += [plan.layout.prologue_line(e) for e in plan.layout.entries.values()]
    ports = plan.inputs + plan.outputs
    batches = _batches(plan.outputs)
    # frame counters live in locals (registers) and are stored for the runtime on return; the
    # batched ports of one rate share one, their first's
    shared = {p.counter: batch[0].counter for batch in batches.values() for p in batch}
    local = {p.counter: shared.get(p.counter, p.counter) for p in ports}     # port's counter -> its local
    lines += [f"    c{p.counter} = counters[{p.counter}]" if p.batched else f"    c{p.counter} = 0"
              for p in ports if local[p.counter] == p.counter]
    store = [f"counters[{p.counter}] = c{local[p.counter]}" for p in ports]
    lines.append("    for i in range(n):")
    lines.append("        k = k0 + i")
    pieces = []                                # (ratio, statements), in the loop's order
    for port in plan.inputs:
        pieces.append((port.ratio, [f"read_row({plan.signal_vars[port.signal]}, {port.frame_var}, c{port.counter})",
                                    f"c{port.counter} += 1"]))
    uses_stop = False
    for position, info, fn, arguments in loop_calls(plan):
        uses_stop |= "stop" in info.cls.functions()[fn]
        call = f"{types[info.cls]}_{fn}({', '.join(map(_expression, arguments))})"
        # which block failed is recorded only before functions that can raise at all
        attribution = [f"current[0] = {position}"] if fn in info.cls.raising_functions() else []
        pieces.append((model.ratio(info.name), attribution + [call]))

    def rows_out(ports, counter: str) -> str:       # their samples into row `counter` of their frames
        frames = _expression(tuple(port.frame_var for port in ports))
        signals = _expression(tuple(plan.signal_vars[port.signal] for port in ports))
        return f"write_rows({frames}, {counter}, {signals})"

    for port in plan.outputs:
        if not port.batched:
            pieces.append((port.ratio, [rows_out([port], f"c{port.counter}"), f"c{port.counter} += 1"]))
    for ratio, batch in batches.items():
        c = f"c{batch[0].counter}"
        # never past the end, even if a caller forgets to drain the batches
        pieces.append((ratio, [f"if {c} < {batch[0].frame_var}.shape[0]:",
                               f"    {rows_out(batch, c)}", f"    {c} += 1"]))
    plan.uses_stop = uses_stop
    body = _ticks(pieces)
    if uses_stop:
        body += ["if stop[0] != 0:"] + ["    " + line for line in store] + ["    return i + 1"]
    lines += ["        " + line for line in body]
    for info, arguments in ahead_calls(plan):   # the next frame of delays feeding other nodes
        lines.append(f"    {types[info.cls]}_ahead({', '.join(map(_expression, arguments))})")
    lines += ["    " + line for line in store]
    lines += ["    return n", ""]
    return "\n".join(lines)


def _batches(outputs) -> dict[int, list]:
    """{ratio: the batched output ports of that rate}. They fill in step, as many rows each as
    the rate's ticks since the runtime last drained them, and it drains them all at once
    (runtime.session: _Delivery.deliver): so one counter and one capacity test serve them all.
    A counter and a test for each gave a kernel with every signal tapped hundreds of blocks and
    of variables assigned twice, and numba's SSA and liveness passes take time for each pair."""
    batches: dict[int, list] = {}
    for port in outputs:
        if port.batched:
            batches.setdefault(port.ratio, []).append(port)
    return batches


def _ticks(pieces: list[tuple]) -> list[str]:
    """The loop body: each slower rate's tick (k % ratio == 0) and sample index (k // ratio)
    computed once per sample, and consecutive statements of one rate under one `if`. A test
    and a branch per call made the main job's kernel thousands of blocks, and numba's passes
    over them (liveness, SSA) and LLVM's grow faster than the blocks do."""
    ratios = sorted({ratio for ratio, _ in pieces} - {1})
    lines = [f"tick{r} = k % {r} == 0" for r in ratios] + [f"k{r} = k // {r}" for r in ratios]
    for ratio, group in groupby(pieces, key=lambda piece: piece[0]):
        statements = [line for _, piece in group for line in piece]
        lines += statements if ratio == 1 else [f"if tick{ratio}:"] + ["    " + s for s in statements]
    return lines


def loop_calls(plan: NodePlan) -> list[tuple]:
    """The block function calls of the kernel's loop, in order: (the block's position, its
    info, the function's name, its arguments). Every output (or step) function in sorted order,
    then every update function. Each argument is the kernel variable it binds to, a tuple of
    them (a port group), or the engine's k (an expression) or stop."""
    calls = []
    for phase in ("output", "update"):
        for position, info in enumerate(plan.blocks):
            fns = info.cls.functions()
            fn = "step" if (phase == "output" and "step" in fns) else phase
            if fn in fns:
                calls.append((position, info, fn, call_arguments(plan, info, fn)))
    return calls


def ahead_calls(plan: NodePlan) -> list[tuple]:
    """After the loop: each delay that feeds another node writes the next frame from its state
    (its info, its `ahead` function's arguments)."""
    calls = []
    for port in plan.ahead:
        info = plan.model.blocks[port.signal[0]]
        calls.append((info, call_arguments(plan, info, "ahead", port)))
    return calls


def call_arguments(plan: NodePlan, info, fn: str, ahead_port=None) -> list:
    """What each argument of a block function binds to in the kernel (pipeline.compiler.binding);
    an `ahead` call writes its output into the frame sent ahead."""
    args = []
    for name in info.cls.functions()[fn]:
        if ahead_port is not None and name == port_arg(ahead_port.signal[1], False):
            args.append(ahead_port.frame_var)
        else:
            args.append(_bound(plan, info, name))
    return args


def _bound(plan: NodePlan, info, name: str):
    binding = plan.bindings[info.name][name]
    if binding.kind == "special":
        ratio = plan.model.ratio(info.name)
        if name == "k":
            return "k" if ratio == 1 else f"k{ratio}"     # computed once per sample (_ticks)
        return "stop"
    if binding.kind in ("inputs", "input"):
        items = [plan.signal_vars[plan.model.driver[(info.name, port)]] for port in binding.names]
    elif binding.kind in ("outputs", "output"):
        items = [plan.signal_vars[(info.name, port)] for port in binding.names]
    else:                                   # data, state, or an absent optional port's buffer
        return plan.block_vars[info.name][name]
    return items[0] if binding.kind in ("input", "output") else tuple(items)


def _expression(argument) -> str:
    if isinstance(argument, tuple):
        return "(" + ", ".join(argument) + ("," if len(argument) == 1 else "") + ")"
    return argument


def _numba_version() -> str:
    return numba.__version__
