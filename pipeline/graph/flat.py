"""The flattened graph a graph file is read into: blocks with their parameter values, and the
wires between their ports, each with the place in a file it was written.

`FlatGraph` is what `load_graph` returns; validation (`pipeline.validation`) checks it against
the block types. Its `with_…` methods make the edited copies replay and calibration validate.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ..errors import Loc


class _Unresolved:
    """The value of a `${name}` that could not be resolved. The reference is reported once;
    every later check skips a value that is (or contains) it, so no error follows from it."""

    def __repr__(self) -> str:
        return "<unresolved>"


UNRESOLVED = _Unresolved()


@dataclass(frozen=True)
class Value:
    """A parameter value and where it was written (for errors)."""

    value: Any
    loc: Loc
    written: str | None = None  # the `${name}` text it was resolved from, if any
    used_at: Loc | None = None  # where that `${name}` is (loc is then where its value is written)


@dataclass
class FlatBlock:
    """One block of the flattened graph: its full name (`instance.block` inside a subsystem),
    its type, and its parameter values, each with the place it was written."""

    name: str
    type: str
    type_loc: Loc
    loc: Loc
    params: dict = field(default_factory=dict)      # name -> Value
    key_locs: dict = field(default_factory=dict)    # param name -> Loc of its key
    rate: Value | None = None
    doc: str = ""
    order: int = 0


@dataclass(frozen=True)
class Endpoint:
    """One end of a wire: a block and, if the wire names it, its port; at the place in the
    wire's text where it is written."""

    block: str
    port: str | None
    loc: Loc
    #: the chain element named its port in the middle of a chain ("a -> b.p -> c"): p may be
    #: an input (fed by a) or an output (feeding c); resolved once ports are known
    middle: bool = False
    virtual: bool = False   # a subsystem's port, eliminated during expansion

    def __str__(self) -> str:
        return f"{self.block}.{self.port}" if self.port else self.block


@dataclass(frozen=True)
class FlatWire:
    """A wire from an output (`src`) to an input (`dst`); `via`: the subsystem ports
    ((instance, port), outermost first along the wire) it was made through, when subsystem
    ports were replaced by direct wires."""

    src: Endpoint
    dst: Endpoint
    via: tuple = ()


@dataclass
class FlatGraph:
    """A graph file read: subsystems expanded into namespaced blocks, `${name}` resolved,
    `--set` applied; ports, widths and rates are not checked yet."""

    name: str
    file: str
    rate: float
    frame: int
    duration: float | None
    blocks: dict                      # name -> FlatBlock, in declaration order
    wires: list
    nodes: dict | None                # node name -> [block names], None = one node
    node_locs: dict
    profile_file: str | None
    variables: dict                   # name -> value, as resolved
    files: dict                       # path -> text of every graph/profile file read
    doc: str = ""
    locs: dict = field(default_factory=dict)   # top-level key -> Loc
    overrides: list = field(default_factory=list)   # the --set lines applied
    #: ends of wires that could not be made because the other end is already reported
    #: (an unknown block, a bad element): validation does not call these inputs unconnected
    dangling: list = field(default_factory=list)
    live: dict | None = None          # the live: mapping, checked (keys of LIVE_KEYS)
    views: list = field(default_factory=list)   # the views: entries, checked (graph.views.ViewSpec)
    #: subsystem instance -> SubsystemPorts (its file's inputs and outputs), for pictures of
    #: the graph that draw an instance as one box
    subsystems: dict = field(default_factory=dict)

    # -- editing before validation: every edit returns a new graph, this one stays as read --
    # Replay and calibration change a graph as read from its files (a block's parameters, a
    # source replaced by a recording, a source's wires cut) and then validate the result; the
    # graph they started from, and any model validated from it, never change.
    def with_frame(self, frame: int) -> "FlatGraph":
        """A copy that runs in frames of `frame` samples."""
        return dataclasses.replace(self, frame=int(frame))

    def with_params(self, block: str, where: str, **values) -> "FlatGraph":
        """A copy in which `block` has these parameter values (others kept); `where` says who
        set them, in any error a value causes (e.g. "calibration")."""
        old = self.blocks[block]
        params = dict(old.params)
        params.update({key: Value(value, Loc(where)) for key, value in values.items()})
        return self._with_block(dataclasses.replace(old, params=params))

    def with_block_replaced(self, block: str, type_name: str, params: dict, rate, where: str) -> "FlatGraph":
        """A copy in which `block` is a block of another type, with only these parameters and
        this rate (Hz), keeping its name, place and wires."""
        old = self.blocks[block]
        loc = Loc(where)
        replaced = dataclasses.replace(
            old, type=type_name, params={key: Value(value, loc) for key, value in params.items()},
            key_locs={}, rate=Value(rate, loc))
        return self._with_block(replaced)

    def without_inputs(self, block: str) -> "FlatGraph":
        """A copy in which nothing is wired into `block` (a source fed from elsewhere now)."""
        return dataclasses.replace(self, wires=[w for w in self.wires if w.dst.block != block])

    def _with_block(self, block: FlatBlock) -> "FlatGraph":
        blocks = dict(self.blocks)
        blocks[block.name] = block
        return dataclasses.replace(self, blocks=blocks)
