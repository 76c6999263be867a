"""Eliminating subsystem ports: once every file is expanded, a subsystem instance's port is
only a place wires meet. Each is replaced by direct wires from its one driver to each of its
destinations (Simulink's Inport/Outport become plain signal lines), a port with no driver or
two drivers reported."""
from __future__ import annotations

from ..errors import Loc
from .assembly import Assembly
from .flat import FlatWire


def eliminate_subsystem_ports(assembly: Assembly) -> None:
    """Replace each subsystem port by direct wires from its driver to its destinations."""
    reported = {(end.block, end.port) for end in assembly.dangling if end.virtual}
    while True:
        port = next((end for wire in assembly.wires for end in (wire.src, wire.dst) if end.virtual), None)
        if port is None:
            break
        _eliminate(assembly, (port.block, port.port), reported)
    assembly.dangling = [end for end in assembly.dangling if not end.virtual]


def _eliminate(assembly: Assembly, key: tuple, reported: set) -> None:
    """Remove the port key = (instance, port) from the wires. `reported`: the ports whose
    driver is already reported (a wire to them could not be made)."""
    instance, port = key
    incoming = [wire for wire in assembly.wires if _is_port(wire.dst, key)]
    outgoing = [wire for wire in assembly.wires if _is_port(wire.src, key)]
    rest = [wire for wire in assembly.wires if wire not in incoming and wire not in outgoing]
    if len(incoming) > 1:
        assembly.errors.add(f"{_port_title(assembly, instance, port)} is driven {len(incoming)} times",
                            incoming[1].dst.loc, block=instance or None, port=port,
                            notes=[f"also driven at {incoming[0].dst.loc}"],
                            hint="a port has exactly one driver; use a sum to combine signals")
    if incoming:
        rest.extend(FlatWire(incoming[0].src, wire.dst, incoming[0].via + (key,) + wire.via)
                    for wire in outgoing)
    elif key in reported:
        assembly.dangling.extend(wire.dst for wire in outgoing)
    elif outgoing:
        _report_undriven(assembly, instance, port, outgoing[0].src.loc)
        assembly.dangling.extend(wire.dst for wire in outgoing)   # no second error inside
    assembly.wires = rest


def _is_port(end, key: tuple) -> bool:
    """Whether a wire's end is the subsystem port key = (instance, port)."""
    return end.virtual and (end.block, end.port) == key


def _port_title(assembly: Assembly, instance: str, port: str) -> str:
    """How an error names a port: of a subsystem instance, or of the top graph itself."""
    if instance not in assembly.subsystem_ports:
        return f"input '{port}' of this graph"
    kind = "input" if port in assembly.subsystem_ports[instance].inputs else "output"
    return f"{kind} '{instance}.{port}' of subsystem"


def _report_undriven(assembly: Assembly, instance: str, port: str, used_at: Loc) -> None:
    """Report a port that wires leave (at used_at) but none drives."""
    if instance not in assembly.subsystem_ports:
        # a graph with inputs: run on its own; only an including graph can feed them
        assembly.errors.add(f"input '{port}' of this graph is not connected: a graph with "
                            "inputs: is a subsystem, used as the type of a block", used_at,
                            hint="run a graph that includes it, or replace the input by a source block")
        return
    ports = assembly.subsystem_ports[instance]
    if port in ports.inputs:
        assembly.errors.add(f"input '{instance}.{port}' of subsystem is not connected", ports.loc,
                            block=instance, port=port,
                            hint=f"wire a signal to it: 'SOURCE -> {instance}.{port}'")
    else:
        assembly.errors.add(f"output '{instance}.{port}' of subsystem is not driven inside it",
                            ports.port_locs.get(port, used_at), block=instance, port=port,
                            notes=[f"used at {used_at}"],
                            hint=f"wire a signal to it in the subsystem: 'BLOCK -> {port}'")
