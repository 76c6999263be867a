"""What each argument of a block's compiled functions stands for in the node (the rule itself is
in pipeline.block.contract, "Binding"): a port, a group of ports, an optional port the block's
configuration lacks, a `data()` or `state()` entry, or the engine's `k` / `stop`.

Exactly one meaning per name: a name that could be read two ways (a port and a data entry of the
same name, say) is refused when the node is planned, with the block's source line, instead of
one silently winning.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass

from ..block import SPECIAL_ARGS, port_arg
from ..errors import Loc, UserError


@dataclass(frozen=True)
class Binding:
    """One argument's meaning. kind: "special" (k, stop), "inputs"/"outputs" (a group, passed
    as a tuple), "input"/"output" (a port), "absent" (an optional port this configuration
    lacks: zeros in, scratch out), "data"/"state" (an entry of data()/state())."""

    kind: str
    names: tuple       # the ports (for port kinds), or the one key / special name
    port: object = None    # the optional port's declaration (kind "absent")

    def describe(self) -> str:
        what = {"special": "the engine's", "inputs": "the input group", "outputs": "the output group",
                "input": "input port", "output": "output port", "absent": "optional port",
                "data": "data() entry", "state": "state() entry"}[self.kind]
        return f"{what} '{', '.join(self.names)}'"


def meanings(info, arg: str, data: dict, state: dict) -> list[Binding]:
    """Every meaning `arg` could have for this block (validation wants exactly one)."""
    found = []
    if arg in SPECIAL_ARGS:
        found.append(Binding("special", (arg,)))
    for group_kind, ports in (("inputs", info.inputs), ("outputs", info.outputs)):
        group = tuple(p.name for p in ports if p.group == arg)
        if group:
            found.append(Binding(group_kind, group))
    found += [Binding("input", (p.name,)) for p in info.inputs
              if not p.group and port_arg(p.name, True) == arg]
    found += [Binding("output", (o.name,)) for o in info.outputs if port_arg(o.name, False) == arg]
    optional = info.cls.optional_port(arg)
    present = {p.name for p in info.inputs + info.outputs}
    if optional is not None and optional.name not in present:
        found.append(Binding("absent", (optional.name,), optional))
    found += [Binding(kind, (arg,)) for kind, entries in (("data", data), ("state", state)) if arg in entries]
    return found


def bind_block(info, data: dict, state: dict) -> dict[str, Binding]:
    """The meaning of every argument of the block's compiled functions, or a UserError at the
    function's source line for a name with none or with several."""
    out = {}
    for role, args in info.cls.functions().items():
        for arg in args:
            found = meanings(info, arg, data, state)
            if len(found) == 1:
                out[arg] = found[0]
                continue
            where = _source_loc(info.cls, role)
            title = f"block type {info.cls.type}: argument '{arg}' of {role}()"
            if not found:
                raise UserError(f"{title} binds to nothing: it is no port, no entry of data() or "
                                "state(), nor k or stop", loc=where, block=info.name,
                                hint="rename it after what it stands for, or declare the port in "
                                     "optional_ports if this configuration lacks it")
            raise UserError(f"{title} could mean " + " or ".join(b.describe() for b in found),
                            loc=where, block=info.name,
                            hint="give the data()/state() entry another name: every argument "
                                 "has exactly one meaning")
    return out


def placeholder_shape(port) -> tuple[int, str]:
    """(width, dtype) of the buffer standing for an absent optional port."""
    width = port.width if isinstance(port.width, int) else 1
    dtype = port.dtype if port.dtype in ("float64", "int64", "bool") else "float64"
    return width, dtype


def _source_loc(cls, role: str) -> Loc:
    function = cls.compiled_function(role).python
    try:
        lines, first = inspect.getsourcelines(function)
        offset = next((i for i, line in enumerate(lines) if line.lstrip().startswith("def ")), 0)
        return Loc(inspect.getsourcefile(function) or cls.__module__, first + offset,
                   lines[offset].index("def ") + 1)
    except (OSError, TypeError):
        return Loc(cls.__module__)
