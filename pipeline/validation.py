"""Validation: a FlatGraph checked against the block registry becomes a `Model`.

Every rule here reports through `Diagnostics` and carries on, so that all errors of a file are
reported at once: parameters (unknown, missing, wrongly typed, out of range), ports (unknown,
unconnected, driven twice), widths and dtypes, rates (integer divisors of the base rate, rates
meeting only through a rate transition), each block's own rules (`check()`: stability,
Nyquist, …), algebraic loops (the cycle is named) and how blocks are split into nodes.

The model also fixes the sorted execution order (Simulink's): a topological order of the
direct-feedthrough dependencies, ties broken by declaration order.
"""
from __future__ import annotations

import heapq
import math
import sys
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from .block import SPECIAL_ARGS, Block, BlockContext, In, Out, ParamError, ParamTypeError, RunContext
from .errors import Diagnostics, Loc, UserError, did_you_mean, one_of
from .changes import ParamChange
from .graph import UNRESOLVED, FlatBlock, FlatGraph, load_graph, parse_value_text
from .registry import load_library

RATE_TOLERANCE = 1e-9


@dataclass
class BlockInfo:
    name: str
    cls: type
    inst: Block
    flat: FlatBlock
    inputs: list
    outputs: list
    in_widths: dict = field(default_factory=dict)
    out_widths: dict = field(default_factory=dict)
    in_dtypes: dict = field(default_factory=dict)
    out_dtypes: dict = field(default_factory=dict)
    rate: float | None = None        # Hz; None = rate-free
    declared_rate: float | None = None
    feedthrough: dict = field(default_factory=dict)
    node: str = "main"

    @property
    def ctx(self) -> BlockContext:
        return self._ctx

    def in_port(self, name) -> In | None:
        return next((p for p in self.inputs if p.name == name), None)

    def out_port(self, name) -> Out | None:
        return next((p for p in self.outputs if p.name == name), None)


@dataclass(frozen=True)
class Connection:
    src: tuple        # (block, output port)
    dst: tuple        # (block, input port)
    loc: Loc


@dataclass
class Model:
    name: str
    file: str
    base_rate: float
    frame: int
    duration: float | None
    blocks: dict                      # name -> BlockInfo, declaration order
    connections: list
    driver: dict                      # (block, in port) -> (block, out port)
    order: list                       # sorted execution order (all blocks)
    nodes: dict                       # node -> [block names] in sorted order
    flat: FlatGraph

    def signal_rate(self, signal: tuple) -> float:
        """The rate of a signal (block, port); rate-free signals run at the base rate."""
        rate = self.blocks[signal[0]].rate
        return self.base_rate if rate is None else rate

    def ratio(self, block: str) -> int:
        """Base-rate samples per tick of a block (1 for rate-free blocks)."""
        rate = self.blocks[block].rate
        return 1 if rate is None else int(round(self.base_rate / rate))

    def signals(self) -> list[tuple]:
        return [(b.name, o.name) for b in self.blocks.values() for o in b.outputs]

    def consumers(self, signal: tuple) -> list[tuple]:
        return [dst for dst, src in self.driver.items() if src == signal]


def load_model(source, *, set_args=None, profile=None, frame=None, variables=None, on_graph=None,
               read: FlatGraph | None = None) -> Model:
    """Read, expand and validate a graph: a Model, or a UserError listing every problem.
    on_graph(flat) is called with the graph as read, before it is checked (and before the block
    library is imported): a run starts there what it will need and takes long to start.
    read: `source` already read without a mistake, with the same set_args and profile (the
    command line reads the file before it imports the engine: transport.zygote.EarlyZygote)."""
    is_type = lambda t: t in load_library()
    if frame is not None and frame < 1:
        raise UserError(f"--frame must be ≥ 1, got {frame}", loc=Loc("--frame"), allowed="an integer ≥ 1")
    errors = Diagnostics()   # the graph file's own mistakes, reported with validation's
    flat = read if read is not None else load_graph(source, set_args=set_args, profile=profile,
                                                    variables=variables, is_type=is_type, errors=errors)
    if on_graph is not None and flat is not None:
        on_graph(flat)
    load_library()
    if frame is not None:
        flat = flat.with_frame(frame)
    model = validate(flat, errors)
    if frame is not None:
        _check_frame_fits(model, frame)
    return model


def _check_frame_fits(model, frame: int) -> None:
    """A --frame whose frames of every signal would take more than FRAME_BYTES_LIMIT is refused."""
    per_sample = bytes_per_sample(model)
    if frame * per_sample > FRAME_BYTES_LIMIT:
        longest = int(FRAME_BYTES_LIMIT // per_sample)
        raise UserError(f"--frame {frame}: a frame of every signal of '{model.name}' would take "
                        f"{frame * per_sample / 2 ** 30:.1f} GB", loc=Loc("--frame"),
                        allowed=f"--frame ≤ {longest} ({FRAME_BYTES_LIMIT >> 30} GB of frames)",
                        hint="a simulation needs no --frame: it chooses its own")


def validate(flat: FlatGraph, errors: Diagnostics | None = None) -> Model:
    """Check a flattened graph; `errors` already found in it are reported with the rest."""
    model, errors = checked_model(flat, errors)
    errors.raise_if_any()
    return model


def check_live(infos, frame: int) -> None:
    """The live-only rules of I/O blocks (BlockInfos): a stimulator's envelope and port, a
    frame short enough for its updates, … — what a live run checks before it opens anything,
    and `rehabflow validate --live`. UserError listing every block that cannot run live."""
    errors = Diagnostics()
    for info in infos:
        if not info.cls.io:
            continue
        saved, info.ctx.run = info.ctx.run, RunContext(live=True, frame=frame)
        try:
            info.inst.live_check(info.ctx)
        except ParamError as exc:
            errors.add(f"block '{info.name}' ({info.cls.type}) cannot run live: {exc.message}",
                       info.flat.loc, block=info.name, allowed=exc.allowed)
        finally:
            info.ctx.run = saved
    errors.raise_if_any()


def checked_model(flat: FlatGraph, errors: Diagnostics | None = None) -> tuple[Model, Diagnostics]:
    """Every check of `validate`, without raising: the Model as far as it could be built (a
    block whose parameters were refused is missing from it) and every error found, sorted.
    What a picture of an invalid graph draws, its errors highlighted."""
    errors = errors if errors is not None else Diagnostics()
    blocks = _instantiate(flat, errors)
    connections, driver, tried = _connect(flat, blocks, errors)
    _check_unconnected(blocks, driver, tried, errors)
    unsure = _undetermined(blocks, driver)
    refused = _widths(blocks, driver, connections, unsure, errors)
    _dtypes(blocks, driver, connections, unsure, errors)
    _rates(flat, blocks, driver, connections, errors)
    _block_checks(flat, blocks, driver, unsure | refused, errors)
    order = _sorted_order(blocks, driver, connections, errors)
    nodes = _nodes(flat, blocks, order, driver, connections, errors)
    _view_ports(flat, blocks, errors)
    errors.sort(flat.files)
    return Model(flat.name, flat.file, flat.rate, flat.frame, flat.duration, blocks, connections,
                 driver, order, nodes, flat), errors


# ----------------------------------------------------------------------- parameters
def _instantiate(flat: FlatGraph, errors: Diagnostics) -> dict:
    types = load_library()
    blocks = {}
    for name, flat_block in flat.blocks.items():
        cls = types.get(flat_block.type)
        if cls is None:
            errors.add(f"unknown block type '{flat_block.type}'", flat_block.type_loc, block=name,
                       allowed="a registered block type (rehabflow blocks) or a graph file (.yaml)",
                       hint=did_you_mean(flat_block.type, types))
            continue
        values, ok = {}, True
        declared = {p.name: p for p in cls.params}
        for key, value in flat_block.params.items():
            if key not in declared:
                keys = list(declared) + ["type", "rate", "doc"]
                errors.add(f"unknown parameter '{key}' for block type {cls.type}",
                           flat_block.key_locs.get(key, value.loc), block=name, allowed=one_of(keys),
                           hint=did_you_mean(key, keys))
                ok = False
        for pname, param in declared.items():
            if pname not in flat_block.params:
                if param.required:
                    errors.add(f"missing parameter '{pname}' for block type {cls.type}", flat_block.loc,
                               block=name, allowed=param.allowed(),
                               hint=f"add {pname}: VALUE to the block" + (f" ({param.doc})" if param.doc else ""))
                    ok = False
                    continue
                raw = param.default
            else:
                raw = flat_block.params[pname].value
            if raw is UNRESOLVED:
                ok = False      # the ${name} is reported already
                continue
            try:
                values[pname] = coerce_param(param, raw)
            except ParamTypeError as exc:
                where = flat_block.params[pname] if pname in flat_block.params else None
                shown = f" (from {where.written})" if where is not None and where.written else ""
                errors.add(f"parameter '{pname}' of {cls.type}: {exc.message}{shown}",
                           where.loc if where else flat_block.loc, block=name, allowed=exc.allowed,
                           notes=_via(where))
                ok = False
        if not ok:
            continue
        declared_in = flat_block.loc.file
        folder = str(Path(declared_in).parent) if declared_in and not declared_in.startswith("<") else None
        params = SimpleNamespace(**values)
        cls = cls.implementation(params)       # a device backend may run as an I/O block
        inst = cls(name, params, folder)
        try:
            ins, outs = inst.ports()
        except ParamError as exc:
            _param_error(errors, flat_block, cls, exc)
            continue
        reserved = [p.name for p in ins + outs if p.name in SPECIAL_ARGS]
        if reserved:   # a mistake in the block's code, not in the graph
            raise TypeError(f"block type {cls.type}: port names {reserved} are reserved for the "
                            f"engine's arguments ({', '.join(SPECIAL_ARGS)})")
        info = BlockInfo(name, cls, inst, flat_block, ins, outs, feedthrough=inst.feedthrough())
        info.declared_rate = _declared_rate(flat, flat_block, cls, errors)
        blocks[name] = info
    return blocks


def coerce_param(param, raw):
    """param.coerce(raw), with an integer too large for numpy reported like any bad value."""
    try:
        return param.coerce(raw)
    except OverflowError:
        raise ParamTypeError(f"{raw!r} does not fit a 64-bit integer", param.allowed()) from None


def _declared_rate(flat, flat_block, cls, errors):
    if flat_block.rate is None:
        if cls.transitions_rate:
            errors.add(f"{cls.type} needs rate: (the rate of its output, Hz)", flat_block.loc, block=flat_block.name,
                       allowed=f"an integer divisor of the base rate {flat.rate:g} Hz")
        return None
    rate = flat_block.rate.value
    if rate is UNRESOLVED:
        return None
    allowed = f"a rate that divides the base rate {flat.rate:g} Hz (e.g. {_divisors(flat.rate)})"
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
        errors.add(f"rate must be a positive number of Hz, got {rate!r}", flat_block.rate.loc, block=flat_block.name,
                   allowed=allowed, notes=_via(flat_block.rate))
        return None
    ratio = flat.rate / rate
    if rate > flat.rate or abs(ratio - round(ratio)) > RATE_TOLERANCE * ratio:
        errors.add(f"rate {rate:g} Hz is not an integer divisor of the base rate {flat.rate:g} Hz",
                   flat_block.rate.loc, block=flat_block.name, allowed=allowed, notes=_via(flat_block.rate),
                   hint="rates are Simulink sample times: base rate / rate must be a whole number")
        return None
    return float(rate)


def _divisors(rate: float) -> str:
    r = int(rate) if float(rate).is_integer() else None
    if r is None:
        return f"{rate:g}"
    divs = [d for d in (1, 2, 4, 5, 10, 20, 50, 100) if r % d == 0]
    return ", ".join(f"{r // d:g}" for d in divs[:5])


def _param_error(errors, flat_block: FlatBlock, cls, exc: ParamError):
    value = flat_block.params.get(exc.param) if exc.param else None
    subject = f"parameter '{exc.param}' of {cls.type}" if exc.param else f"{cls.type}"
    errors.add(f"{subject}: {exc.message}", value.loc if value else flat_block.loc, block=flat_block.name,
               allowed=exc.allowed, notes=_via(value))


def _via(value) -> list[str]:
    """A note on where a value given through ${name} is used (its loc is where it is written)."""
    if value is None or value.used_at is None:
        return []
    return [f"used as {value.written} at {value.used_at}"]


# -------------------------------------------------------------------------- wiring
def _connect(flat: FlatGraph, blocks: dict, errors: Diagnostics):
    """The connections, the driver of each input, and `tried`: the inputs (block, port; port
    None = any of the block's) that a wire was meant for whose other end is already reported."""
    driver: dict = {}
    where: dict = {}
    connections = []
    tried = set()
    for wire in flat.wires:
        src_b, dst_b = blocks.get(wire.src.block), blocks.get(wire.dst.block)
        if src_b is None or dst_b is None:
            if dst_b is not None:   # its source block is already reported
                tried.add(_input_key(dst_b, wire.dst.port))
            continue
        src_port = _source_port(src_b, wire.src, errors)
        dst_port = _dest_port(dst_b, wire.dst, errors)
        if src_port is None or dst_port is None:
            tried.add((dst_b.name, dst_port))
            continue
        key = (dst_b.name, dst_port)
        if key in driver:
            errors.add(f"input '{dst_b.name}.{dst_port}' is driven twice: by "
                       f"'{'.'.join(driver[key])}' and by '{src_b.name}.{src_port}'",
                       wire.dst.loc, block=dst_b.name, port=dst_port,
                       notes=[f"first connection at {where[key]}"],
                       hint="an input has exactly one driver; use a sum or a switch to combine signals")
            continue
        driver[key] = (src_b.name, src_port)
        where[key] = wire.dst.loc
        connections.append(Connection((src_b.name, src_port), key, wire.dst.loc))
    for end in flat.dangling:
        if end.block in blocks:
            tried.add(_input_key(blocks[end.block], end.port))
    return connections, driver, tried


def _input_key(info: BlockInfo, port: str | None) -> tuple:
    """(block, port) if port names one of its inputs, else (block, None): any input."""
    return (info.name, port if info.in_port(port) is not None else None)


def _source_port(info: BlockInfo, ep, errors) -> str | None:
    return _port_of(info, ep, errors, sending=True)


def _dest_port(info: BlockInfo, ep, errors) -> str | None:
    return _port_of(info, ep, errors, sending=False)


def _port_of(info: BlockInfo, ep, errors, sending: bool) -> str | None:
    """The port a wire end names: an output where the wire starts (sending), an input where it
    ends. Unnamed, it is the block's only one; in the middle of a chain ("a -> b.p -> c") the
    name may be of the other side, and then this side is the only one."""
    outs = [o.name for o in info.outputs]
    ins = [i.name for i in info.inputs]
    mine, other = (outs, ins) if sending else (ins, outs)
    kind, other_kind = ("output", "input") if sending else ("input", "output")
    port = ep.port
    if port is not None and ep.middle and port in other and port not in mine:
        port = None
    if port is None:
        if len(mine) == 1:
            return mine[0]
        if not mine:
            errors.add(f"block '{info.name}' ({info.cls.type}) has no {kind}s", ep.loc, block=info.name)
        else:
            errors.add(f"block '{info.name}' has several {kind}s; name one", ep.loc, block=info.name,
                       allowed=one_of(f"{info.name}.{p}" for p in mine))
        return None
    if port in mine:
        return port
    if port in other:
        where = "starts at an output" if sending else "ends at an input"
        errors.add(f"'{info.name}.{port}' is an {other_kind}; a wire {where}", ep.loc,
                   block=info.name, port=port, allowed=one_of(mine))
        return None
    errors.add(f"block '{info.name}' ({info.cls.type}) has no port '{port}'", ep.loc, block=info.name,
               port=port, allowed=one_of(mine) + f" ({kind}s); " + one_of(other) + f" ({other_kind}s)",
               hint=did_you_mean(port, mine + other))
    return None


def _check_unconnected(blocks, driver, tried, errors):
    for info in blocks.values():
        for port in info.inputs:
            if (info.name, port.name) in tried or (info.name, None) in tried:
                continue    # a wire was meant for it; its mistake is reported
            if (info.name, port.name) not in driver:
                errors.add(f"input '{info.name}.{port.name}' is not connected", info.flat.loc,
                           block=info.name, port=port.name,
                           hint=f"wire a signal to it: 'SOURCE -> {info.name}.{port.name}'")


def _undetermined(blocks, driver) -> set:
    """Blocks with an unconnected input (reported), and every block downstream of one: their
    widths, dtypes and rates are guesses, so mismatches at inputs they drive are not reported
    (they would only follow from the missing wire)."""
    unsure = {b.name for b in blocks.values() if any((b.name, p.name) not in driver for p in b.inputs)}
    while True:
        more = {dst for (dst, _), (src, _) in driver.items() if src in unsure and dst not in unsure}
        if not more:
            return unsure
        unsure |= more


def _known_input(driver, unsure, block: str, port: str) -> bool:
    src = driver.get((block, port))
    return src is not None and src[0] not in unsure


# ------------------------------------------------------------------- widths, dtypes
def _widths(blocks, driver, connections, unsure, errors) -> set:
    """Every signal's width, propagated from the blocks' rules; returns the blocks whose
    output_widths() refused their parameters (reported once, and left out of check())."""
    refused = set()

    def rule(info, in_widths):
        if info.name in refused:
            return {}
        try:
            return {port: int(w) for port, w in info.inst.output_widths(in_widths).items() if w is not None}
        except ParamError as exc:          # one problem, one message: not once per pass
            _param_error(errors, info.flat, info.cls, exc)
            refused.add(info.name)
            return {}
    _propagate(blocks, driver, "widths", rule)
    for info in blocks.values():
        for port, w in info.out_widths.items():
            if w is None:
                info.out_widths[port] = 1   # a loop with nothing to fix its width: scalar
        info.in_widths = {p.name: _driver_attr(blocks, driver, info, p.name, "out_widths")
                          for p in info.inputs}
    loc_of = {c.dst: c.loc for c in connections}
    for info in blocks.values():
        if any(w is None for w in info.in_widths.values()):
            continue
        for port, message, allowed in info.inst.check_widths(info.in_widths):
            if not _known_input(driver, unsure, info.name, port):
                continue
            src = driver.get((info.name, port))
            errors.add(f"width mismatch at '{info.name}.{port}': {message}"
                       + (f" (driven by '{'.'.join(src)}')" if src else ""),
                       loc_of.get((info.name, port), info.flat.loc), block=info.name, port=port,
                       allowed=allowed)
    return refused


def _dtypes(blocks, driver, connections, unsure, errors):
    # every output starts unknown: a block's output_dtypes() decides (from_workspace's dtype:
    # parameter, a "same" port's input); what is still unknown after that takes its declaration
    def rule(info, in_dtypes):
        known = {k: v for k, v in in_dtypes.items() if v is not None}
        return info.inst.output_dtypes(known) if known or not info.inputs else {}
    _propagate(blocks, driver, "dtypes", rule)
    loc_of = {c.dst: c.loc for c in connections}
    for info in blocks.values():
        for o in info.outputs:
            if info.out_dtypes[o.name] is None:
                info.out_dtypes[o.name] = o.dtype if o.dtype != "same" else "float64"
        info.in_dtypes = {p.name: _driver_attr(blocks, driver, info, p.name, "out_dtypes") or "float64"
                          for p in info.inputs}
        groups: dict = {}
        for p in info.inputs:
            d = info.in_dtypes[p.name]
            if not _known_input(driver, unsure, info.name, p.name):
                continue
            if p.dtype != "any" and d != p.dtype:
                src = driver.get((info.name, p.name))
                errors.add(f"dtype mismatch at '{info.name}.{p.name}': it takes {p.dtype}, "
                           f"but '{'.'.join(src) if src else '?'}' gives {d}",
                           loc_of.get((info.name, p.name), info.flat.loc), block=info.name, port=p.name,
                           allowed=p.dtype, hint=f"convert it with a data_type_conversion block (dtype: {p.dtype})")
            if p.group:
                groups.setdefault(p.group, []).append((p.name, d))
        for group, members in groups.items():
            kinds = {d for _, d in members}
            if len(kinds) > 1:
                listing = ", ".join(f"{n}: {d}" for n, d in members)
                errors.add(f"dtype mismatch at '{info.name}': its numbered inputs must share one dtype "
                           f"({listing})", info.flat.loc, block=info.name, port=members[-1][0],
                           allowed="one dtype for all of " + ", ".join(n for n, _ in members),
                           hint="convert them with data_type_conversion blocks")


def _propagate(blocks, driver, what: str, rule) -> None:
    """Carry a per-port property (widths or dtypes) through the wiring to a fixed point: every
    output starts unknown (None); each pass gives every block its inputs' current values and
    takes what `rule(info, inputs)` says of its outputs, until a pass changes nothing."""
    outputs, inputs = f"out_{what}", f"in_{what}"
    for info in blocks.values():
        setattr(info, outputs, {o.name: None for o in info.outputs})
    for _ in range(len(blocks) + 2):
        changed = False
        for info in blocks.values():
            given = {p.name: _driver_attr(blocks, driver, info, p.name, outputs) for p in info.inputs}
            known = getattr(info, outputs)
            for port, value in rule(info, given).items():
                if value is not None and port in known and known[port] != value:
                    known[port] = value
                    changed = True
            setattr(info, inputs, given)
        if not changed:
            break


def _driver_attr(blocks, driver, info, port, attr):
    src = driver.get((info.name, port))
    if src is None or src[0] not in blocks:
        return None
    return getattr(blocks[src[0]], attr).get(src[1])


# ---------------------------------------------------------------------------- rates
def _rates(flat, blocks, driver, connections, errors):
    unknown = object()
    rate = {name: unknown for name in blocks}
    for info in blocks.values():
        if info.declared_rate is not None:
            rate[info.name] = info.declared_rate
        elif info.cls.rate_free:
            rate[info.name] = None
        elif not info.inputs:
            rate[info.name] = flat.rate
    for _ in range(len(blocks) + 2):
        changed = False
        for info in blocks.values():
            if rate[info.name] is not unknown:
                continue
            # an unconnected input (reported) has no rate to give: it stays unknown
            inherited = [rate[driver[(info.name, p.name)][0]] if (info.name, p.name) in driver
                         else unknown for p in info.inputs if p.rate == "block"]
            concrete = [r for r in inherited if r is not unknown and r is not None]
            if concrete:
                rate[info.name] = max(concrete)   # a mismatch is reported below, per wire
            elif not inherited:
                rate[info.name] = flat.rate       # only rate-sampling inputs: the base rate
            elif all(r is None for r in inherited):
                rate[info.name] = None            # fed only by rate-free signals
            else:
                continue
            changed = True
        if not changed:
            break
    for name, r in rate.items():
        blocks[name].rate = flat.rate if r is unknown else r
    # still unknown: fed (on the way) by an unconnected input, or a loop with no rate at all;
    # they run at the base rate, but a mismatch from that guess is no error of its own
    guessed = {name for name, r in rate.items() if r is unknown}
    for c in connections:
        src, dst = blocks[c.src[0]], blocks[c.dst[0]]
        port = dst.in_port(c.dst[1])
        if src.rate is None or src.name in guessed:
            continue
        dst_rate = dst.rate if dst.rate is not None else flat.rate
        if port.rate == "any":
            fast, slow = max(src.rate, dst_rate), min(src.rate, dst_rate)
            ratio = fast / slow
            if abs(ratio - round(ratio)) > RATE_TOLERANCE * ratio:
                errors.add(f"rates {src.rate:g} Hz and {dst_rate:g} Hz at '{dst.name}.{port.name}' "
                           "are not integer multiples of each other", c.loc, block=dst.name,
                           port=port.name, allowed="rates whose ratio is a whole number")
            continue
        if dst.rate is None or abs(src.rate - dst.rate) > RATE_TOLERANCE * src.rate:
            errors.add(f"rates meet without a rate transition: '{c.src[0]}.{c.src[1]}' runs at "
                       f"{src.rate:g} Hz but '{dst.name}' runs at {dst_rate:g} Hz",
                       c.loc, block=dst.name, port=port.name,
                       allowed=f"a signal at {dst_rate:g} Hz",
                       hint=f"insert a rate_transition block (rate: {dst_rate:g}) on this wire")


# ---------------------------------------------------------------- the blocks' rules
def _block_checks(flat, blocks, driver, unsure, errors):
    for info in blocks.values():
        info._ctx = BlockContext(
            name=info.name, rate=info.rate, base_rate=flat.rate,
            in_widths=dict(info.in_widths), out_widths=dict(info.out_widths),
            in_dtypes=dict(info.in_dtypes), out_dtypes=dict(info.out_dtypes),
            in_rates={p.name: _input_rate(flat, blocks, driver, info, p.name) for p in info.inputs})
        if info.name in unsure:
            continue   # its inputs are not all known (a wire is missing): check() sees a whole graph
        try:
            info.inst.check(info._ctx)
        except ParamError as exc:
            _param_error(errors, info.flat, info.cls, exc)


def _input_rate(flat, blocks, driver, info, port):
    src = driver.get((info.name, port))
    if src is None or src[0] not in blocks:
        return None
    rate = blocks[src[0]].rate
    return flat.rate if rate is None else rate


# --------------------------------------------------------------------- sorted order
def _feedthrough_edges(blocks, driver):
    edges = {name: set() for name in blocks}
    for (dst, port), (src, _) in driver.items():
        if dst in blocks and src in blocks and blocks[dst].feedthrough.get(port):
            edges[src].add(dst)
    return edges


def algebraic_loops(blocks: dict, driver: dict) -> list[list[str]]:
    """Each loop of direct-feedthrough wires, as the blocks around it (none in a valid graph)."""
    return _cycles(_feedthrough_edges(blocks, driver), list(blocks))


def _sorted_order(blocks, driver, connections, errors) -> list:
    edges = _feedthrough_edges(blocks, driver)
    cycles = algebraic_loops(blocks, driver)
    for cycle in cycles:
        names = " → ".join(cycle + [cycle[0]])
        first = blocks[cycle[0]]
        steps = list(zip(cycle, cycle[1:] + cycle[:1]))
        notes = [f"'{'.'.join(c.src)}' → '{'.'.join(c.dst)}' (direct feedthrough) at {c.loc}"
                 for a, b in steps for c in connections
                 if c.src[0] == a and c.dst[0] == b and blocks[b].feedthrough.get(c.dst[1])]
        errors.add(f"algebraic loop: {names}", first.flat.loc, block=cycle[0], notes=notes,
                   hint="every feedback loop needs a block without direct feedthrough "
                        "(unit_delay, discrete_integrator, a plant model); insert a unit_delay")
    if cycles:
        return list(blocks)
    index = {name: i for i, name in enumerate(blocks)}
    indegree = {name: 0 for name in blocks}
    for src, dsts in edges.items():
        for d in dsts:
            indegree[d] += 1
    ready = [(index[n], n) for n, deg in indegree.items() if deg == 0]
    heapq.heapify(ready)
    order = []
    while ready:
        _, n = heapq.heappop(ready)
        order.append(n)
        for d in edges[n]:
            indegree[d] -= 1
            if indegree[d] == 0:
                heapq.heappush(ready, (index[d], d))
    return order


def _cycles(edges: dict, names: list) -> list[list[str]]:
    """The strongly connected components with a cycle (Tarjan), each as one cycle path."""
    index, low, on_stack, stack, result = {}, {}, set(), [], []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v], key=names.index):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in edges[v]:
                result.append(_cycle_path(edges, set(component), names))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(names) + 100))
    try:
        for v in names:
            if v not in index:
                strong(v)
    finally:
        sys.setrecursionlimit(limit)
    return result


def _cycle_path(edges, component: set, names: list) -> list[str]:
    """A shortest cycle through the component's first block (breadth-first back to it)."""
    start = min(component, key=names.index)
    prev = {start: None}
    queue = deque([start])
    while queue:
        v = queue.popleft()
        for w in sorted(edges[v], key=names.index):
            if w == start:
                node, back = v, []
                while node is not None:
                    back.append(node)
                    node = prev[node]
                return list(reversed(back))
            if w in component and w not in prev:
                prev[w] = v
                queue.append(w)
    return [start]


# ---------------------------------------------------------------------------- nodes
def _nodes(flat, blocks, order, driver, connections, errors) -> dict:
    if flat.nodes is None:
        for info in blocks.values():
            info.node = "main"
        return {"main": list(order)}
    for node, members in flat.nodes.items():
        for b in members:
            if b in blocks:
                blocks[b].node = node
    nodes = {node: [b for b in order if b in members] for node, members in flat.nodes.items()}
    # nodes run in an order of their own: a wire between nodes goes from an earlier node to a
    # later one, unless it comes from a delay of at least a frame, which sends each frame before
    # it is computed (pipeline.compiler.ahead_signals): that is how feedback crosses nodes
    deps = {node: set() for node in nodes}
    crossing = {}
    for c in connections:
        a, b = blocks[c.src[0]].node, blocks[c.dst[0]].node
        if a != b and a in deps and b in deps:    # (a block in no node is reported already)
            crossing.setdefault((a, b), []).append(c)
            if not sends_ahead(blocks[c.src[0]], flat.rate, flat.frame):
                deps[a].add(b)
    names = list(nodes)
    for cycle in _cycles(deps, names):
        path = " → ".join(cycle + [cycle[0]])
        wires = [c for pair in zip(cycle, cycle[1:] + cycle[:1]) for c in crossing[pair]
                 if not sends_ahead(blocks[c.src[0]], flat.rate, flat.frame)]
        back = wires[-1]                          # the wire that closes the loop
        short = [blocks[c.src[0]] for c in wires if "ahead" in blocks[c.src[0]].cls.functions()]
        notes = [f"'{'.'.join(c.src)}' ({blocks[c.src[0]].node}) → '{'.'.join(c.dst)}' "
                 f"({blocks[c.dst[0]].node}) at {c.loc}" for c in wires]
        notes += [f"the delay '{d.name}' knows {d.inst.lookahead()} samples ahead; a frame is "
                  f"{frame_rows(flat.rate, flat.frame, d.rate)} of its samples" for d in short]
        errors.add(f"feedback between nodes {path} without a frame of delay: wire "
                   f"'{'.'.join(back.src)}' → '{'.'.join(back.dst)}' closes the loop", back.loc,
                   block=back.dst[0], port=back.dst[1], notes=notes,
                   hint="keep a feedback loop inside one node, or carry it across nodes through a "
                        f"delay block of length ≥ frame = {flat.frame} samples on one of these "
                        "wires (a shorter delay needs a shorter --frame)")
    return nodes


def frame_rows(base_rate: float, frame: int, rate: float | None) -> int:
    """A frame's samples at a block's own rate (rate None: rate-free, the base rate)."""
    ratio = 1 if rate is None else int(round(base_rate / rate))
    return -(-frame // ratio)


def sends_ahead(info: BlockInfo, base_rate: float, frame: int) -> bool:
    """The one rule for signals sent a frame ahead: a block that knows at least a frame of its
    future output from its state alone (a delay of N ≥ frame samples, `lookahead()` with an
    `ahead` function) can send its next frame before it is computed. That is what lets a
    feedback loop cross nodes (validation accepts the loop; the compiler writes the next frame;
    the runtime and the transport deliver it first)."""
    if "ahead" not in info.cls.functions():
        return False
    return info.inst.lookahead() >= frame_rows(base_rate, frame, info.rate)


def ahead_signals(model: Model, frame: int) -> set:
    """The signals between nodes sent one frame ahead (`sends_ahead`) with this frame."""
    out = set()
    for (dst, _), src in model.driver.items():
        producer = model.blocks[src[0]]
        if producer.node != model.blocks[dst].node and sends_ahead(producer, model.base_rate, frame):
            out.add(src)
    return out


#: a run that is not live, given no --frame, runs in frames of about this much sample clock: the
#: costs paid per frame (the frame loop, listeners, the hops between nodes) vanish beside the
#: kernels', and no result depends on the frame. Ten seconds, not one: a hop between two node
#: processes costs about 0.2 ms of CPU per frame (zenoh, encoding, credit), and the 3-node chain
#: of tests/transport split over processes ran at 23% of one process in 1 s frames, 48% in 10 s
SIMULATION_FRAME_SECONDS = 10.0
#: ... and at most this much memory in the frames of all signals (a tap keeps a frame of each)
SIMULATION_FRAME_BYTES = 64 << 20
#: a --frame whose frames of all signals would take more is refused
FRAME_BYTES_LIMIT = 1 << 30


def bytes_per_sample(model: Model) -> float:
    """The bytes one base-rate sample of every signal takes: a frame of all of them is this × frame."""
    return sum(info.out_widths[o.name] * np.dtype(info.out_dtypes[o.name]).itemsize / model.ratio(info.name)
               for info in model.blocks.values() for o in info.outputs)


def simulation_frame(model: Model, samples: int) -> int:
    """The frame a run that is not live uses unless told: the graph's frame times the largest
    whole number that keeps it within SIMULATION_FRAME_SECONDS and the run's length, the frames
    of every signal within SIMULATION_FRAME_BYTES, every delay that sends its frame ahead to
    another node (how feedback crosses nodes) still a frame ahead (`sends_ahead`), and every
    block's `longest_frame`."""
    limit = min(SIMULATION_FRAME_SECONDS * model.base_rate, samples)
    per_sample = bytes_per_sample(model)
    if per_sample:
        limit = min(limit, SIMULATION_FRAME_BYTES / per_sample)
    for src in ahead_signals(model, model.frame):
        limit = min(limit, model.blocks[src[0]].inst.lookahead() * model.ratio(src[0]))
    for info in model.blocks.values():
        longest = info.inst.longest_frame(model.base_rate / model.ratio(info.name))
        if longest is not None:
            limit = min(limit, longest * model.ratio(info.name))
    return model.frame * max(1, int(limit // model.frame))


# ---------------------------------------------------------------------------- views
def _view_ports(flat: FlatGraph, blocks: dict, errors: Diagnostics) -> None:
    """Each signal of a `views:` entry is an output of its block (its only one, if the view
    names the block alone). Blocks already reported are skipped."""
    for view in flat.views:
        for signal in view.signals:
            info = blocks.get(signal.block)
            if info is None:
                continue
            outs = [o.name for o in info.outputs]
            if signal.port is None and len(outs) != 1:
                errors.add(f"view '{view.name}' shows block '{signal.block}', which has "
                           f"{len(outs) or 'no'} outputs; name one", signal.loc, block=signal.block,
                           allowed=one_of(f"{signal.block}.{o}" for o in outs))
            elif signal.port is not None and signal.port not in outs:
                errors.add(f"view '{view.name}' shows '{signal.text}', but block '{signal.block}' "
                           f"({info.cls.type}) has no output '{signal.port}'", signal.loc,
                           block=signal.block, port=signal.port, allowed=one_of(outs),
                           hint=did_you_mean(signal.port, outs))


# ------------------------------------------------------------------- the resolved graph
def resolved_graph(model: Model) -> dict:
    """The graph after expansion: every block with its type, rate and parameter values (what a
    recording stores as resolved.yaml, and what a session's hash covers)."""
    blocks = {}
    for name, info in model.blocks.items():
        params = {p.name: plain_value(getattr(info.inst.p, p.name)) for p in info.cls.params}
        blocks[name] = {"type": info.cls.type, "rate": info.rate, "node": info.node, "params": params}
    wires = [f"{c.src[0]}.{c.src[1]} -> {c.dst[0]}.{c.dst[1]}" for c in model.connections]
    return {"graph": model.name, "rate": model.base_rate, "frame": model.frame,
            "duration": model.duration, "blocks": blocks, "wires": wires,
            "nodes": {n: list(b) for n, b in model.nodes.items()}, "order": list(model.order)}


def plain_value(value):
    """A parameter value as JSON/YAML can hold it (arrays as lists, inf and NaN as text)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


# ---------------------------------------------------------------- parameter changes
def parse_change(text: str, model: Model) -> ParamChange:
    """--change T:BLOCK.PARAM=VALUE -> a ParamChange at the base-rate sample of time T."""
    head, sep, value_text = text.partition("=")
    when, colon, target = head.partition(":")
    block, dot, param = target.rpartition(".")
    try:
        seconds = float(when)
    except ValueError:
        seconds = -1.0
    if not (sep and colon and dot) or seconds < 0:
        raise UserError(f"--change {text!r}: expected T:BLOCK.PARAM=VALUE (T in seconds ≥ 0)",
                        loc=Loc("--change"), allowed="e.g. --change 5:law.k1=20")
    if block not in model.blocks:
        raise UserError(f"--change {text!r}: no block named '{block}'", loc=Loc("--change"),
                        allowed=one_of(model.blocks), hint=did_you_mean(block, model.blocks))
    value = parse_value_text(value_text, f"--change {text}")
    return ParamChange(int(round(seconds * model.base_rate)), block, param, value)
