"""A JSON Schema of the graph file format, generated from the block registry.

Editors (VS Code's YAML extension, for one) use it to complete block types and parameters and to
flag unknown keys as you type: `# yaml-language-server: $schema=rehabflow.schema.json`.
Every parameter also accepts a `${name}` reference.
"""
from __future__ import annotations

import math

from .block import Param
from .graph import TOP_KEYS
from .graph.live import CHOICES as LIVE_CHOICES
from .graph.syntax import PLOT_KINDS
from .registry import load_library

REF = {"type": "string", "pattern": r"^\$\{[^{}]+\}$", "description": "a ${name} reference"}


def _param_schema(p: Param) -> dict:
    desc = p.doc + (f" [{p.unit}]" if p.unit else "")
    integer = p.kind in ("int", "int_vector")
    number = {"type": "integer" if integer else "number"}
    if integer:   # what an int64 array holds
        number.update(minimum=-2 ** 63, maximum=2 ** 63 - 1)
    interval = p.interval
    if interval is not None:
        if not math.isinf(interval.lo):
            number.pop("minimum", None)
            number["minimum" if interval.lo_closed else "exclusiveMinimum"] = interval.lo
        if not math.isinf(interval.hi):
            number.pop("maximum", None)
            number["maximum" if interval.hi_closed else "exclusiveMaximum"] = interval.hi
    kind = p.kind
    element = {"anyOf": [number, REF]}      # inside a list, each element may be a ${name} too
    if kind in ("float", "int"):
        body = number
    elif kind in ("vector", "int_vector"):
        body = {"anyOf": [number, {"type": "array", "items": element, "minItems": 1}]}
    elif kind == "matrix":
        # a number, a list (one column) or a list of rows; that rows have equal lengths is
        # checked at load time (a JSON Schema cannot say it)
        row = {"type": "array", "items": element, "minItems": 1}
        body = {"anyOf": [number, {"type": "array", "minItems": 1,
                                   "items": {"anyOf": [number, REF, row]}}]}
    elif kind == "bool":
        body = {"type": "boolean"}
    elif kind == "choice":
        body = {"enum": list(p.choices)}
    elif kind == "string":
        body = {"type": "string"}
    else:
        body = {}
    out = {"anyOf": [body, REF]} if body else {}
    if desc:
        out["description"] = desc.strip()
    if not p.required and p.default is not None and not hasattr(p.default, "shape"):
        out["default"] = p.default
    return out


def graph_schema() -> dict:
    types = load_library()
    variants = []
    for name, cls in sorted(types.items()):
        props = {"type": {"const": name}, "rate": {"anyOf": [{"type": "number", "exclusiveMinimum": 0}, REF]},
                 "doc": {"type": "string"}}
        for p in cls.params:
            props[p.name] = _param_schema(p)
        variants.append({
            "if": {"properties": {"type": {"const": name}}, "required": ["type"]},
            "then": {"properties": props, "additionalProperties": False,
                     "required": ["type"] + [p.name for p in cls.params if p.required],
                     "description": cls.summary()},
        })
    subsystem = {
        "if": {"properties": {"type": {"type": "string", "pattern": r"\.ya?ml$"}}, "required": ["type"]},
        "then": {"description": "a subsystem: another graph file, with its declared params"},
    }
    block = {
        "type": "object",
        "required": ["type"],
        "properties": {"type": {"anyOf": [{"enum": sorted(types)},
                                          {"type": "string", "pattern": r"\.ya?ml$"}, REF],
                                "description": "a block type (rehabflow blocks) or a graph file"}},
        "allOf": variants + [subsystem],
    }
    name = {"type": "string", "pattern": r"^[A-Za-z_][A-Za-z0-9_]*$"}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://rehabflow.invalid/graph.schema.json",
        "title": "rehabflow graph file",
        "type": "object",
        "additionalProperties": False,
        "properties": {
            "graph": {"type": "string", "description": "the graph's name"},
            "rate": {"type": "number", "exclusiveMinimum": 0, "description": "base sample rate [Hz]"},
            "frame": {"type": "integer", "minimum": 1, "description": "samples per frame"},
            "duration": {"type": "number", "exclusiveMinimum": 0, "description": "default run length [s]"},
            "profile": {"type": "string", "description": "YAML file of values ${name} refers to"},
            "doc": {"type": "string"},
            "blocks": {"type": "object", "propertyNames": name, "additionalProperties": block},
            "wires": {"type": "array", "items": {"type": "string", "pattern": "->"},
                      "description": "chains 'a -> b.port -> c'"},
            "nodes": {"type": "object", "propertyNames": name,
                      "additionalProperties": {"type": "array", "items": {"type": "string"}}},
            "params": {"type": "object", "description": "a subsystem's parameters and defaults"},
            "inputs": {"type": "array", "items": name, "description": "a subsystem's input ports"},
            "outputs": {"type": "array", "items": name, "description": "a subsystem's output ports"},
            "live": {"type": "object", "additionalProperties": False,
                     "description": "how a live run paces its frames and treats an input that is late",
                     "properties": {
                         "deadline_ms": {"type": "number", "exclusiveMinimum": 0,
                                         "description": "how late an input may be [ms] (default: one frame)"},
                         "reconnect_s": {"type": "number", "minimum": 0,
                                         "description": "how long a lost node may stay away [s]"},
                         **{key: {"enum": list(choices), "description": meaning}
                            for key, choices, meaning in LIVE_CHOICES}}},
            "views": {"type": "object", "propertyNames": name,
                      "description": "the panels a viewer shows (rehabflow run --view, rehabflow view)",
                      "additionalProperties": {
                          "type": "object", "additionalProperties": False, "required": ["signals"],
                          "properties": {
                              "plot": {"enum": list(PLOT_KINDS),
                                       "description": "lines, points, events (onset markers), text "
                                                      "(values as they change), trials (overlaid per trial)"},
                              "signals": {"type": "array", "minItems": 1,
                                          "items": {"type": "string", "pattern": r"^[^.].*[^.]$|^[^.]$"},
                                          "description": "block.port, or a block with one output"},
                              "threshold": {"type": "number", "description": "a horizontal line at this value"},
                              "window": {"type": "number", "exclusiveMinimum": 0,
                                         "description": "seconds of history shown behind the cursor"}}}},
        },
        "required": ["graph", "rate", "blocks"],
        "x-top-level-keys": list(TOP_KEYS),
    }
