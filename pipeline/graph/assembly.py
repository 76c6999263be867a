"""The graph being assembled: what the steps of reading a graph file share.

Reading a graph goes in steps, each in its own module: the top file (`loader`), its profile,
its blocks and subsystems, their wires, the subsystem ports eliminated, the `--set` overrides
applied, its nodes. Each step is a function given one `Assembly`, to which it adds what it finds
(blocks, wires, mistakes) and from which it learns what earlier steps found.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import Diagnostics, Loc


@dataclass
class SubsystemPorts:
    """The input and output ports of one subsystem instance, as its file declares them."""

    inputs: list
    outputs: list
    loc: Loc            # the instance's name, in the graph that includes it
    port_locs: dict     # port name -> where the subsystem file declares it
    file: str = ""      # the subsystem's graph file, as the instance's type names it


@dataclass
class Assembly:
    """The graph being assembled from its files: the blocks and wires found so far, what later
    steps must know of earlier ones, and every mistake found (reported all at once at the end)."""

    errors: Diagnostics = field(default_factory=Diagnostics)
    files: dict = field(default_factory=dict)       # path -> text of every file read
    blocks: dict = field(default_factory=dict)      # full name -> FlatBlock, in declaration order
    wires: list = field(default_factory=list)       # FlatWire; ends may be subsystem ports still
    #: blocks already reported and left out: a wire, node or --set naming them says nothing more
    failed: set = field(default_factory=set)
    #: ends of wires whose other end is already reported (see FlatGraph.dangling)
    dangling: list = field(default_factory=list)
    subsystem_ports: dict = field(default_factory=dict)    # instance -> SubsystemPorts
    subsystem_params: dict = field(default_factory=dict)   # instance -> [the params it declares]
    overrides: dict = field(default_factory=dict)   # "BLOCK.PARAM" -> Value, from --set
    #: the overrides a subsystem instance took as the value of one of its params
    used_overrides: set = field(default_factory=set)
    blocks_made: int = 0    # how many FlatBlocks were made: the declaration order of the next

    def next_order(self) -> int:
        """The declaration order of a block being made (counted even if its name is taken)."""
        self.blocks_made += 1
        return self.blocks_made - 1
