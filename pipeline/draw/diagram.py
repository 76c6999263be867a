"""What a picture of a graph shows, from the graph file alone: each level of the graph (the top
graph, and each subsystem drawn expanded) as boxes with their ports and the wires between them.

A box is a block, or a subsystem instance drawn collapsed (one box with the subsystem's own
ports) or expanded (a box holding its level). Each box knows its rate (colour), its node
(process), and whether an error concerns it; a wire knows whether it crosses nodes (a zenoh hop)
or closes an algebraic loop. The graph is read and validated without raising, so that an
invalid graph is drawn as far as it can be, its errors highlighted (`errors`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import Diagnostics, UserError
from ..graph import load_graph
from ..validation import algebraic_loops, checked_model


@dataclass
class Box:
    """A block, or a subsystem instance, at one level."""

    name: str                 # its full name ("emg.comb"; an instance: "emg")
    label: str                # its name at its level ("comb")
    kind: str                 # the block type, or the subsystem's file
    inputs: list
    outputs: list
    rate: float | None = None     # Hz (None: rate-free, or several rates inside)
    node: str = "main"
    error: bool = False
    loop: bool = False        # part of an algebraic loop
    level: "Level | None" = None  # an expanded subsystem's contents


@dataclass
class Wire:
    """A wire at one level, between two boxes' ports (or the level's own ports: box None)."""

    src: str | None
    src_port: str
    dst: str | None
    dst_port: str
    hop: bool = False         # crosses nodes: a zenoh topic
    loop: bool = False        # closes an algebraic loop


@dataclass
class Level:
    """The top graph, or one subsystem instance's contents."""

    prefix: str                                  # "" or "emg."
    title: str
    boxes: dict = field(default_factory=dict)    # name -> Box
    wires: list = field(default_factory=list)
    inputs: list = field(default_factory=list)   # a subsystem's own ports (its Inports / Outports)
    outputs: list = field(default_factory=list)


@dataclass
class Diagram:
    """The whole picture: the top level, the nodes, the rates, what is wrong."""

    name: str
    top: Level
    nodes: list
    rates: list                                  # the rates present, fastest first
    errors: list = field(default_factory=list)   # Diagnostic
    base_rate: float = 0.0


def read_diagram(graph, expand=(), set_args=(), profile=None) -> Diagram:
    """The picture of a graph file: subsystems collapsed but those in `expand` ("all": every
    one). A graph that cannot be read at all (a YAML error, no rate) raises its UserError."""
    errors = Diagnostics()
    flat = load_graph(graph, set_args=list(set_args), profile=profile, errors=errors)
    model, errors = checked_model(flat, errors)
    unknown = [name for name in expand if name != "all" and name not in flat.subsystems]
    if unknown:
        raise UserError(f"--expand {unknown[0]}: no subsystem instance of that name",
                        allowed=", ".join(sorted(flat.subsystems)) or "(the graph has none)")
    loops = algebraic_loops(model.blocks, model.driver)
    looped = {b for cycle in loops for b in cycle}
    loop_pairs = {(a, b) for cycle in loops for a, b in zip(cycle, cycle[1:] + cycle[:1])}
    wrong = {d.block for d in errors.items if d.block}
    ends = [_ends(model, w) for w in flat.wires]
    facts = _Facts(flat, model, ends, looped, loop_pairs, wrong, set(expand))
    top = facts.level("", model.name)
    rates = sorted({b.rate for b in model.blocks.values() if b.rate is not None}, reverse=True)
    return Diagram(model.name, top, list(model.nodes) if flat.nodes else ["main"], rates,
                   list(errors.items), flat.rate)


def _ends(model, wire) -> tuple:
    """(src block, src port, dst block, dst port, via) of a flat wire, unnamed ports resolved
    where the block is known (its only port), else left blank."""
    def port(block, name, outputs):
        if name is not None:
            return name
        info = model.blocks.get(block)
        ports = (info.outputs if outputs else info.inputs) if info else []
        return ports[0].name if len(ports) == 1 else ""
    return (wire.src.block, port(wire.src.block, wire.src.port, True),
            wire.dst.block, port(wire.dst.block, wire.dst.port, False), wire.via)


@dataclass
class _Facts:
    """What building each level needs."""

    flat: object
    model: object
    ends: list
    looped: set
    loop_pairs: set
    wrong: set
    expand: set

    def level(self, prefix: str, title: str) -> Level:
        instance = prefix.rstrip(".")
        level = Level(prefix, title)
        if instance:
            ports = self.flat.subsystems[instance]
            level.inputs, level.outputs = list(ports.inputs), list(ports.outputs)
        for block in self.flat.blocks:
            if not block.startswith(prefix):
                continue
            owner = self._owner(prefix, block)
            if owner in level.boxes:
                continue
            level.boxes[owner] = self._box(prefix, owner) if owner != block else self._block_box(prefix, block)
        for src, sport, dst, dport, via in self.ends:
            wire = self._wire(level, prefix, src, sport, dst, dport, via)
            if wire is not None:
                level.wires.append(wire)
        return level

    def _owner(self, prefix: str, block: str) -> str:
        """The box that shows `block` at the level of `prefix`: itself or its instance."""
        head = block[len(prefix):].split(".", 1)[0]
        return prefix + head

    def _block_box(self, prefix: str, block: str) -> Box:
        info = self.model.blocks.get(block)
        flat = self.flat.blocks[block]
        if info is not None:
            ins, outs = [p.name for p in info.inputs], [p.name for p in info.outputs]
        else:           # refused (an unknown type, a bad parameter): its ports as the wires name them
            ins = sorted({d for _, _, b, d, _ in self.ends if b == block and d})
            outs = sorted({s for b, s, _, _, _ in self.ends if b == block and s})
        return Box(block, block[len(prefix):], flat.type, ins, outs,
                   rate=info.rate if info else None, node=info.node if info else "main",
                   error=block in self.wrong or info is None, loop=block in self.looped)

    def _box(self, prefix: str, instance: str) -> Box:
        ports = self.flat.subsystems[instance]
        inner = [self.model.blocks[b] for b in self.flat.blocks if b.startswith(instance + ".") and b in self.model.blocks]
        rates = {b.rate for b in inner if b.rate is not None}
        nodes = [b.node for b in inner]
        box = Box(instance, instance[len(prefix):], ports.file, list(ports.inputs), list(ports.outputs),
                  rate=rates.pop() if len(rates) == 1 else None,
                  node=max(set(nodes), key=nodes.count) if nodes else "main",
                  error=any(b == instance or b.startswith(instance + ".") for b in self.wrong),
                  loop=any(b.startswith(instance + ".") for b in self.looped))
        if "all" in self.expand or instance in self.expand:
            box.level = self.level(instance + ".", f"{box.label} ({ports.file})")
        return box

    def _wire(self, level: Level, prefix: str, src, sport, dst, dport, via) -> Wire | None:
        inside_src, inside_dst = src.startswith(prefix), dst.startswith(prefix)
        if not inside_src and not inside_dst:
            return None
        instance = prefix.rstrip(".")
        a = self._owner(prefix, src) if inside_src else None
        b = self._owner(prefix, dst) if inside_dst else None
        if a is not None and a == b:
            return None                      # inside one box of this level
        if a is None:                        # from the level's own input port
            sport = _via_port(via, instance, level.inputs)
        elif a != src:                       # out of a collapsed or expanded instance
            sport = _via_port(via, a, self.flat.subsystems[a].outputs)
        if b is None:
            dport = _via_port(via, instance, level.outputs)
        elif b != dst:
            dport = _via_port(via, b, self.flat.subsystems[b].inputs)
        src_info, dst_info = self.model.blocks.get(src), self.model.blocks.get(dst)
        hop = bool(src_info and dst_info and src_info.node != dst_info.node and self.flat.nodes)
        return Wire(a, sport, b, dport, hop=hop, loop=(src, dst) in self.loop_pairs)


def _via_port(via: tuple, instance: str, ports: list) -> str:
    """The port of `instance` a wire went through (the first such of its subsystem ports)."""
    return next((port for inst, port in via if inst == instance and port in ports), "")
