"""`${name}` references: the scopes that give names values, and resolving a value written with
references into the value they stand for.

A block's value is looked up in its scope: in a subsystem instance, the instance's params; then
the run options (`--set NAME=VALUE`); then the profile; then, for a graph run on its own, the
defaults of its own `params:`. `${reach.elbow.inertia}` reaches into a mapping value.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import Diagnostics, Loc, did_you_mean, one_of
from .flat import UNRESOLVED, Value
from .yamlsource import Ref, Template


@dataclass
class Scope:
    """The names a `${name}` can use at one level (a subsystem instance's params, the run
    options, the profile, …), each with its Value, and the level it falls back on."""

    values: dict                      # name -> Value
    parent: "Scope | None" = None
    label: str = ""
    complete: bool = True             # False: its file could not be read (already reported)

    def lookup(self, name: str) -> Value | None:
        """The value `name` has here or in a scope this one falls back on; None if none."""
        for scope in self._chain():
            found = scope._own(name)
            if found is not None:
                return found
        return None

    def names(self) -> list[str]:
        """Every name a reference can use here, dotted paths into mappings included."""
        return [dotted for scope in self._chain() for name, value in scope.values.items()
                for dotted in _dotted(name, value.value)]

    def is_complete(self) -> bool:
        """False if the file of this scope, or of one it falls back on, could not be read: a
        name missing here may be defined there, so it is not reported."""
        return all(scope.complete for scope in self._chain())

    def _chain(self):
        scope = self
        while scope is not None:
            yield scope
            scope = scope.parent

    def _own(self, name: str) -> Value | None:
        """`name` among this scope's own values: a name, or a dotted path into a mapping."""
        if name in self.values:
            return self.values[name]
        head, _, rest = name.partition(".")
        if not rest or head not in self.values or not isinstance(self.values[head].value, dict):
            return None
        node = self.values[head].value
        for part in rest.split("."):
            if not isinstance(node, dict) or part not in node:
                return None
            node = node[part]
        return Value(node, self.values[head].loc)


def run_options_scope(scope: Scope) -> Scope:
    """The run-options scope (subsystems see their own params, then the run and profile values)."""
    while scope.label.startswith("subsystem") and scope.parent is not None:
        scope = scope.parent
    return scope


def resolved_value(errors: Diagnostics, raw, loc: Loc, scope: Scope, block: str) -> Value:
    """A value as written at loc, resolved. A whole `${name}` takes the place where its
    value is written (the profile's line, the instance's parameter): that is where a
    wrong value is fixed; the reference's own place is kept as used_at."""
    value = resolve(errors, raw, loc, scope, block)
    if not isinstance(raw, (Ref, Template)):
        return Value(value, loc)
    found = scope.lookup(raw.name) if isinstance(raw, Ref) else None
    if found is None or value is UNRESOLVED:
        return Value(value, loc, str(raw))
    if found.loc.line < 1:      # from the command line: say so, point at the reference
        return Value(value, loc, f"{raw} = {found.loc.file}")
    return Value(value, found.loc, str(raw), used_at=loc)


def resolve(errors: Diagnostics, raw, loc: Loc, scope: Scope, block: str):
    """The value raw stands for, every `${name}` in it replaced; UNRESOLVED if one of them
    has no value (reported here, once)."""
    if isinstance(raw, Ref):
        return _resolve_reference(errors, raw, loc, scope, block)
    if isinstance(raw, Template):
        parts = [resolve(errors, part, loc, scope, block) if isinstance(part, Ref) else part
                 for part in raw.parts]
        return UNRESOLVED if UNRESOLVED in parts else "".join(map(str, parts))
    if isinstance(raw, list):
        items = [resolve(errors, item, loc, scope, block) for item in raw]
        return UNRESOLVED if any(has_unresolved(item) for item in items) else items
    if isinstance(raw, dict):
        items = {key: resolve(errors, item, loc, scope, block) for key, item in raw.items()}
        return UNRESOLVED if any(has_unresolved(item) for item in items.values()) else items
    return raw


def _resolve_reference(errors: Diagnostics, ref: Ref, loc: Loc, scope: Scope, block: str):
    found = scope.lookup(ref.name)
    if found is not None:
        return found.value
    if scope.is_complete():   # else the profile is unreadable, and that is reported
        names = scope.names()
        errors.add(f"unresolved reference ${{{ref.name}}}", loc, block=block,
                   allowed=("names from the profile, subsystem params or --set: "
                            + one_of(names)) if names else
                   "define it in the profile file, the subsystem's params, or --set NAME=VALUE",
                   hint=did_you_mean(ref.name, names))
    return UNRESOLVED


def has_unresolved(value) -> bool:
    """Whether value is UNRESOLVED or holds it, in its lists and mappings at any depth."""
    return _contains(value, lambda item: item is UNRESOLVED)


def has_reference(value) -> bool:
    """Whether value is a `${name}` reference or holds one, at any depth."""
    return _contains(value, lambda item: isinstance(item, (Ref, Template)))


def _contains(value, matches) -> bool:
    if matches(value):
        return True
    if isinstance(value, list):
        return any(_contains(item, matches) for item in value)
    if isinstance(value, dict):
        return any(_contains(item, matches) for item in value.values())
    return False


def _dotted(name: str, value) -> list[str]:
    """name, and name.key… for every key of a mapping value, recursively."""
    out = [name]
    if isinstance(value, dict):
        for key, inner in value.items():
            out.extend(_dotted(f"{name}.{key}", inner))
    return out
