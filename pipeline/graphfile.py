"""Graph files: parse, resolve `${name}`, expand subsystems, apply `--set` overrides.

The result is a `FlatGraph`: every block with its namespaced name, type and parameter values
(each with the file location it came from), and every wire between two block ports. It knows
nothing of block types beyond telling a subsystem file from a registered type; ports, widths and
rates are checked afterwards by `pipeline.validation`.

Format (see README "Graph files"):

    graph: NAME            rate: HZ            frame: SAMPLES        duration: SECONDS (optional)
    profile: FILE          (values `${name}` refers to)
    blocks:   NAME: {type: TYPE or FILE.yaml, rate: HZ, doc: TEXT, PARAM: VALUE, ...}
    wires:    - "a -> b.port -> c"
    nodes:    NODE: [block, ...]
    # a graph used as a subsystem also declares:
    params:   NAME: DEFAULT          inputs: [PORT, ...]          outputs: [PORT, ...]

Inside a subsystem file its input and output port names are used in `wires` like blocks
(Simulink's Inport/Outport). An instance's blocks are named `instance.block`.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import Diagnostics, Loc, UserError, closest, did_you_mean, one_of
from .graph.yamlsource import Document, Ref, Template, load_file, load_text, parse_value_text

TOP_KEYS = ("graph", "rate", "frame", "duration", "profile", "doc", "blocks", "wires", "nodes",
            "params", "inputs", "outputs", "live")
#: live: how a run paced by the wall clock treats an input that is late (pipeline/transport)
LIVE_KEYS = ("deadline_ms", "missing", "reconnect_s")
BLOCK_RESERVED = ("type", "rate", "doc")
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")
SUBSYSTEM_SUFFIXES = (".yaml", ".yml")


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
    src: Endpoint
    dst: Endpoint


@dataclass
class FlatGraph:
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
        fb = self.blocks[block]
        params = dict(fb.params)
        params.update({key: Value(value, Loc(where)) for key, value in values.items()})
        return self._with_block(dataclasses.replace(fb, params=params))

    def with_block_replaced(self, block: str, type_name: str, params: dict, rate, where: str) -> "FlatGraph":
        """A copy in which `block` is a block of another type, with only these parameters and
        this rate (Hz), keeping its name, place and wires."""
        fb = self.blocks[block]
        loc = Loc(where)
        replaced = dataclasses.replace(fb, type=type_name, params={k: Value(v, loc) for k, v in params.items()},
                                       key_locs={}, rate=Value(rate, loc))
        return self._with_block(replaced)

    def without_inputs(self, block: str) -> "FlatGraph":
        """A copy in which nothing is wired into `block` (a source fed from elsewhere now)."""
        return dataclasses.replace(self, wires=[w for w in self.wires if w.dst.block != block])

    def _with_block(self, fb: FlatBlock) -> "FlatGraph":
        blocks = dict(self.blocks)
        blocks[fb.name] = fb
        return dataclasses.replace(self, blocks=blocks)


@dataclass
class Scope:
    values: dict                      # name -> Value
    parent: "Scope | None" = None
    label: str = ""
    complete: bool = True             # False: its file could not be read (already reported)

    def lookup(self, name: str) -> Value | None:
        scope = self
        while scope is not None:
            if name in scope.values:
                return scope.values[name]
            head, _, rest = name.partition(".")
            if rest and head in scope.values and isinstance(scope.values[head].value, dict):
                node = scope.values[head].value
                for part in rest.split("."):
                    if not isinstance(node, dict) or part not in node:
                        break
                    node = node[part]
                else:
                    return Value(node, scope.values[head].loc)
            scope = scope.parent
        return None

    def names(self) -> list[str]:
        """Every name a reference can use here, dotted paths into mappings included."""
        out, scope = [], self
        while scope is not None:
            for name, value in scope.values.items():
                out.extend(_dotted(name, value.value))
            scope = scope.parent
        return out

    def is_complete(self) -> bool:
        scope = self
        while scope is not None:
            if not scope.complete:
                return False
            scope = scope.parent
        return True


def parse_overrides(items) -> tuple[dict, dict]:
    """`--set` arguments: `NAME=VALUE` sets a variable, `BLOCK.PARAM=VALUE` a block parameter."""
    variables, params = {}, {}
    errors = Diagnostics()
    for item in items or ():
        where = Loc("--set", 0, 0)
        if "=" not in item:
            errors.add(f"--set {item!r}: expected NAME=VALUE or BLOCK.PARAM=VALUE", where)
            continue
        target, text = item.split("=", 1)
        target = target.strip()
        try:
            value = parse_value_text(text, f"--set {target}")
        except UserError as exc:
            errors.add(f"--set {target}: the value {text!r} is not valid YAML "
                       f"({exc.diagnostics[0].message})", where)
            continue
        if isinstance(value, (Ref, Template)):
            errors.add(f"--set {target}: a value given on the command line cannot be a ${{}} reference",
                       where)
            continue
        loc = Loc(f"--set {target}={text}", 0, 0)
        if "." in target:
            params[target] = Value(value, loc)
        elif NAME.match(target):
            variables[target] = Value(value, loc)
        else:
            errors.add(f"--set {target!r}: not a variable name or BLOCK.PARAM", where)
    errors.raise_if_any()
    return variables, params


def load_graph(source: str | Path | dict, *, variables: dict | None = None,
               overrides: dict | None = None, profile: str | None = None,
               set_args: list | None = None, is_type=None,
               errors: Diagnostics | None = None) -> FlatGraph:
    """Read a graph file (or an in-memory graph mapping) into a FlatGraph.

    `set_args` are raw `--set` strings; `variables`/`overrides` the same already parsed.
    `is_type(name)` says whether a registered block type exists (for suggestions).
    Mistakes raise a UserError; given `errors`, those that still leave a graph to check (all
    but a missing rate, an unreadable file, …) are added there instead and the graph is
    returned, so that validation reports its own findings with them, all at once.
    """
    if set_args:
        v, o = parse_overrides(set_args)
        variables = {**(variables or {}), **v}
        overrides = {**(overrides or {}), **o}
    loader = _Loader(is_type)
    flat = loader.load_top(source, variables or {}, overrides or {}, profile)
    if errors is None or flat is None:
        loader.errors.sort(loader.files)
        loader.errors.raise_if_any()
    if errors is not None:
        errors.extend(loader.errors)
    return flat


class _Loader:
    def __init__(self, is_type):
        self.errors = Diagnostics()
        self.is_type = is_type or (lambda name: True)
        self.files: dict[str, str] = {}
        self.blocks: dict[str, FlatBlock] = {}
        self.wires: list[FlatWire] = []
        self.order = 0
        self.subsystem_ports: dict[str, tuple] = {}   # instance -> (ins, outs, loc, port locs)
        self.used_overrides: set[str] = set()
        self.failed: set[str] = set()     # blocks already reported and left out
        self.subsystem_params: dict[str, list] = {}   # instance -> its declared params
        self.dangling: list[Endpoint] = []

    # ------------------------------------------------------------------ the top file
    def load_top(self, source, variables: dict, overrides: dict, profile_arg) -> FlatGraph | None:
        """The flattened graph (None if there is none to check: errors are in self.errors)."""
        doc = self._read(source)
        data = doc.data
        if data is None:
            raise UserError(f"{doc.file} is empty: a graph file needs at least graph, rate and blocks",
                            loc=Loc(doc.file, 1, 1))
        if not isinstance(data, dict):
            raise UserError("a graph file must be a mapping of keys (graph, rate, blocks, wires, …)",
                            loc=doc.loc(()))
        core = ("graph", "rate", "blocks", "wires")
        if not any(k in TOP_KEYS or closest(k, core) for k in data):
            raise UserError(f"{doc.file} is not a graph file: it has none of the keys graph, rate, "
                            "blocks, wires", loc=doc.loc(()), allowed=one_of(TOP_KEYS),
                            hint="a file of name: value pairs is a profile: give it to a graph "
                                 "with 'profile:' or --profile")
        self._check_keys(doc, (), data, TOP_KEYS, "top-level key")
        data = _recover(doc, data)
        name = self._require(doc, data, "graph", str, "a name")
        rate = self._require(doc, data, "rate", (int, float), "a positive number [Hz]")
        if rate is not None and not 0 < rate < math.inf:
            self.errors.add(f"rate must be a positive number, got {rate}", doc.loc(("rate",)),
                            allowed="a positive number [Hz]")
            rate = None
        frame = data.get("frame")
        if frame is None:
            frame = max(1, int(round(rate / 1000))) if isinstance(rate, (int, float)) else 1
        elif isinstance(frame, bool) or not isinstance(frame, int) or frame < 1:
            self.errors.add(f"frame must be a whole number of samples ≥ 1, got {frame!r}",
                            doc.loc(("frame",)), allowed="an integer ≥ 1")
            frame = 1
        duration = data.get("duration")
        if duration is not None and (isinstance(duration, bool) or not isinstance(duration, (int, float))
                                     or not 0 < duration < math.inf):
            self.errors.add(f"duration must be a positive number of seconds, got {duration!r}",
                            doc.loc(("duration",)), allowed="a number > 0 [s]")
            duration = None
        live = self._live(doc, data)

        profile_file, profile_values = self._load_profile(doc, data, profile_arg)
        variables, overrides = _nested_variables(data, profile_values or {}, variables, overrides)
        top = Scope(dict(profile_values or {}), None, "profile", complete=profile_values is not None)
        run = Scope(dict(variables), top, "run options")
        # run on its own, a graph's declared params take their defaults (below profile and --set)
        top.parent = Scope({k: Value(self._resolve(v, doc.loc(("params", k)), run, ""),
                                     doc.loc(("params", k)))
                            for k, v in self._declared_params(doc).items() if v is not None},
                           None, "params")
        self.overrides = overrides
        self._expand(doc, data, prefix="", scope=run, stack=[(doc.file, None)])
        self._eliminate_virtual_ports()
        self._apply_overrides(overrides)
        nodes, node_locs = self._nodes(doc, data)
        if rate is None:
            return None
        resolved_vars = {k: v.value for k, v in {**(profile_values or {}), **variables}.items()}
        return FlatGraph(
            name=name if name is not None else Path(doc.file).stem, file=doc.file, rate=float(rate),
            frame=int(frame),
            duration=None if duration is None else float(duration), blocks=self.blocks,
            wires=self.wires, nodes=nodes, node_locs=node_locs, profile_file=profile_file,
            variables=resolved_vars, files=self.files, doc=str(data.get("doc") or ""),
            locs={k: doc.key_loc((k,)) for k in data},
            overrides=[f"{k}={v.value!r}" for k, v in {**variables, **overrides}.items()],
            dangling=self.dangling, live=live)

    def _read(self, source) -> Document:
        if isinstance(source, dict):
            import yaml
            text = yaml.safe_dump(_plain(source), sort_keys=False)
            doc = load_text(text, "<graph>")
            doc.data = _restore_arrays(doc.data, source)
            self.files["<graph>"] = text
            return doc
        doc = load_file(source, keep_going=True)
        self.errors.extend(doc.problems)
        self.files[str(source)] = Path(source).read_text(encoding="utf-8")
        return doc

    def _require(self, doc, data, key, types, allowed):
        if key not in data:
            self.errors.add(f"missing top-level key '{key}'", doc.loc(()), allowed=allowed)
            return None
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, types):
            self.errors.add(f"'{key}' must be {allowed}, got {value!r}", doc.loc((key,)), allowed=allowed)
            return None
        return value

    def _live(self, doc, data) -> dict | None:
        spec = data.get("live")
        if spec is None:
            return None
        if not isinstance(spec, dict):
            self.errors.add("'live' must be a mapping", doc.loc(("live",)),
                            allowed="{deadline_ms: MS, missing: hold | zeros, reconnect_s: S}")
            return None
        self._check_keys(doc, ("live",), spec, LIVE_KEYS, "live key")
        out = {}
        for key, low, closed, unit in (("deadline_ms", 0, False, "ms"), ("reconnect_s", 0, True, "s")):
            value = spec.get(key)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    (value >= low if closed else value > low) and value < math.inf):
                self.errors.add(f"live.{key} must be a number {'≥' if closed else '>'} {low} [{unit}], "
                                f"got {value!r}", doc.loc(("live", key)),
                                allowed=f"a number {'≥' if closed else '>'} {low} [{unit}]")
                continue
            out[key] = float(value)
        missing = spec.get("missing")
        if missing is not None:
            if missing not in ("hold", "zeros"):
                self.errors.add(f"live.missing must be hold or zeros, got {missing!r}",
                                doc.loc(("live", "missing")), allowed="hold, zeros",
                                hint="hold repeats an input's last sample, zeros feeds zeros")
            else:
                out["missing"] = missing
        return out

    def _check_keys(self, doc, path, data, allowed, what, block=None):
        for key in data:
            if key not in allowed:
                self.errors.add(f"unknown {what} '{key}'", doc.key_loc(path + (key,)), block=block,
                                allowed=one_of(allowed), hint=did_you_mean(key, allowed))

    def _load_profile(self, doc, data, profile_arg):
        """(file, {name: Value}); the values are None when the profile could not be read."""
        path = None
        if profile_arg:
            path = Path(profile_arg)
            where = Loc("--profile", 0, 0)
        elif data.get("profile") is not None:
            value = data["profile"]
            where = doc.loc(("profile",))
            if not isinstance(value, str):
                self.errors.add("profile must be a file name", where, allowed="a path to a YAML file")
                return None, None
            path = Path(doc.file).parent / value if doc.file != "<graph>" else Path(value)
        if path is None:
            return None, {}
        if not _is_file(path):
            self.errors.add(f"profile file not found: {path}", where,
                            allowed="a YAML file of name: value pairs")
            return str(path), None
        try:
            pdoc = load_file(path, keep_going=True)
        except UserError as exc:
            self.errors.extend(exc)
            return str(path), None
        self.errors.extend(pdoc.problems)
        self.files[str(path)] = Path(path).read_text(encoding="utf-8")
        if pdoc.data is None:
            return str(path), {}
        if not isinstance(pdoc.data, dict):
            self.errors.add("a profile must be a mapping of name: value", pdoc.loc(()),
                            allowed="name: value pairs, e.g. kp: 0.8")
            return str(path), None
        values = {}
        for key, value in pdoc.data.items():
            if _has_ref(value):
                self.errors.add(f"profile value '{key}' refers to a ${{name}}; profile values are "
                                "plain values", pdoc.loc((key,)), allowed="a number, text or list")
                value = UNRESOLVED
            values[key] = Value(value, pdoc.loc((key,)))
        return str(path), values

    # --------------------------------------------------------------- expansion
    def _expand(self, doc: Document, data: dict, prefix: str, scope: Scope, stack: list):
        blocks = data.get("blocks")
        if blocks is None:
            if not prefix:
                self.errors.add("missing top-level key 'blocks'", doc.loc(()),
                                allowed="a mapping of block name: {type: …, parameters}")
            blocks = {}
        elif not isinstance(blocks, dict):
            self.errors.add("'blocks' must be a mapping of name: {type: …, parameters}",
                            doc.loc(("blocks",)), allowed="one NAME: {type: TYPE, PARAM: VALUE} per block")
            blocks = {}
        ports_in, ports_out = self._port_names(doc, data)
        local_names = set(blocks) | set(ports_in) | set(ports_out)
        for port in set(ports_in) & set(blocks) | set(ports_out) & set(blocks):
            self.errors.add(f"'{port}' is both a port of this subsystem and a block",
                            doc.key_loc(("blocks", port)), hint="rename the block or the port")
        for bname, spec in blocks.items():
            path = ("blocks", bname)
            if not NAME.match(str(bname)):
                self.errors.add(f"block name '{bname}' is not a valid name", doc.key_loc(path),
                                allowed="letters, digits and _, not starting with a digit")
                self.failed.add(prefix + str(bname))
                continue
            if not isinstance(spec, dict):
                self.errors.add(f"block '{bname}' must be a mapping like {{type: gain, gain: 2}}",
                                doc.loc(path), block=prefix + str(bname),
                                allowed="{type: TYPE, PARAM: VALUE, …}")
                self.failed.add(prefix + str(bname))
                continue
            if not self._block(doc, path, prefix + bname, spec, scope, stack):
                self.failed.add(prefix + bname)
        self._wires(doc, data, prefix, local_names, set(ports_in), set(ports_out))

    def _port_names(self, doc, data):
        names = {}
        for key in ("inputs", "outputs"):
            value = data.get(key) or []
            if isinstance(value, dict):
                value = list(value)
            if not isinstance(value, list) or not all(isinstance(v, str) and NAME.match(v) for v in value):
                self.errors.add(f"'{key}' must be a list of port names", doc.loc((key,)),
                                allowed=f"{key}: [NAME, …] (letters, digits and _)")
                value = []
            names[key] = value
        return names["inputs"], names["outputs"]

    def _block(self, doc, path, name, spec, scope, stack) -> bool:
        """Add one block (or expand a subsystem); False if it is left out (reported)."""
        btype = spec.get("type")
        key_loc = doc.key_loc(path)
        if btype is None:
            misspelt = [k for k in spec if did_you_mean(k, ["type"])]
            self.errors.add(f"block '{name}' has no type",
                            doc.key_loc(path + (misspelt[0],)) if misspelt else key_loc, block=name,
                            allowed="type: a registered block type, or a graph file (subsystem)",
                            hint=did_you_mean(misspelt[0], ["type"]) if misspelt else None)
            return False
        btype = self._resolve(btype, doc.loc(path + ("type",)), scope, name)
        if btype is UNRESOLVED:
            return False
        if not isinstance(btype, str):
            self.errors.add(f"the type of block '{name}' must be a name, got {btype!r}",
                            doc.loc(path + ("type",)), block=name,
                            allowed="a registered block type (rehabflow blocks) or a graph file (.yaml)")
            return False
        if btype.endswith(SUBSYSTEM_SUFFIXES):
            return self._subsystem(doc, path, name, btype, spec, scope, stack)
        fb = FlatBlock(name=name, type=btype, type_loc=doc.loc(path + ("type",)), loc=key_loc,
                       doc=str(spec.get("doc") or ""), order=self.order)
        self.order += 1
        for key, raw in spec.items():
            if key in ("type", "doc"):
                continue
            value = self._value(raw, doc.loc(path + (key,)), scope, name)
            if key == "rate":
                fb.rate = value
            else:
                fb.params[key] = value
                fb.key_locs[key] = doc.key_loc(path + (key,))
        if name in self.blocks:
            self.errors.add(f"duplicate block name '{name}'", key_loc, block=name)
        self.blocks[name] = fb
        return True

    def _subsystem(self, doc, path, name, btype, spec, scope, stack) -> bool:
        type_loc = doc.loc(path + ("type",))
        base = Path(doc.file).parent if doc.file != "<graph>" else Path(".")
        file = base / btype
        if not _is_file(file):
            self.errors.add(f"subsystem file not found: {file}", type_loc, block=name,
                            allowed="a graph file path relative to " + (str(base) or "."))
            return False
        key = str(file.resolve())
        if key in [str(Path(f).resolve()) for f, _ in stack if f != "<graph>"]:
            cycle = " → ".join(Path(f).name for f, _ in stack + [(str(file), None)])
            self.errors.add(f"subsystem include cycle: {cycle}", type_loc, block=name,
                            notes=[f"{Path(f).name} is included at {at}" for f, at in stack[1:]],
                            hint="a subsystem cannot contain itself, directly or indirectly")
            return False
        try:
            sub = load_file(file, keep_going=True)
        except UserError as exc:
            self.errors.extend(exc)
            return False
        self.errors.extend(sub.problems)
        self.files[str(file)] = Path(file).read_text(encoding="utf-8")
        if not isinstance(sub.data, dict):
            self.errors.add(f"subsystem file {file} must be a graph mapping", sub.loc(()), block=name,
                            allowed="a graph file with blocks, wires, params, inputs and outputs")
            return False
        self._check_keys(sub, (), sub.data, TOP_KEYS, "top-level key")
        sub.data = _recover(sub, sub.data)
        declared = self._declared_params(sub)
        given = {k: v for k, v in spec.items() if k not in ("type", "doc")}
        for key in given:
            if key not in declared:
                self.errors.add(f"unknown parameter '{key}' of subsystem {btype}", doc.key_loc(path + (key,)),
                                block=name, allowed=one_of(declared) if declared else "(it declares none)",
                                hint=did_you_mean(key, declared))
        values = {}
        for pname, default in declared.items():
            target = f"{name}.{pname}"
            if target in self.overrides:
                values[pname] = self.overrides[target]
                self.used_overrides.add(target)
            elif pname in given:
                values[pname] = self._value(given[pname], doc.loc(path + (pname,)), scope, name)
            elif default is None:
                self.errors.add(f"subsystem parameter '{pname}' of '{name}' has no value",
                                doc.key_loc(path), block=name, allowed=f"{pname}: VALUE in the block",
                                hint=f"give it in the block: {{type: {btype}, {pname}: VALUE}}")
                values[pname] = Value(UNRESOLVED, sub.loc(("params", pname)))
            else:
                values[pname] = self._value(default, sub.loc(("params", pname)), scope, name)
        self.subsystem_params[name] = list(declared)
        sub_scope = Scope(values, _root(scope), f"subsystem {name}")
        ins, outs = self._port_names(sub, sub.data)
        port_locs = {p: sub.loc((key, i)) for key, ports in (("inputs", ins), ("outputs", outs))
                     for i, p in enumerate(ports)}
        self.subsystem_ports[name] = (ins, outs, doc.key_loc(path), port_locs)
        self._expand(sub, sub.data, prefix=name + ".", scope=sub_scope,
                     stack=stack + [(str(file), type_loc)])
        return True

    def _declared_params(self, doc) -> dict:
        """A graph's `params:` (name: default), as declared for use as a subsystem."""
        declared = doc.data.get("params") or {}
        if not isinstance(declared, dict):
            self.errors.add("'params' must be a mapping of name: default", doc.loc(("params",)),
                            allowed="e.g. params: {gain: 1.0, cutoff: 20.0}")
            return {}
        for pname in declared:
            if not NAME.match(str(pname)):
                self.errors.add(f"parameter name '{pname}' is not a valid name",
                                doc.key_loc(("params", pname)),
                                allowed="letters, digits and _, not starting with a digit")
        return declared

    # --------------------------------------------------------------------- wires
    def _wires(self, doc, data, prefix, local_names, ports_in, ports_out):
        wires = data.get("wires") or []
        if not isinstance(wires, list):
            self.errors.add("'wires' must be a list of chains like 'a -> b -> c.in2'", doc.loc(("wires",)),
                            allowed="a list: - a -> b.in2 -> c")
            return
        for i, chain in enumerate(wires):
            loc = doc.loc(("wires", i))
            if not isinstance(chain, str):
                self.errors.add("a wire must be a chain like 'a -> b.port -> c'", loc,
                                allowed="a line of text: a -> b, a.port -> b.port, a -> b.in2 -> c")
                continue
            elements = [e.strip() for e in chain.split("->")]
            if len(elements) < 2 or any(not e for e in elements):
                self.errors.add(f"wire '{chain}' needs at least two ends joined by '->'", loc,
                                allowed="a -> b, a.port -> b.port, a -> b.in2 -> c")
                continue
            ends = []   # per element: (as destination, as source), None where it is bad
            offset = 0
            for j, element in enumerate(elements):
                start = chain.index(element, offset)
                offset = start + len(element)
                eloc = Loc(loc.file, loc.line, loc.col + start + (1 if doc.file != "<graph>" and
                                                                   _quoted(doc, loc) else 0),
                           len(element))
                block, _, port = element.partition(".")
                if prefix + block in self.failed:
                    ends.append(None)     # the block itself is reported
                    continue
                if not NAME.match(block) or (port and not NAME.match(port)):
                    self.errors.add(f"'{element}' is not a block or block.port", eloc,
                                    allowed="NAME or NAME.PORT")
                    ends.append(None)
                    continue
                if block not in local_names:
                    self.errors.add(f"wire refers to unknown block '{block}'", eloc,
                                    allowed=one_of(local_names), hint=did_you_mean(block, local_names))
                    meant = closest(block, local_names)
                    if meant is not None and j > 0:   # the wire was probably meant for it
                        self.dangling.extend(self._inputs_of(prefix, meant, ports_out, eloc))
                    ends.append(None)
                    continue
                middle = 0 < j < len(elements) - 1
                ends.append(self._endpoint(prefix, block, port or None, eloc, middle,
                                           ports_in, ports_out, j, len(elements)))
            for a, b in zip(ends, ends[1:]):
                src = a[1] if a is not None else None
                dst = b[0] if b is not None else None
                if src is not None and dst is not None:
                    self.wires.append(FlatWire(src, dst))
                elif dst is not None:
                    self.dangling.append(dst)

    def _inputs_of(self, prefix, name, ports_out, loc) -> list[Endpoint]:
        """Every input of a chain element, as the endpoints a wire to it would reach."""
        if name in ports_out:
            return [Endpoint(prefix.rstrip("."), name, loc, virtual=True)]
        if prefix + name in self.subsystem_ports:
            return [Endpoint(prefix + name, p, loc, virtual=True)
                    for p in self.subsystem_ports[prefix + name][0]]
        return [Endpoint(prefix + name, None, loc)]

    def _endpoint(self, prefix, block, port, loc, middle, ports_in, ports_out, j, n):
        """A chain element as (destination, source): how it receives from the element before
        it and sends to the one after it (either None where the element cannot do that)."""
        if block in ports_in or block in ports_out:
            # this subsystem's own Inport / Outport, used like a block in its wires
            if port:
                self.errors.add(f"'{block}' is a port of this subsystem; write just '{block}'", loc,
                                allowed=block)
                return None
            if block in ports_in and j != 0:
                self.errors.add(f"subsystem input '{block}' can only start a chain", loc,
                                allowed=f"{block} -> …")
                return None
            if block in ports_out and j != n - 1:
                self.errors.add(f"subsystem output '{block}' can only end a chain", loc,
                                allowed=f"… -> {block}")
                return None
            ep = Endpoint(prefix.rstrip("."), block, loc, virtual=True)
            return ep, ep
        full = prefix + block
        if full in self.subsystem_ports:
            return self._subsystem_endpoint(full, port, loc, j, n)
        ep = Endpoint(full, port, loc, middle=middle and port is not None)
        return ep, ep

    def _subsystem_endpoint(self, block, port, loc, j, n):
        """A subsystem instance in a chain: like a block, its port is an input when it receives,
        an output when it sends; unnamed means its only input or output."""
        ins, outs, _, _ = self.subsystem_ports[block]
        if port and port not in ins and port not in outs:
            self.errors.add(f"subsystem '{block}' has no port '{port}'", loc, block=block, port=port,
                            allowed=one_of(ins + outs), hint=did_you_mean(port, ins + outs))
            return None
        receives, sends = j > 0, j < n - 1
        if port in ins and not receives:
            self.errors.add(f"'{block}.{port}' is an input: it cannot start a chain", loc, block=block,
                            port=port, allowed=one_of(outs) + " (outputs)")
            return None
        if port in outs and not sends:
            self.errors.add(f"'{block}.{port}' is an output: it cannot end a chain", loc, block=block,
                            port=port, allowed=one_of(ins) + " (inputs)")
            return None
        dst = (port if port in ins else self._sole(block, ins, "input", loc)) if receives else None
        src = (port if port in outs else self._sole(block, outs, "output", loc)) if sends else None
        make = lambda p: Endpoint(block, p, loc, virtual=True) if p is not None else None
        return make(dst), make(src)

    def _sole(self, block, names, what, loc):
        if len(names) == 1:
            return names[0]
        if not names:
            self.errors.add(f"subsystem '{block}' has no {what}s", loc, block=block,
                            hint=f"its file declares no {what}s: list them under '{what}s:'")
        else:
            self.errors.add(f"subsystem '{block}' has several {what}s; name one", loc, block=block,
                            allowed=one_of(f"{block}.{n}" for n in names))
        return None

    def _eliminate_virtual_ports(self):
        """Replace each subsystem port by direct wires from its driver to its destinations."""
        dangling = {(e.block, e.port) for e in self.dangling if e.virtual}
        while True:
            virtual = next((e for w in self.wires for e in (w.src, w.dst) if e.virtual), None)
            if virtual is None:
                break
            key = (virtual.block, virtual.port)
            incoming = [w for w in self.wires if w.dst.virtual and (w.dst.block, w.dst.port) == key]
            outgoing = [w for w in self.wires if w.src.virtual and (w.src.block, w.src.port) == key]
            rest = [w for w in self.wires if w not in incoming and w not in outgoing]
            if len(incoming) > 1:
                self.errors.add(f"{self._port_title(*key)} is driven {len(incoming)} times",
                                incoming[1].dst.loc, block=virtual.block or None, port=virtual.port,
                                notes=[f"also driven at {incoming[0].dst.loc}"],
                                hint="a port has exactly one driver; use a sum to combine signals")
            if incoming:
                for w in outgoing:
                    rest.append(FlatWire(incoming[0].src, w.dst))
            elif key in dangling:      # its driver is already reported
                self.dangling.extend(w.dst for w in outgoing)
            elif outgoing:
                self._undriven_port(key, outgoing[0].src.loc)
                self.dangling.extend(w.dst for w in outgoing)   # no second error inside
            self.wires = rest
        self.dangling = [e for e in self.dangling if not e.virtual]

    def _port_title(self, instance: str, port: str) -> str:
        if instance not in self.subsystem_ports:
            return f"input '{port}' of this graph"
        kind = "input" if port in self.subsystem_ports[instance][0] else "output"
        return f"{kind} '{instance}.{port}' of subsystem"

    def _undriven_port(self, key, used_at: Loc):
        instance, port = key
        if instance not in self.subsystem_ports:
            # a graph with inputs: run on its own; only an including graph can feed them
            self.errors.add(f"input '{port}' of this graph is not connected: a graph with "
                            "inputs: is a subsystem, used as the type of a block", used_at,
                            hint="run a graph that includes it, or replace the input by a source block")
            return
        ins, _, instance_loc, port_locs = self.subsystem_ports[instance]
        if port in ins:
            self.errors.add(f"input '{instance}.{port}' of subsystem is not connected", instance_loc,
                            block=instance, port=port,
                            hint=f"wire a signal to it: 'SOURCE -> {instance}.{port}'")
        else:
            self.errors.add(f"output '{instance}.{port}' of subsystem is not driven inside it",
                            port_locs.get(port, used_at), block=instance, port=port,
                            notes=[f"used at {used_at}"],
                            hint=f"wire a signal to it in the subsystem: 'BLOCK -> {port}'")

    # ------------------------------------------------------------ overrides, nodes
    def _apply_overrides(self, overrides: dict):
        for target, value in overrides.items():
            if target in self.used_overrides:
                continue
            bname, _, pname = target.rpartition(".")
            if bname in self.failed:
                continue      # the block is reported already
            if bname in self.subsystem_params:
                declared = self.subsystem_params[bname]
                self.errors.add(f"--set {target}: subsystem '{bname}' has no parameter '{pname}'",
                                value.loc, block=bname, allowed=one_of(declared) if declared else
                                "(it declares none)", hint=did_you_mean(pname, declared))
                continue
            if bname not in self.blocks:
                self.errors.add(f"--set {target}: no block named '{bname}'", value.loc,
                                allowed=one_of(self.blocks), hint=did_you_mean(bname, self.blocks))
                continue
            block = self.blocks[bname]
            if pname == "rate":
                block.rate = value
            elif pname in ("type", "doc"):
                self.errors.add(f"--set {target}: '{pname}' cannot be overridden", value.loc)
            else:
                block.params[pname] = value
                block.key_locs[pname] = value.loc

    def _nodes(self, doc, data):
        spec = data.get("nodes")
        if spec is None:
            return None, {}
        if not isinstance(spec, dict) or not spec:
            self.errors.add("'nodes' must be a mapping of node name: [block, …]", doc.loc(("nodes",)),
                            allowed="one NODE: [block, …] per node")
            return None, {}
        owner: dict[str, str] = {}
        meant = set()     # blocks a misspelt member probably stands for
        nodes, locs = {}, {}
        for node, members in spec.items():
            locs[node] = doc.key_loc(("nodes", node))
            if not NAME.match(str(node)):
                self.errors.add(f"node name '{node}' is not a valid name", locs[node],
                                allowed="letters, digits and _, not starting with a digit")
            if not isinstance(members, list):
                self.errors.add(f"node '{node}' must list its blocks: {node}: [a, b]",
                                doc.loc(("nodes", node)), allowed=f"{node}: [block, …]")
                continue
            nodes[node] = []
            for i, member in enumerate(members):
                mloc = doc.loc(("nodes", node, i))
                if not isinstance(member, str):
                    self.errors.add(f"node '{node}' must list block names, got {member!r}", mloc,
                                    allowed=one_of(_top_names(self.blocks)))
                    continue
                if member in self.failed:
                    continue      # the block is reported already
                inner = [b for b in self.blocks if b == member or b.startswith(f"{member}.")]
                if not inner:
                    self.errors.add(f"node '{node}' lists unknown block '{member}'", mloc,
                                    allowed=one_of(_top_names(self.blocks)),
                                    hint=did_you_mean(member, _top_names(self.blocks)))
                    meant.add(closest(member, _top_names(self.blocks)))
                    continue
                for b in inner:
                    if b in owner:
                        twice = (f"block '{b}' is listed twice in node '{node}'" if owner[b] == node
                                 else f"block '{b}' is in two nodes: '{owner[b]}' and '{node}'")
                        self.errors.add(twice, mloc, block=b, hint="each block runs in exactly one node")
                        break
                    owner[b] = node
                    nodes[node].append(b)
        missing = [b for b in self.blocks if b not in owner and b.split(".")[0] not in meant]
        for b in _collapse_instances(missing, self.blocks):
            self.errors.add(f"block '{b}' is in no node", doc.key_loc(("nodes",)), block=b,
                            allowed=one_of(nodes),
                            hint="when 'nodes' is given, list every block in one of them")
        return nodes, locs

    # ----------------------------------------------------------------- references
    def _value(self, raw, loc: Loc, scope: Scope, block: str) -> Value:
        """A value as written at loc, resolved. A whole `${name}` takes the place where its
        value is written (the profile's line, the instance's parameter): that is where a
        wrong value is fixed; the reference's own place is kept as used_at."""
        value = self._resolve(raw, loc, scope, block)
        if not isinstance(raw, (Ref, Template)):
            return Value(value, loc)
        found = scope.lookup(raw.name) if isinstance(raw, Ref) else None
        if found is None or value is UNRESOLVED:
            return Value(value, loc, str(raw))
        if found.loc.line < 1:      # from the command line: say so, point at the reference
            return Value(value, loc, f"{raw} = {found.loc.file}")
        return Value(value, found.loc, str(raw), used_at=loc)

    def _resolve(self, raw, loc: Loc, scope: Scope, block: str):
        if isinstance(raw, Ref):
            found = scope.lookup(raw.name)
            if found is not None:
                return found.value
            if scope.is_complete():   # else the profile is unreadable, and that is reported
                names = scope.names()
                self.errors.add(f"unresolved reference ${{{raw.name}}}", loc, block=block,
                                allowed=("names from the profile, subsystem params or --set: "
                                         + one_of(names)) if names else
                                "define it in the profile file, the subsystem's params, or --set NAME=VALUE",
                                hint=did_you_mean(raw.name, names))
            return UNRESOLVED
        if isinstance(raw, Template):
            parts = [self._resolve(part, loc, scope, block) if isinstance(part, Ref) else part
                     for part in raw.parts]
            return UNRESOLVED if UNRESOLVED in parts else "".join(map(str, parts))
        if isinstance(raw, list):
            items = [self._resolve(x, loc, scope, block) for x in raw]
            return UNRESOLVED if any(_has_unresolved(x) for x in items) else items
        if isinstance(raw, dict):
            items = {k: self._resolve(v, loc, scope, block) for k, v in raw.items()}
            return UNRESOLVED if any(_has_unresolved(x) for x in items.values()) else items
        return raw


def _dotted(name: str, value) -> list[str]:
    """name, and name.key… for every key of a mapping value, recursively."""
    out = [name]
    if isinstance(value, dict):
        for key, inner in value.items():
            out.extend(_dotted(f"{name}.{key}", inner))
    return out


def _has_unresolved(value) -> bool:
    if value is UNRESOLVED:
        return True
    if isinstance(value, list):
        return any(_has_unresolved(x) for x in value)
    if isinstance(value, dict):
        return any(_has_unresolved(x) for x in value.values())
    return False


def _has_ref(value) -> bool:
    if isinstance(value, (Ref, Template)):
        return True
    if isinstance(value, list):
        return any(_has_ref(x) for x in value)
    if isinstance(value, dict):
        return any(_has_ref(x) for x in value.values())
    return False


def _is_file(path: Path) -> bool:
    """Whether path names a readable file (a name the OS refuses, too long or with a NUL
    character, names none)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def _recover(doc: Document, data: dict) -> dict:
    """The top level of a graph with each misspelt key (reported as unknown) read as the key
    it resembles, so that its contents are checked too, as a compiler recovers from a typo."""
    out = dict(data)
    for key in data:
        meant = closest(key, TOP_KEYS) if key not in TOP_KEYS else None
        if meant is None or meant in out:
            continue
        out[meant] = out.pop(key)
        for table in (doc.value_locs, doc.key_locs):
            for path in [p for p in table if p[:1] == (key,)]:
                table[(meant,) + path[1:]] = table[path]
    return out


def _nested_variables(data, profile_values: dict, variables: dict, overrides: dict):
    """`--set reach.trial_length=8` where `reach` is a (mapping) profile value and no block of
    the graph: a nested variable, not a block parameter."""
    blocks = data.get("blocks") if isinstance(data.get("blocks"), dict) else {}
    variables, overrides = dict(variables), dict(overrides)
    for target in list(overrides):
        head, _, rest = target.partition(".")
        base = variables.get(head) or profile_values.get(head)
        if head in blocks or base is None or not isinstance(base.value, dict):
            continue
        value = overrides.pop(target)
        tree = copy.deepcopy(base.value)
        node = tree
        *parents, leaf = rest.split(".")
        for part in parents:
            node = node.setdefault(part, {}) if isinstance(node.get(part, {}), dict) else {}
        node[leaf] = value.value
        variables[head] = Value(tree, value.loc)
    return variables, overrides


def _root(scope: Scope) -> Scope:
    """The run-options scope (subsystems see their own params, then the run and profile values)."""
    while scope.label.startswith("subsystem") and scope.parent is not None:
        scope = scope.parent
    return scope


def _collapse_instances(names: list, blocks) -> list[str]:
    """Names with every block of a subsystem instance given as the instance, once."""
    out = []
    for name in names:
        top = name.split(".")[0]
        whole = all(b in names for b in blocks if b.startswith(top + "."))
        shown = top if "." in name and whole else name
        if shown not in out:
            out.append(shown)
    return out


def _top_names(blocks) -> list[str]:
    return sorted({b.split(".")[0] for b in blocks})


def _quoted(doc: Document, loc: Loc) -> bool:
    from .errors import _source_cache
    lines = _source_cache.get(doc.file) or []
    if 0 < loc.line <= len(lines):
        text = lines[loc.line - 1]
        return loc.col - 1 < len(text) and text[loc.col - 1] in "'\""
    return False


def _restore_arrays(loaded, original):
    """The loaded copy of an in-memory graph, with its numpy arrays put back."""
    import numpy as np
    if isinstance(original, np.ndarray):
        return original
    if isinstance(original, dict) and isinstance(loaded, dict):
        return {k: _restore_arrays(loaded.get(str(k)), v) for k, v in original.items()}
    if isinstance(original, (list, tuple)) and isinstance(loaded, list) and len(loaded) == len(original):
        return [_restore_arrays(a, b) for a, b in zip(loaded, original)]
    return loaded


def _plain(value):
    """A YAML-dumpable copy of an in-memory graph (arrays as lists)."""
    import numpy as np
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return f"<array {value.shape}>"
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (Ref, Template)):
        return str(value)
    return value
