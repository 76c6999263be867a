"""The top level of a graph file, the top graph's or a subsystem's: its keys checked (a
misspelt one read as the key it resembles) and what the file declares for use as a subsystem,
its `params:`, `inputs:` and `outputs:`."""
from __future__ import annotations

from ..errors import Diagnostics, closest, did_you_mean, one_of
from .syntax import NAME, TOP_KEYS
from .yamlsource import Document


def check_keys(errors: Diagnostics, doc: Document, path: tuple, data: dict, allowed, what: str,
               block: str | None = None) -> None:
    """Report every key of the mapping at `path` that is not allowed (`what`: "live key", …)."""
    for key in data:
        if key not in allowed:
            errors.add(f"unknown {what} '{key}'", doc.key_loc(path + (key,)), block=block,
                       allowed=one_of(allowed), hint=did_you_mean(key, allowed))


def checked_top_level(errors: Diagnostics, doc: Document, data: dict) -> dict:
    """The top level of a graph file, its unknown keys reported, its misspelt ones recovered."""
    check_keys(errors, doc, (), data, TOP_KEYS, "top-level key")
    return _recover(doc, data)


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


def declared_params(errors: Diagnostics, doc: Document) -> dict:
    """A graph's `params:` (name: default), as declared for use as a subsystem."""
    declared = doc.data.get("params") or {}
    if not isinstance(declared, dict):
        errors.add("'params' must be a mapping of name: default", doc.loc(("params",)),
                   allowed="e.g. params: {gain: 1.0, cutoff: 20.0}")
        return {}
    for name in declared:
        if not NAME.match(str(name)):
            errors.add(f"parameter name '{name}' is not a valid name", doc.key_loc(("params", name)),
                       allowed="letters, digits and _, not starting with a digit")
    return declared


def port_names(errors: Diagnostics, doc: Document, data: dict) -> tuple[list, list]:
    """A graph's `inputs:` and `outputs:`, the ports it has as a subsystem ([] where bad)."""
    names = {}
    for key in ("inputs", "outputs"):
        value = data.get(key) or []
        if isinstance(value, dict):
            value = list(value)
        if not isinstance(value, list) or not all(isinstance(v, str) and NAME.match(v) for v in value):
            errors.add(f"'{key}' must be a list of port names", doc.loc((key,)),
                       allowed=f"{key}: [NAME, …] (letters, digits and _)")
            value = []
        names[key] = value
    return names["inputs"], names["outputs"]
