"""YAML with positions: every value of a graph file keeps its file, line and column.

PyYAML composes the node tree (which carries marks); this module turns it into plain Python
values plus a table of locations, so that validation can point at the exact place of a mistake.

Scalars follow the YAML 1.2 core schema, not PyYAML's 1.1 defaults: only true/false are
booleans (`on`, `yes` stay strings) and `2e3` is a number. Duplicate keys are errors, not
silently overwritten.

`${name}` references are allowed unquoted, even inside flow mappings (`{rest: ${emg_rest}}`),
as the graph format shows them. YAML itself would read `{` as a flow indicator, so before parsing
each reference is rewritten to a same-length token (`$⟨name⟩`): columns stay exact.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..errors import Diagnostic, Loc, UserError, register_source

try:
    _Loader = yaml.CSafeLoader
except AttributeError:  # libyaml not available
    _Loader = yaml.SafeLoader

_REF_OPEN, _REF_CLOSE = "\u27e8", "\u27e9"
_REF_SOURCE = re.compile(r"\$\{([^{}\n]*)\}")
_REF_TOKEN = re.compile(r"\$" + _REF_OPEN + r"([^" + _REF_CLOSE + r"\n]*)" + _REF_CLOSE)

_INT = re.compile(r"[-+]?[0-9]+$")
_HEX = re.compile(r"0x[0-9a-fA-F]+$")
_OCT = re.compile(r"0o[0-7]+$")
_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$")
_INF = re.compile(r"[-+]?\.(inf|Inf|INF)$")
_NAN = re.compile(r"\.(nan|NaN|NAN)$")


@dataclass(frozen=True)
class Ref:
    """A `${name}` reference standing for a whole value; resolved later in its scope."""

    name: str

    def __str__(self) -> str:
        return "${" + self.name + "}"


@dataclass(frozen=True)
class Template:
    """A string with `${name}` references inside it: parts alternate text and Ref."""

    parts: tuple

    def __str__(self) -> str:
        return "".join(str(p) for p in self.parts)


def plain_data(value):
    """A loaded value as plain data (dicts, lists, scalars), each ${...} reference back to its
    text: what a JSON Schema validator or a YAML dumper takes."""
    if isinstance(value, (Ref, Template)):
        return str(value)
    if isinstance(value, dict):
        return {k: plain_data(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain_data(v) for v in value]
    return value


Path_ = tuple  # a path into the document: keys and list indices from the root


@dataclass
class Document:
    """A parsed YAML file: the data and the location of every value and key."""

    file: str
    data: object
    value_locs: dict = field(default_factory=dict)
    key_locs: dict = field(default_factory=dict)
    #: mistakes that still leave usable data (a duplicate key keeps its first value), kept
    #: when loading with keep_going=True so that the caller reports them with its own
    problems: list = field(default_factory=list)

    def loc(self, path: Path_) -> Loc:
        """Location of the value at `path` (or of its nearest located parent)."""
        path = tuple(path)
        while path:
            if path in self.value_locs:
                return self.value_locs[path]
            path = path[:-1]
        return self.value_locs.get((), Loc(self.file, 1, 1))

    def key_loc(self, path: Path_) -> Loc:
        """Location of the key that introduces the value at `path`."""
        return self.key_locs.get(tuple(path)) or self.loc(path)


def load_file(path: str | Path, keep_going: bool = False) -> Document:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"file not found: {path}", loc=Loc(str(path))) from None
    except IsADirectoryError:
        raise UserError(f"{path} is a directory, not a graph file", loc=Loc(str(path))) from None
    except UnicodeDecodeError as exc:
        raise UserError(f"{path} is not UTF-8 text ({exc.reason})", loc=Loc(str(path))) from None
    except OSError as exc:
        raise UserError(f"cannot read {path}: {exc.strerror}", loc=Loc(str(path))) from None
    return load_text(text, str(path), keep_going)


def load_text(text: str, file: str, keep_going: bool = False) -> Document:
    """Parse YAML text. A syntax error always raises; other mistakes raise unless keep_going
    (then they are in `Document.problems`)."""
    register_source(file, text)
    protected = _REF_SOURCE.sub(lambda m: "$" + _REF_OPEN + m.group(1) + _REF_CLOSE, text)
    try:
        node = yaml.compose(protected, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        raise UserError(_syntax_error(exc, text, file)) from None
    except yaml.reader.ReaderError as exc:
        char = exc.character if isinstance(exc.character, str) else chr(exc.character)
        before = text[:max(text.find(char), 0)]
        loc = Loc(file, before.count("\n") + 1, len(before) - before.rfind("\n"))
        raise UserError(f"YAML syntax: the character {char!r} (U+{ord(char):04X}) is not allowed "
                        "in YAML text", loc=loc, hint="delete it, or write it escaped in a "
                        "double-quoted string") from None
    except yaml.YAMLError as exc:
        raise UserError(f"YAML syntax: {exc}", loc=Loc(file, 1, 1)) from None
    doc = Document(file, None)
    errors: list[Diagnostic] = []
    doc.data = None if node is None else _construct(node, (), doc, errors)
    if errors and not keep_going:
        raise UserError(errors)
    doc.problems = errors
    return doc


def _syntax_error(exc: yaml.MarkedYAMLError, text: str, file: str) -> Diagnostic:
    mark = exc.problem_mark or exc.context_mark
    loc = Loc(file, mark.line + 1, mark.column + 1) if mark else Loc(file)
    problem = exc.problem or "invalid YAML"
    context = exc.context_mark
    notes = []
    if exc.context and context and (context.line, context.column) != (mark.line, mark.column):
        notes.append(f"{exc.context} that starts at line {context.line + 1}, column {context.column + 1}")
    lines = text.splitlines()
    at = lines[mark.line][mark.column:mark.column + 1] if mark and mark.line < len(lines) else ""
    if at == "\t":
        # libyaml says "cannot start any token" for a tab that indents: name the real cause
        problem = "a tab character where YAML expects spaces"
    return Diagnostic(f"YAML syntax: {problem}", loc, notes=notes,
                      hint=_syntax_hint(problem, exc.context, context))


def _syntax_hint(problem: str, context: str | None, context_mark) -> str | None:
    if "tab" in problem:
        return "indent with spaces; YAML does not allow tabs for indentation"
    if "mapping values are not allowed" in problem:
        return "a value containing ': ' must be quoted, or a key is missing its indentation"
    closing = {"flow mapping": "}", "flow sequence": "]"}
    for what, bracket in closing.items():
        if context and what in context and context_mark is not None:
            return (f"is the '{bracket}' missing that closes the {what.split()[1]} opened at "
                    f"line {context_mark.line + 1}, column {context_mark.column + 1}?")
    if context and "quoted scalar" in context and context_mark is not None:
        return (f"is the closing quote missing of the string opened at line {context_mark.line + 1}, "
                f"column {context_mark.column + 1}?")
    return None


def _loc(node, file: str) -> Loc:
    start, end = node.start_mark, node.end_mark
    length = end.column - start.column if end.line == start.line else 1
    return Loc(file, start.line + 1, start.column + 1, max(1, length))


def _construct(node, path, doc: Document, errors: list):
    doc.value_locs[path] = _loc(node, doc.file)
    if isinstance(node, yaml.MappingNode):
        out = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                errors.append(Diagnostic("a key must be a plain name, not a list or mapping",
                                         _loc(key_node, doc.file)))
                continue
            key = key_node.value
            if _REF_TOKEN.search(key):
                errors.append(Diagnostic("a ${name} reference may stand for a value, not a key",
                                         _loc(key_node, doc.file)))
                continue
            if key == "<<":
                errors.append(Diagnostic("YAML merge keys (<<) are not supported in graph files",
                                         _loc(key_node, doc.file)))
                continue
            if key in out:
                first = doc.key_locs[path + (key,)]
                errors.append(Diagnostic(f"duplicate key '{key}' (first defined at line {first.line})",
                                         _loc(key_node, doc.file),
                                         hint="names must be unique; rename one of them"))
                continue
            doc.key_locs[path + (key,)] = _loc(key_node, doc.file)
            out[key] = _construct(value_node, path + (key,), doc, errors)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_construct(item, path + (i,), doc, errors) for i, item in enumerate(node.value)]
    return _scalar(node)


def _scalar(node: yaml.ScalarNode):
    text = node.value
    refs = list(_REF_TOKEN.finditer(text))
    if refs:
        if len(refs) == 1 and refs[0].span() == (0, len(text)):
            return Ref(refs[0].group(1).strip())
        parts, pos = [], 0
        for m in refs:
            if m.start() > pos:
                parts.append(text[pos:m.start()])
            parts.append(Ref(m.group(1).strip()))
            pos = m.end()
        if pos < len(text):
            parts.append(text[pos:])
        return Template(tuple(parts))
    if node.style:  # quoted or block scalar: always a string (plain is None or "")
        return text
    return parse_plain_scalar(text)


def parse_plain_scalar(text: str):
    """A plain (unquoted) scalar by the YAML 1.2 core schema."""
    if text in ("", "~", "null", "Null", "NULL"):
        return None
    if text in ("true", "True", "TRUE"):
        return True
    if text in ("false", "False", "FALSE"):
        return False
    if _INT.match(text):
        return int(text)
    if _HEX.match(text):
        return int(text, 16)
    if _OCT.match(text):
        return int(text[2:], 8)
    if _FLOAT.match(text):
        return float(text)
    if _INF.match(text):
        return -math.inf if text.startswith("-") else math.inf
    if _NAN.match(text):
        return math.nan
    return text


def parse_value_text(text: str, where: str):
    """A value given on the command line (`--set a.b=VALUE`), read as YAML."""
    doc = load_text(text, where)
    return doc.data
