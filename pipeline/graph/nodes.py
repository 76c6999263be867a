"""`nodes:`: which blocks run in which node (process), when a graph is not run as one node.

A node lists blocks by name; a subsystem instance's name stands for all its blocks. Every block
is in exactly one node.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import closest, did_you_mean, one_of
from .assembly import Assembly
from .syntax import NAME
from .yamlsource import Document


@dataclass
class _Placement:
    """The nodes as read so far: each node's blocks, and the node each block is in."""

    nodes: dict = field(default_factory=dict)     # node -> [block, …]
    node_of: dict = field(default_factory=dict)   # block -> node
    meant: set = field(default_factory=set)       # blocks a misspelt member probably stands for


def read_nodes(assembly: Assembly, doc: Document, data: dict) -> tuple:
    """(node -> [block, …], node -> Loc); (None, {}) if the graph runs as one node."""
    spec = data.get("nodes")
    if spec is None:
        return None, {}
    if not isinstance(spec, dict) or not spec:
        assembly.errors.add("'nodes' must be a mapping of node name: [block, …]", doc.loc(("nodes",)),
                            allowed="one NODE: [block, …] per node")
        return None, {}
    placement, locs = _Placement(), {}
    for node, members in spec.items():
        locs[node] = doc.key_loc(("nodes", node))
        if not NAME.match(str(node)):
            assembly.errors.add(f"node name '{node}' is not a valid name", locs[node],
                                allowed="letters, digits and _, not starting with a digit")
        if not isinstance(members, list):
            assembly.errors.add(f"node '{node}' must list its blocks: {node}: [a, b]",
                                doc.loc(("nodes", node)), allowed=f"{node}: [block, …]")
            continue
        placement.nodes[node] = []
        for i, member in enumerate(members):
            _place(assembly, placement, node, member, doc.loc(("nodes", node, i)))
    _report_unplaced(assembly, doc, placement)
    return placement.nodes, locs


def _place(assembly: Assembly, placement: _Placement, node, member, loc) -> None:
    """Put the block (or every block of the instance) `member` in node."""
    if not isinstance(member, str):
        assembly.errors.add(f"node '{node}' must list block names, got {member!r}", loc,
                            allowed=one_of(_top_names(assembly.blocks)))
        return
    if member in assembly.failed:
        return      # the block is reported already
    inner = [block for block in assembly.blocks if block == member or block.startswith(f"{member}.")]
    if not inner:
        names = _top_names(assembly.blocks)
        assembly.errors.add(f"node '{node}' lists unknown block '{member}'", loc, allowed=one_of(names),
                            hint=did_you_mean(member, names))
        placement.meant.add(closest(member, names))
        return
    for block in inner:
        if block in placement.node_of:
            twice = (f"block '{block}' is listed twice in node '{node}'" if placement.node_of[block] == node
                     else f"block '{block}' is in two nodes: '{placement.node_of[block]}' and '{node}'")
            assembly.errors.add(twice, loc, block=block, hint="each block runs in exactly one node")
            return
        placement.node_of[block] = node
        placement.nodes[node].append(block)


def _report_unplaced(assembly: Assembly, doc: Document, placement: _Placement) -> None:
    """Every block in no node (but those a misspelt member stands for: that is reported)."""
    missing = [block for block in assembly.blocks
               if block not in placement.node_of and block.split(".")[0] not in placement.meant]
    for block in _collapse_instances(missing, assembly.blocks):
        assembly.errors.add(f"block '{block}' is in no node", doc.key_loc(("nodes",)), block=block,
                            allowed=one_of(placement.nodes),
                            hint="when 'nodes' is given, list every block in one of them")


def _collapse_instances(names: list, blocks) -> list[str]:
    """Names with every block of a subsystem instance given as the instance, once."""
    out = []
    for name in names:
        top = name.split(".")[0]
        whole = all(block in names for block in blocks if block.startswith(top + "."))
        shown = top if "." in name and whole else name
        if shown not in out:
            out.append(shown)
    return out


def _top_names(blocks) -> list[str]:
    """The names a node can list: blocks of the top graph and subsystem instances."""
    return sorted({block.split(".")[0] for block in blocks})
