"""The profile: a file of `name: value` pairs (a subject's parameters) that `${name}` refers to,
named by the graph's `profile:` key or given with `--profile` (which wins)."""
from __future__ import annotations

from pathlib import Path

from ..errors import Diagnostics, Loc, UserError
from .assembly import Assembly
from .files import folder_of, is_file, read_document
from .flat import UNRESOLVED, Value
from .references import has_reference
from .yamlsource import Document


def load_profile(assembly: Assembly, doc: Document, data: dict, profile_arg) -> tuple:
    """(file, {name: Value}) of the graph's profile: (None, {}) if there is none; the values
    are None when the profile could not be read (that is reported)."""
    if profile_arg:
        path, where = Path(profile_arg), Loc("--profile", 0, 0)
    elif data.get("profile") is not None:
        where = doc.loc(("profile",))
        if not isinstance(data["profile"], str):
            assembly.errors.add("profile must be a file name", where, allowed="a path to a YAML file")
            return None, None
        path = folder_of(doc) / data["profile"]
    else:
        return None, {}
    if not is_file(path):
        assembly.errors.add(f"profile file not found: {path}", where,
                            allowed="a YAML file of name: value pairs")
        return str(path), None
    try:
        profile_doc = read_document(assembly, path)
    except UserError as exc:
        assembly.errors.extend(exc)
        return str(path), None
    if profile_doc.data is None:
        return str(path), {}
    if not isinstance(profile_doc.data, dict):
        assembly.errors.add("a profile must be a mapping of name: value", profile_doc.loc(()),
                            allowed="name: value pairs, e.g. kp: 0.8")
        return str(path), None
    return str(path), _profile_values(assembly.errors, profile_doc)


def _profile_values(errors: Diagnostics, profile_doc: Document) -> dict:
    """Each name of the profile with its Value; one that refers to a `${name}` is reported."""
    values = {}
    for key, value in profile_doc.data.items():
        if has_reference(value):
            errors.add(f"profile value '{key}' refers to a ${{name}}; profile values are "
                       "plain values", profile_doc.loc((key,)), allowed="a number, text or list")
            value = UNRESOLVED
        values[key] = Value(value, profile_doc.loc((key,)))
    return values
