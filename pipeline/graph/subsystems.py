"""Blocks and subsystems: each entry of a graph file's `blocks:` becomes a FlatBlock, or, when
its type is another graph file, that file's blocks, expanded in its place.

A subsystem instance `arm` of a file with blocks `f` and `g` adds the blocks `arm.f` and
`arm.g`; the file's `params:` take the values the instance gives them (or their defaults), and
its `inputs:` and `outputs:` are ports of `arm` that the including graph's wires use. Those
ports are wires' ends until `subsystem_ports` replaces them by direct wires.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import UserError, did_you_mean, one_of
from .assembly import Assembly, SubsystemPorts
from .files import IN_MEMORY, folder_of, is_file, read_document
from .flat import UNRESOLVED, FlatBlock, Value
from .references import Scope, resolve, resolved_value, run_options_scope
from .syntax import NAME, SUBSYSTEM_SUFFIXES
from .toplevel import checked_top_level, declared_params, port_names
from .wires import WiringScope, read_wires
from .yamlsource import Document


def expand_graph(assembly: Assembly, doc: Document, data: dict, prefix: str, scope: Scope,
                 stack: list) -> None:
    """Add the blocks and wires of one graph file: the top graph (prefix "") or a subsystem
    instance's file (prefix "instance."). `stack`: (file, where it is included) from the top
    graph down to this file, to find include cycles."""
    blocks = _blocks_mapping(assembly, doc, data, prefix)
    ports_in, ports_out = port_names(assembly.errors, doc, data)
    for port in set(ports_in) & set(blocks) | set(ports_out) & set(blocks):
        assembly.errors.add(f"'{port}' is both a port of this subsystem and a block",
                            doc.key_loc(("blocks", port)), hint="rename the block or the port")
    for name, spec in blocks.items():
        if not _add_entry(assembly, doc, ("blocks", name), prefix, name, spec, scope, stack):
            assembly.failed.add(prefix + str(name))
    read_wires(assembly, doc, data, WiringScope(prefix, set(blocks) | set(ports_in) | set(ports_out),
                                                set(ports_in), set(ports_out)))


def _blocks_mapping(assembly: Assembly, doc: Document, data: dict, prefix: str) -> dict:
    """The file's `blocks:` ({} where it is missing or not a mapping: that is reported)."""
    blocks = data.get("blocks")
    if blocks is None:
        if not prefix:
            assembly.errors.add("missing top-level key 'blocks'", doc.loc(()),
                                allowed="a mapping of block name: {type: …, parameters}")
        return {}
    if not isinstance(blocks, dict):
        assembly.errors.add("'blocks' must be a mapping of name: {type: …, parameters}",
                            doc.loc(("blocks",)), allowed="one NAME: {type: TYPE, PARAM: VALUE} per block")
        return {}
    return blocks


def _add_entry(assembly: Assembly, doc: Document, path: tuple, prefix: str, name, spec,
               scope: Scope, stack: list) -> bool:
    """Add one entry of `blocks:`; False if it is left out (reported)."""
    if not NAME.match(str(name)):
        assembly.errors.add(f"block name '{name}' is not a valid name", doc.key_loc(path),
                            allowed="letters, digits and _, not starting with a digit")
        return False
    if not isinstance(spec, dict):
        assembly.errors.add(f"block '{name}' must be a mapping like {{type: gain, gain: 2}}",
                            doc.loc(path), block=prefix + str(name),
                            allowed="{type: TYPE, PARAM: VALUE, …}")
        return False
    return _add_block(assembly, doc, path, prefix + name, spec, scope, stack)


def _add_block(assembly: Assembly, doc: Document, path: tuple, name: str, spec: dict,
               scope: Scope, stack: list) -> bool:
    """Add one block, or expand a subsystem instance; False if it is left out (reported)."""
    type_name = _block_type(assembly, doc, path, name, spec, scope)
    if type_name is None:
        return False
    if type_name.endswith(SUBSYSTEM_SUFFIXES):
        return _add_subsystem(assembly, doc, path, name, type_name, spec, scope, stack)
    block = FlatBlock(name=name, type=type_name, type_loc=doc.loc(path + ("type",)), loc=doc.key_loc(path),
                      doc=str(spec.get("doc") or ""), order=assembly.next_order())
    for key, raw in spec.items():
        if key in ("type", "doc"):
            continue
        value = resolved_value(assembly.errors, raw, doc.loc(path + (key,)), scope, name)
        if key == "rate":
            block.rate = value
        else:
            block.params[key] = value
            block.key_locs[key] = doc.key_loc(path + (key,))
    if name in assembly.blocks:
        assembly.errors.add(f"duplicate block name '{name}'", doc.key_loc(path), block=name)
    assembly.blocks[name] = block
    return True


def _block_type(assembly: Assembly, doc: Document, path: tuple, name: str, spec: dict,
                scope: Scope) -> str | None:
    """The block's `type:`, resolved; None if it has none that is a name (reported)."""
    if spec.get("type") is None:
        misspelt = [key for key in spec if did_you_mean(key, ["type"])]
        assembly.errors.add(f"block '{name}' has no type",
                            doc.key_loc(path + (misspelt[0],)) if misspelt else doc.key_loc(path), block=name,
                            allowed="type: a registered block type, or a graph file (subsystem)",
                            hint=did_you_mean(misspelt[0], ["type"]) if misspelt else None)
        return None
    type_name = resolve(assembly.errors, spec["type"], doc.loc(path + ("type",)), scope, name)
    if type_name is UNRESOLVED:
        return None
    if not isinstance(type_name, str):
        assembly.errors.add(f"the type of block '{name}' must be a name, got {type_name!r}",
                            doc.loc(path + ("type",)), block=name,
                            allowed="a registered block type (rehabflow blocks) or a graph file (.yaml)")
        return None
    return type_name


def _add_subsystem(assembly: Assembly, doc: Document, path: tuple, name: str, type_name: str,
                   spec: dict, scope: Scope, stack: list) -> bool:
    """Expand a subsystem instance: its file's blocks and wires, named `name.…`."""
    type_loc = doc.loc(path + ("type",))
    found = _subsystem_file(assembly, doc, name, type_name, type_loc, stack)
    if found is None:
        return False
    file, sub = found
    declared = declared_params(assembly.errors, sub)
    values = _instance_values(assembly, doc, path, name, type_name, spec, scope, sub, declared)
    assembly.subsystem_params[name] = list(declared)
    ins, outs = port_names(assembly.errors, sub, sub.data)
    port_locs = {port: sub.loc((key, i)) for key, ports in (("inputs", ins), ("outputs", outs))
                 for i, port in enumerate(ports)}
    assembly.subsystem_ports[name] = SubsystemPorts(ins, outs, doc.key_loc(path), port_locs, type_name)
    expand_graph(assembly, sub, sub.data, prefix=name + ".",
                 scope=Scope(values, run_options_scope(scope), f"subsystem {name}"),
                 stack=stack + [(str(file), type_loc)])
    return True


def _subsystem_file(assembly: Assembly, doc: Document, name: str, type_name: str, type_loc,
                    stack: list) -> tuple | None:
    """(path, document) of a subsystem's file, its top level checked; None if it cannot be
    used (missing, unreadable, not a graph, or including itself: reported)."""
    base = folder_of(doc)
    file = base / type_name
    if not is_file(file):
        assembly.errors.add(f"subsystem file not found: {file}", type_loc, block=name,
                            allowed="a graph file path relative to " + (str(base) or "."))
        return None
    if str(file.resolve()) in [str(Path(f).resolve()) for f, _ in stack if f != IN_MEMORY]:
        cycle = " → ".join(Path(f).name for f, _ in stack + [(str(file), None)])
        assembly.errors.add(f"subsystem include cycle: {cycle}", type_loc, block=name,
                            notes=[f"{Path(f).name} is included at {at}" for f, at in stack[1:]],
                            hint="a subsystem cannot contain itself, directly or indirectly")
        return None
    try:
        sub = read_document(assembly, file)
    except UserError as exc:
        assembly.errors.extend(exc)
        return None
    if not isinstance(sub.data, dict):
        assembly.errors.add(f"subsystem file {file} must be a graph mapping", sub.loc(()), block=name,
                            allowed="a graph file with blocks, wires, params, inputs and outputs")
        return None
    sub.data = checked_top_level(assembly.errors, sub, sub.data)
    return file, sub


def _instance_values(assembly: Assembly, doc: Document, path: tuple, name: str, type_name: str,
                     spec: dict, scope: Scope, sub: Document, declared: dict) -> dict:
    """The value of each param the subsystem file declares, for this instance: from --set
    INSTANCE.PARAM, else as the instance gives it, else the file's default."""
    given = {key: value for key, value in spec.items() if key not in ("type", "doc")}
    for key in given:
        if key not in declared:
            assembly.errors.add(f"unknown parameter '{key}' of subsystem {type_name}",
                                doc.key_loc(path + (key,)), block=name,
                                allowed=one_of(declared) if declared else "(it declares none)",
                                hint=did_you_mean(key, declared))
    values = {}
    for param, default in declared.items():
        target = f"{name}.{param}"
        if target in assembly.overrides:
            values[param] = assembly.overrides[target]
            assembly.used_overrides.add(target)
        elif param in given:
            values[param] = resolved_value(assembly.errors, given[param], doc.loc(path + (param,)),
                                           scope, name)
        elif default is None:
            assembly.errors.add(f"subsystem parameter '{param}' of '{name}' has no value",
                                doc.key_loc(path), block=name, allowed=f"{param}: VALUE in the block",
                                hint=f"give it in the block: {{type: {type_name}, {param}: VALUE}}")
            values[param] = Value(UNRESOLVED, sub.loc(("params", param)))
        else:
            values[param] = resolved_value(assembly.errors, default, sub.loc(("params", param)), scope, name)
    return values
