"""Wires: each `wires:` entry is a chain `a -> b.port -> c`, read into wires between endpoints.

A chain element is a block (`b`, its only or default port) or a block's port (`b.port`); in a
subsystem file it may also be the file's own input or output port, used like a block. Each
element is located in its own columns of the wire's line, so that an error points at it.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import Loc, _source_cache, closest, did_you_mean, one_of
from .assembly import Assembly
from .files import IN_MEMORY
from .flat import Endpoint, FlatWire
from .syntax import NAME
from .yamlsource import Document


@dataclass(frozen=True)
class WiringScope:
    """What the wires of one graph file can name: its blocks and, in a subsystem file, the
    file's own input and output ports. `prefix` ("instance.", or "" in the top graph) makes a
    name of the file the full name of a block."""

    prefix: str
    names: set          # blocks and ports of this file
    inputs: set         # the file's own input ports (a subsystem's Inports)
    outputs: set        # the file's own output ports (Outports)

    @property
    def instance(self) -> str:
        """The subsystem instance this file is expanded as ("" for the top graph)."""
        return self.prefix.rstrip(".")


def read_wires(assembly: Assembly, doc: Document, data: dict, wiring: WiringScope) -> None:
    """Add the wires of one graph file's `wires:`."""
    chains = data.get("wires") or []
    if not isinstance(chains, list):
        assembly.errors.add("'wires' must be a list of chains like 'a -> b -> c.in2'", doc.loc(("wires",)),
                            allowed="a list: - a -> b.in2 -> c")
        return
    for i, chain in enumerate(chains):
        _read_chain(assembly, doc, doc.loc(("wires", i)), chain, wiring)


def _read_chain(assembly: Assembly, doc: Document, loc: Loc, chain, wiring: WiringScope) -> None:
    """Add the wires of one chain `a -> b.port -> c`, written at loc: one between each element
    and the next (an end whose other end is bad is kept as dangling)."""
    if not isinstance(chain, str):
        assembly.errors.add("a wire must be a chain like 'a -> b.port -> c'", loc,
                            allowed="a line of text: a -> b, a.port -> b.port, a -> b.in2 -> c")
        return
    elements = [element.strip() for element in chain.split("->")]
    if len(elements) < 2 or any(not element for element in elements):
        assembly.errors.add(f"wire '{chain}' needs at least two ends joined by '->'", loc,
                            allowed="a -> b, a.port -> b.port, a -> b.in2 -> c")
        return
    last = len(elements) - 1
    locs = _element_locs(doc, loc, chain, elements)
    ends = [_element_ends(assembly, wiring, element, locs[j], receives=j > 0, sends=j < last)
            for j, element in enumerate(elements)]
    for sender, receiver in zip(ends, ends[1:]):
        src = sender[1] if sender is not None else None
        dst = receiver[0] if receiver is not None else None
        if src is not None and dst is not None:
            assembly.wires.append(FlatWire(src, dst))
        elif dst is not None:
            assembly.dangling.append(dst)


def _element_locs(doc: Document, loc: Loc, chain: str, elements: list) -> list[Loc]:
    """Where each element of a chain is written: its columns within the wire at loc. The text
    of a quoted wire starts one column after its quote."""
    quote = 1 if doc.file != IN_MEMORY and _quoted(doc, loc) else 0
    locs, offset = [], 0
    for element in elements:
        start = chain.index(element, offset)
        offset = start + len(element)
        locs.append(Loc(loc.file, loc.line, loc.col + start + quote, len(element)))
    return locs


def _quoted(doc: Document, loc: Loc) -> bool:
    """Whether the value at loc starts with a quote, in the source text of its file."""
    lines = _source_cache.get(doc.file) or []
    if 0 < loc.line <= len(lines):
        text = lines[loc.line - 1]
        return loc.col - 1 < len(text) and text[loc.col - 1] in "'\""
    return False


def _element_ends(assembly: Assembly, wiring: WiringScope, element: str, loc: Loc,
                  receives: bool, sends: bool):
    """A chain element as (destination, source) endpoints, or None where it is bad (that is
    reported). `receives`: an element comes before it; `sends`: one comes after it."""
    block, _, port = element.partition(".")
    if wiring.prefix + block in assembly.failed:
        return None     # the block itself is reported
    if not NAME.match(block) or (port and not NAME.match(port)):
        assembly.errors.add(f"'{element}' is not a block or block.port", loc, allowed="NAME or NAME.PORT")
        return None
    if block not in wiring.names:
        assembly.errors.add(f"wire refers to unknown block '{block}'", loc,
                            allowed=one_of(wiring.names), hint=did_you_mean(block, wiring.names))
        meant = closest(block, wiring.names)
        if meant is not None and receives:   # the wire was probably meant for it
            assembly.dangling.extend(_inputs_of(assembly, wiring, meant, loc))
        return None
    return _endpoints(assembly, wiring, block, port or None, loc, receives, sends)


def _inputs_of(assembly: Assembly, wiring: WiringScope, name: str, loc: Loc) -> list[Endpoint]:
    """Every input of a chain element, as the endpoints a wire to it would reach."""
    if name in wiring.outputs:
        return [Endpoint(wiring.instance, name, loc, virtual=True)]
    full = wiring.prefix + name
    if full in assembly.subsystem_ports:
        return [Endpoint(full, port, loc, virtual=True) for port in assembly.subsystem_ports[full].inputs]
    return [Endpoint(full, None, loc)]


def _endpoints(assembly: Assembly, wiring: WiringScope, block: str, port: str | None, loc: Loc,
               receives: bool, sends: bool):
    """A chain element as (destination, source): how it receives from the element before
    it and sends to the one after it (either None where the element cannot do that)."""
    if block in wiring.inputs or block in wiring.outputs:
        return _own_port_endpoints(assembly, wiring, block, port, loc, receives, sends)
    full = wiring.prefix + block
    if full in assembly.subsystem_ports:
        return _subsystem_endpoints(assembly, full, port, loc, receives, sends)
    endpoint = Endpoint(full, port, loc, middle=receives and sends and port is not None)
    return endpoint, endpoint


def _own_port_endpoints(assembly: Assembly, wiring: WiringScope, port_name: str, port: str | None,
                        loc: Loc, receives: bool, sends: bool):
    """This subsystem's own Inport or Outport, used like a block in its wires."""
    if port:
        assembly.errors.add(f"'{port_name}' is a port of this subsystem; write just '{port_name}'", loc,
                            allowed=port_name)
        return None
    if port_name in wiring.inputs and receives:
        assembly.errors.add(f"subsystem input '{port_name}' can only start a chain", loc,
                            allowed=f"{port_name} -> …")
        return None
    if port_name in wiring.outputs and sends:
        assembly.errors.add(f"subsystem output '{port_name}' can only end a chain", loc,
                            allowed=f"… -> {port_name}")
        return None
    endpoint = Endpoint(wiring.instance, port_name, loc, virtual=True)
    return endpoint, endpoint


def _subsystem_endpoints(assembly: Assembly, block: str, port: str | None, loc: Loc,
                         receives: bool, sends: bool):
    """A subsystem instance in a chain: like a block, its port is an input when it receives,
    an output when it sends; unnamed means its only input or output."""
    ports = assembly.subsystem_ports[block]
    ins, outs = ports.inputs, ports.outputs
    if port and port not in ins and port not in outs:
        assembly.errors.add(f"subsystem '{block}' has no port '{port}'", loc, block=block, port=port,
                            allowed=one_of(ins + outs), hint=did_you_mean(port, ins + outs))
        return None
    if port in ins and not receives:
        assembly.errors.add(f"'{block}.{port}' is an input: it cannot start a chain", loc, block=block,
                            port=port, allowed=one_of(outs) + " (outputs)")
        return None
    if port in outs and not sends:
        assembly.errors.add(f"'{block}.{port}' is an output: it cannot end a chain", loc, block=block,
                            port=port, allowed=one_of(ins) + " (inputs)")
        return None
    dst = (port if port in ins else _sole_port(assembly, block, ins, "input", loc)) if receives else None
    src = (port if port in outs else _sole_port(assembly, block, outs, "output", loc)) if sends else None
    return _port_endpoint(block, dst, loc), _port_endpoint(block, src, loc)


def _port_endpoint(block: str, port: str | None, loc: Loc) -> Endpoint | None:
    """A port of a subsystem instance as an end of a wire (None for no port)."""
    return Endpoint(block, port, loc, virtual=True) if port is not None else None


def _sole_port(assembly: Assembly, block: str, names: list, what: str, loc: Loc) -> str | None:
    """The only input (or output) of a subsystem instance, for an element that names none."""
    if len(names) == 1:
        return names[0]
    if not names:
        assembly.errors.add(f"subsystem '{block}' has no {what}s", loc, block=block,
                            hint=f"its file declares no {what}s: list them under '{what}s:'")
    else:
        assembly.errors.add(f"subsystem '{block}' has several {what}s; name one", loc, block=block,
                            allowed=one_of(f"{block}.{n}" for n in names))
    return None

