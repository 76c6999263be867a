"""`load_graph`: a graph file (or an in-memory graph mapping) read into a FlatGraph.

The steps, in order, each in its own module and all adding to one `Assembly`: the top file
read and its own settings checked (here: graph, rate, frame, duration; `live`); its `profile`;
its blocks and subsystems expanded (`subsystems`) with their `wires`; the subsystem ports
eliminated (`subsystem_ports`); the `--set` block parameters applied (`overrides`); its
`nodes`; its `views`. Every mistake that still leaves a graph to check is collected, to be reported at once.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import Diagnostics, Loc, UserError, closest, one_of
from .assembly import Assembly
from .files import read_document
from .flat import FlatGraph, Value
from .inmemory import read_mapping
from .live import read_live
from .nodes import read_nodes
from .overrides import apply_overrides, nested_variables, parse_overrides
from .profile import load_profile
from .references import Scope, resolve
from .subsystems import expand_graph
from .subsystem_ports import eliminate_subsystem_ports
from .syntax import TOP_KEYS
from .toplevel import checked_top_level, declared_params
from .views import read_views
from .yamlsource import Document


def load_graph(source: str | Path | dict, *, variables: dict | None = None,
               overrides: dict | None = None, profile: str | None = None,
               set_args: list | None = None, is_type=None,
               errors: Diagnostics | None = None) -> FlatGraph:
    """Read a graph file (or an in-memory graph mapping) into a FlatGraph.

    `set_args` are raw `--set` strings; `variables`/`overrides` the same already parsed.
    `is_type(name)` says whether a registered block type exists; it is accepted for
    suggestions but not consulted yet (a type is checked by validation).
    Mistakes raise a UserError; given `errors`, those that still leave a graph to check (all
    but a missing rate, an unreadable file, …) are added there instead and the graph is
    returned, so that validation reports its own findings with them, all at once.
    """
    if set_args:
        set_variables, set_params = parse_overrides(set_args)
        variables = {**(variables or {}), **set_variables}
        overrides = {**(overrides or {}), **set_params}
    assembly = Assembly()
    flat = _load_top(assembly, source, variables or {}, overrides or {}, profile)
    if errors is None or flat is None:
        assembly.errors.sort(assembly.files)
        assembly.errors.raise_if_any()
    if errors is not None:
        errors.extend(assembly.errors)
    return flat


@dataclass(frozen=True)
class _Settings:
    """The top file's own settings, checked: None where a wrong or missing one is reported."""

    name: str | None
    rate: int | float | None
    frame: int
    duration: int | float | None
    live: dict | None


def _load_top(assembly: Assembly, source, variables: dict, overrides: dict, profile_arg) -> FlatGraph | None:
    """The flattened graph (None if there is none to check: the errors are in assembly.errors)."""
    doc = read_mapping(assembly, source) if isinstance(source, dict) else read_document(assembly, source)
    data = _graph_mapping(assembly.errors, doc)
    settings = _settings(assembly.errors, doc, data)
    profile_file, profile_values = load_profile(assembly, doc, data, profile_arg)
    variables, assembly.overrides = nested_variables(data, profile_values or {}, variables, overrides)
    scope = _run_options(assembly.errors, doc, profile_values, variables)
    expand_graph(assembly, doc, data, prefix="", scope=scope, stack=[(doc.file, None)])
    eliminate_subsystem_ports(assembly)
    apply_overrides(assembly)
    nodes, node_locs = read_nodes(assembly, doc, data)
    views = read_views(assembly, doc, data)
    if settings.rate is None:
        return None
    applied = {**variables, **assembly.overrides}
    return FlatGraph(
        name=settings.name if settings.name is not None else Path(doc.file).stem, file=doc.file,
        rate=float(settings.rate), frame=int(settings.frame),
        duration=None if settings.duration is None else float(settings.duration),
        blocks=assembly.blocks, wires=assembly.wires, nodes=nodes, node_locs=node_locs,
        profile_file=profile_file,
        variables={name: value.value for name, value in {**(profile_values or {}), **variables}.items()},
        files=assembly.files, doc=str(data.get("doc") or ""),
        locs={key: doc.key_loc((key,)) for key in data},
        overrides=[f"{target}={value.value!r}" for target, value in applied.items()],
        dangling=assembly.dangling, live=settings.live, views=views,
        subsystems=dict(assembly.subsystem_ports))


def _graph_mapping(errors: Diagnostics, doc: Document) -> dict:
    """The top level of the graph file, checked; a file that is no graph at all raises."""
    data = doc.data
    if data is None:
        raise UserError(f"{doc.file} is empty: a graph file needs at least graph, rate and blocks",
                        loc=Loc(doc.file, 1, 1))
    if not isinstance(data, dict):
        raise UserError("a graph file must be a mapping of keys (graph, rate, blocks, wires, …)",
                        loc=doc.loc(()))
    core = ("graph", "rate", "blocks", "wires")
    if not any(key in TOP_KEYS or closest(key, core) for key in data):
        raise UserError(f"{doc.file} is not a graph file: it has none of the keys graph, rate, "
                        "blocks, wires", loc=doc.loc(()), allowed=one_of(TOP_KEYS),
                        hint="a file of name: value pairs is a profile: give it to a graph "
                             "with 'profile:' or --profile")
    return checked_top_level(errors, doc, data)


def _settings(errors: Diagnostics, doc: Document, data: dict) -> _Settings:
    """The graph's name, rate, frame, duration and live: as written, checked."""
    name = _required(errors, doc, data, "graph", str, "a name")
    rate = _required(errors, doc, data, "rate", (int, float), "a positive number [Hz]")
    if rate is not None and not 0 < rate < math.inf:
        errors.add(f"rate must be a positive number, got {rate}", doc.loc(("rate",)),
                   allowed="a positive number [Hz]")
        rate = None
    return _Settings(name, rate, _frame(errors, doc, data, rate), _duration(errors, doc, data),
                     read_live(errors, doc, data))


def _required(errors: Diagnostics, doc: Document, data: dict, key: str, types, allowed: str):
    """The value of a top-level key that must be given, of these types (None if not: reported)."""
    if key not in data:
        errors.add(f"missing top-level key '{key}'", doc.loc(()), allowed=allowed)
        return None
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, types):
        errors.add(f"'{key}' must be {allowed}, got {value!r}", doc.loc((key,)), allowed=allowed)
        return None
    return value


def _frame(errors: Diagnostics, doc: Document, data: dict, rate) -> int:
    """Samples per frame: as given, else about one frame a millisecond."""
    frame = data.get("frame")
    if frame is None:
        return max(1, int(round(rate / 1000))) if isinstance(rate, (int, float)) else 1
    if isinstance(frame, bool) or not isinstance(frame, int) or frame < 1:
        errors.add(f"frame must be a whole number of samples ≥ 1, got {frame!r}",
                   doc.loc(("frame",)), allowed="an integer ≥ 1")
        return 1
    return frame


def _duration(errors: Diagnostics, doc: Document, data: dict):
    """How long a run lasts [s], if the graph says."""
    duration = data.get("duration")
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, (int, float))
                                 or not 0 < duration < math.inf):
        errors.add(f"duration must be a positive number of seconds, got {duration!r}",
                   doc.loc(("duration",)), allowed="a number > 0 [s]")
        return None
    return duration


def _run_options(errors: Diagnostics, doc: Document, profile_values: dict | None,
                 variables: dict) -> Scope:
    """The scope of the top graph's references: the run options (--set), then the profile,
    then the graph's own declared params."""
    profile_scope = Scope(dict(profile_values or {}), None, "profile", complete=profile_values is not None)
    run_scope = Scope(dict(variables), profile_scope, "run options")
    # run on its own, a graph's declared params take their defaults (below profile and --set);
    # they are resolved before they are in scope, so a default cannot refer to another
    defaults = {}
    for name, default in declared_params(errors, doc).items():
        if default is not None:
            loc = doc.loc(("params", name))
            defaults[name] = Value(resolve(errors, default, loc, run_scope, ""), loc)
    profile_scope.parent = Scope(defaults, None, "params")
    return run_scope
