"""Block parameters: what a block declares about each (`Param`), and how a value from a graph
file is checked against it (kind, range, choices) at load time."""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

REQUIRED = type("REQUIRED", (), {"__repr__": lambda self: "required"})()

KINDS = ("float", "int", "bool", "choice", "string", "vector", "int_vector", "matrix", "data")


class ParamError(Exception):
    """Raised by a block's `check()`: a parameter value (or combination) is not allowed."""

    def __init__(self, param: str | None, message: str, allowed: str | None = None):
        super().__init__(message)
        self.param, self.message, self.allowed = param, message, allowed


class ParamTypeError(Exception):
    def __init__(self, message: str, allowed: str):
        super().__init__(message)
        self.message, self.allowed = message, allowed


@dataclass(frozen=True)
class Interval:
    lo: float = -math.inf
    hi: float = math.inf
    lo_closed: bool = False
    hi_closed: bool = False

    @classmethod
    def parse(cls, text: str) -> "Interval":
        m = re.fullmatch(r"\s*([\[(])\s*([^,]+?)\s*,\s*([^,]+?)\s*([\])])\s*", text)
        if not m:
            raise ValueError(f"bad interval {text!r}: write it like '[0, 1]' or '(0, inf)'")
        return cls(float(m.group(2)), float(m.group(3)), m.group(1) == "[", m.group(4) == "]")

    def contains(self, x: float) -> bool:
        above = x >= self.lo if self.lo_closed else x > self.lo
        below = x <= self.hi if self.hi_closed else x < self.hi
        return above and below

    def __str__(self) -> str:
        def num(v):
            if math.isinf(v):
                return "inf" if v > 0 else "-inf"
            return f"{v:g}"
        if math.isinf(self.lo) and math.isinf(self.hi):
            return "any number"
        if math.isinf(self.hi):
            return f"{'≥' if self.lo_closed else '>'} {num(self.lo)}"
        if math.isinf(self.lo):
            return f"{'≤' if self.hi_closed else '<'} {num(self.hi)}"
        return f"{'[' if self.lo_closed else '('}{num(self.lo)}, {num(self.hi)}{']' if self.hi_closed else ')'}"


@dataclass(frozen=True)
class Param:
    """A block parameter: kind, default (REQUIRED if none), unit, allowed range or choices, and
    whether it is tunable: changeable while a session runs (`rehabflow set`). Only a value the
    block reads from its data at every sample may be tunable, never one that sizes its memory
    or changes its structure (ports, widths, rate)."""

    name: str
    kind: str
    default: Any = REQUIRED
    unit: str = ""
    range: str | None = None
    choices: tuple = ()
    doc: str = ""
    tunable: bool = False

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"parameter {self.name}: kind must be one of {KINDS}")
        if self.kind == "choice" and not self.choices:
            raise ValueError(f"parameter {self.name}: a choice needs its choices")

    @property
    def interval(self) -> Interval | None:
        return Interval.parse(self.range) if self.range else None

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def allowed(self) -> str:
        """What values are allowed, in words (for errors and docs)."""
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        base = {
            "float": "a number", "int": "an integer", "bool": "true or false",
            "string": "a string", "vector": "a number or a list of numbers",
            "int_vector": "an integer or a list of integers",
            "matrix": "a list of rows of numbers", "data": "see the block's documentation",
        }[self.kind]
        if self.range:
            elem = "each element " if self.kind in ("vector", "int_vector", "matrix") else ""
            base += f", {elem}{self.interval}"
        if self.unit:
            base += f" [{self.unit}]"
        return base

    def coerce(self, value):
        """Convert a YAML value to this parameter's kind, or raise ParamTypeError."""
        kind = self.kind
        if kind == "data":
            return value
        if kind == "bool":
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            raise ParamTypeError(f"expected true or false, got {_show(value)}", self.allowed())
        if kind == "choice":
            if isinstance(value, str) and value in self.choices:
                return value
            raise ParamTypeError(f"expected one of the choices, got {_show(value)}", self.allowed())
        if kind == "string":
            if isinstance(value, str):
                return value
            raise ParamTypeError(f"expected a string, got {_show(value)}", self.allowed())
        if kind in ("float", "int"):
            x = _number(value, integer=(kind == "int"))
            if x is None:
                want = "an integer" if kind == "int" else "a number"
                raise ParamTypeError(f"expected {want}, got {_show(value)}", self.allowed())
            self._check_range(np.asarray([x]))
            return x
        if kind in ("vector", "int_vector"):
            integer = kind == "int_vector"
            items = value.tolist() if isinstance(value, np.ndarray) else value
            if not isinstance(items, (list, tuple)):
                items = [items]
            nums = [_number(v, integer=integer) for v in items]
            if not nums or any(v is None for v in nums) or (
                    isinstance(value, np.ndarray) and value.ndim > 1):
                raise ParamTypeError(f"expected {self.allowed().split(',')[0]}, got {_show(value)}",
                                     self.allowed())
            arr = np.asarray(nums, dtype=np.int64 if integer else np.float64)
            self._check_range(arr)
            return arr
        if kind == "matrix":
            if isinstance(value, np.ndarray):
                arr = value.astype(np.float64) if value.dtype.kind in "iuf" else None
                if arr is not None and arr.ndim == 1:
                    arr = arr[:, None]
            else:
                rows = value if isinstance(value, (list, tuple)) else [[value]]
                rows = [r if isinstance(r, (list, tuple)) else [r] for r in rows]
                nums = [[_number(v) for v in r] for r in rows]
                ok = rows and all(len(r) == len(rows[0]) and r for r in rows) and not any(
                    v is None for r in nums for v in r)
                arr = np.asarray(nums, dtype=np.float64) if ok else None
            if arr is None or arr.ndim != 2 or arr.size == 0:
                raise ParamTypeError(f"expected a list of equal-length rows of numbers, got {_show(value)}",
                                     self.allowed())
            self._check_range(arr)
            return arr
        raise AssertionError(kind)

    def _check_range(self, arr: np.ndarray) -> None:
        if arr.dtype.kind == "f" and np.isnan(arr).any():
            raise ParamTypeError("NaN is not allowed", self.allowed())
        interval = self.interval
        if interval is None:
            return
        for x in arr.ravel():
            if not interval.contains(float(x)):
                unit = f" {self.unit}" if self.unit else ""
                raise ParamTypeError(f"{_fmt(x)}{unit} is out of range", self.allowed())


INT64_MIN, INT64_MAX = -(2 ** 63), 2 ** 63 - 1


def _number(value, integer: bool = False):
    """A float (or, for integer kinds, an int that fits int64), or None if it is not one."""
    if isinstance(value, (bool, np.bool_)) or value is None:
        return None
    if isinstance(value, (int, np.integer)):
        if not integer:
            return float(value)
        return int(value) if INT64_MIN <= int(value) <= INT64_MAX else None
    if isinstance(value, (float, np.floating)):
        if integer:
            ok = float(value).is_integer() and INT64_MIN <= value < 2.0 ** 63
            return int(value) if ok else None
        return float(value)
    return None


def _fmt(x) -> str:
    return f"{x:g}" if isinstance(x, (float, np.floating)) else str(x)


def _show(value) -> str:
    if isinstance(value, str):
        return repr(value)
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape}"
    if isinstance(value, dict):
        return "a mapping"
    text = repr(value)
    return text if len(text) < 60 else text[:57] + "..."
