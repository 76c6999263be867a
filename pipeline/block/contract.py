"""The block contract: what a block type declares, and nothing about transport or threads.

A block type is a subclass of `Block` in `blocks/<domain>/`. It declares

- its **parameters** (`Param`: kind, default, unit, allowed range), checked at load time;
- its **ports** (`In`, `Out`: width, dtype, rate rule). A block's only input and output are
  `in` and `out`; numbered ports are `in1`, `in2`, … as in Simulink; ports whose meaning matters
  have names (`alpha`);
- the arrays its per-sample functions need: `data()` (constants derived from the parameters) and
  `state()` (initial state, reset at start);
- its per-sample computation as plain functions, compiled with numba when the class is defined:
  either `step(...)` (outputs and state update in one, for blocks whose every input is direct
  feedthrough), or `output(...)` and `update(...)` (Simulink's mdlOutputs / mdlUpdate).

The arguments of those functions are bound **by name**: `u` is port `in`, `u1` is `in1`, `y` is
`out`, `y1` is `out1`, any other port by its own name; ports declared with `group="u"` arrive as
one tuple `u`; `k` is the block's own sample index; `stop` is the node's stop flag (write 1 to
end the run); every other name is an entry of `data()` or `state()`. An input is direct
feedthrough exactly when `step` or `output` takes it, so the declaration cannot drift from the code.

The class docstring is the block's documentation (first line: what it computes, with the paper's
equation number; then the equation); `rehabflow blocks show TYPE` prints it with the ports,
parameters, sample time, feedthrough and states, all read from the declaration.
"""
from __future__ import annotations

import hashlib
import inspect
import math
import re
import textwrap
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np
from numba import njit

from .errors import one_of

REQUIRED = type("REQUIRED", (), {"__repr__": lambda self: "required"})()

KINDS = ("float", "int", "bool", "choice", "string", "vector", "int_vector", "matrix", "data")
DTYPES = ("float64", "int64", "bool")
NUMBA_FUNCTIONS = ("step", "output", "update", "ahead")
SPECIAL_ARGS = ("k", "stop")

_REGISTRY: dict[str, type["Block"]] = {}


def inline(fn):
    """Compile a per-sample function (or a helper it calls) for the node kernels: numba with
    the engine's options, inlined into its caller at numba's level. Inlined, the kernel sees
    the pools' arrays directly: no call, no reference counting, and literal signal widths let it
    unroll the block's loops. Block functions get this automatically; decorate shared helpers
    with it (given a compiled function, its Python source is compiled again for inlining)."""
    return njit(error_model="numpy", nogil=True, inline="always")(getattr(fn, "py_func", fn))


class ParamError(Exception):
    """Raised by a block's `check()`: a parameter value (or combination) is not allowed."""

    def __init__(self, param: str | None, message: str, allowed: str | None = None):
        super().__init__(message)
        self.param, self.message, self.allowed = param, message, allowed


class ParamTypeError(Exception):
    def __init__(self, message: str, allowed: str):
        super().__init__(message)
        self.message, self.allowed = message, allowed


# ---------------------------------------------------------------------------- parameters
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
    """A block parameter: kind, default (REQUIRED if none), unit, allowed range or choices."""

    name: str
    kind: str
    default: Any = REQUIRED
    unit: str = ""
    range: str | None = None
    choices: tuple = ()
    doc: str = ""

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


# --------------------------------------------------------------------------------- ports
@dataclass(frozen=True)
class In:
    """An input port.

    width: None = any (inherited from the driving signal), an int = fixed, or the name of a
    parameter whose length it must have. dtype: a signal dtype or "any". rate: "block" = the
    signal must run at the block's rate; "any" = the block samples (or holds) it at its own ticks.
    group: numbered ports passed together to the numba functions as one tuple argument.
    """

    name: str
    width: int | str | None = None
    dtype: str = "float64"
    rate: str = "block"
    group: str | None = None
    doc: str = ""
    unit: str = ""


@dataclass(frozen=True)
class Out:
    """An output port. width: None = broadcast of the inputs' widths, an int, or a parameter's
    length. dtype: a signal dtype, or "same" = the dtype of the (first) input. group: numbered
    outputs passed together to the numba functions as one tuple argument."""

    name: str
    width: int | str | None = None
    dtype: str = "float64"
    group: str | None = None
    doc: str = ""
    unit: str = ""


def port_arg(port_name: str, is_input: bool) -> str:
    """The argument name a port is bound to in the numba functions."""
    if port_name in ("in", "out"):
        return "u" if is_input else "y"
    m = re.fullmatch(r"(in|out)(\d+)", port_name)
    if m and (m.group(1) == "in") == is_input:
        return ("u" if is_input else "y") + m.group(2)
    return port_name


def numbered_inputs(n: int, group: str = "u", **kwargs) -> list[In]:
    """Simulink-style numbered inputs in1..inN, passed to the numba functions as one tuple."""
    return [In(f"in{i + 1}", group=group, **kwargs) for i in range(n)]


def numbered_outputs(n: int, group: str = "y", **kwargs) -> list[Out]:
    """Numbered outputs out1..outN, passed to the numba functions as one tuple."""
    return [Out(f"out{i + 1}", group=group, **kwargs) for i in range(n)]


# ------------------------------------------------------------------------- the contract
@dataclass
class BlockContext:
    """What a block instance knows about its place in the graph, after width/rate resolution."""

    name: str
    rate: float | None          # Hz; None for a constant (rate-free) signal
    base_rate: float
    in_widths: dict = field(default_factory=dict)
    out_widths: dict = field(default_factory=dict)
    in_dtypes: dict = field(default_factory=dict)
    out_dtypes: dict = field(default_factory=dict)
    in_rates: dict = field(default_factory=dict)

    @property
    def fs(self) -> float:
        """The block's sample rate in Hz (the base rate for a rate-free block)."""
        return self.rate if self.rate is not None else self.base_rate


class Block:
    type: ClassVar[str] = ""
    domain: ClassVar[str] = ""
    params: ClassVar[tuple] = ()
    inputs: ClassVar[tuple] = ()
    outputs: ClassVar[tuple] = ()
    #: how the sample time is chosen, for the documentation
    sample_time: ClassVar[str] = "inherited from the inputs (sources: the base rate, or `rate:`)"
    #: a rate-free block (constant): its output is compatible with every rate
    rate_free: ClassVar[bool] = False
    #: the block itself moves a signal from one rate to another (it must have `rate:` set)
    transitions_rate: ClassVar[bool] = False
    #: the block stands for the outside world (the subject, a sensor): replaying a recording
    #: substitutes its recorded outputs for it
    acquisition: ClassVar[bool] = False
    #: data() and state() depend only on the parameters and the context (no files, no clock),
    #: and are costly (a scipy design): the engine keeps them in its on-disk cache, so an
    #: unchanged graph starts without importing scipy.signal
    cache_data: ClassVar[bool] = False

    #: an I/O block: plain Python at the edge of a node (see IOBlock), not in the kernel
    io: ClassVar[bool] = False

    # numba-compiled per-sample functions, filled in by __init_subclass__
    _fn_args: ClassVar[dict] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        fn_args = dict(cls._fn_args)  # inherited functions keep their argument names
        for name in NUMBA_FUNCTIONS:
            fn = cls.__dict__.get(name)
            if fn is None:
                continue
            if isinstance(fn, staticmethod):
                fn = fn.__func__
            py = getattr(fn, "py_func", fn)
            fn_args[name] = tuple(inspect.signature(py).parameters)
            if not hasattr(fn, "py_func"):
                fn = inline(fn)
            setattr(cls, name, staticmethod(fn))
        cls._fn_args = fn_args
        if not cls.type:
            return  # an abstract intermediate class
        if "step" in cls._fn_args and ("output" in cls._fn_args or "update" in cls._fn_args):
            raise TypeError(f"block {cls.type}: define step, or output and update, not both")
        if set(cls._fn_args) == {"ahead"} or (not cls._fn_args and not cls.io):
            raise TypeError(f"block {cls.type}: it has no step or output function")
        if not cls.domain or not (cls.__doc__ or "").strip():
            raise TypeError(f"block {cls.type}: it needs a domain and a docstring")
        if cls.type in _REGISTRY and _REGISTRY[cls.type].__module__ != cls.__module__:
            raise TypeError(f"block type {cls.type} is defined twice "
                            f"({_REGISTRY[cls.type].__module__} and {cls.__module__})")
        _REGISTRY[cls.type] = cls

    def __init__(self, name: str, params: SimpleNamespace, folder: str | None = None):
        self.name = name
        self.p = params
        #: the folder of the graph file that declares the block (None: in-memory graph)
        self.folder = folder

    def path(self, text: str):
        """A file parameter as a path: relative names are relative to the declaring graph file."""
        from pathlib import Path
        path = Path(text)
        return path if path.is_absolute() or self.folder is None else Path(self.folder) / path

    # -- the shape of the block in the graph (override when it depends on parameters) --
    def ports(self) -> tuple[list[In], list[Out]]:
        return list(self.inputs), list(self.outputs)

    def output_widths(self, in_widths: dict) -> dict:
        """Output widths from the known input widths (None = not known yet)."""
        _, outs = self.ports()
        known = [w for w in in_widths.values() if w is not None]
        inherited = max(known) if known else (None if in_widths else 1)
        return {o.name: self._fixed_width(o.width, inherited) for o in outs}

    def check_widths(self, in_widths: dict) -> list:
        """(port, message, allowed) for each input whose width does not fit; default:
        fixed-width ports must match, the others must be 1 or one common width."""
        ins, _ = self.ports()
        problems = []
        free = {}
        for port in ins:
            w = in_widths.get(port.name)
            if w is None:
                continue
            if port.width is not None:
                want = self._fixed_width(port.width, None)
                if w != want:
                    problems.append((port.name, f"width {w} does not fit", f"width {want}"))
            else:
                free[port.name] = w
        widths = {w for w in free.values() if w != 1}
        if len(widths) > 1:
            listing = ", ".join(f"{p}: {w}" for p, w in free.items())
            for port, w in free.items():
                if w != 1 and w != max(widths):
                    problems.append((port, f"width {w} does not match the other inputs ({listing})",
                                     f"width 1 or {max(widths)}"))
        return problems

    def output_dtypes(self, in_dtypes: dict) -> dict:
        _, outs = self.ports()
        first = next(iter(in_dtypes.values()), "float64")
        return {o.name: (first if o.dtype == "same" else o.dtype) for o in outs}

    def _fixed_width(self, width, inherited):
        if width is None:
            return inherited
        if isinstance(width, str):
            value = getattr(self.p, width)
            return int(np.size(value))
        return int(width)

    # -- load-time checks and arrays --
    def check(self, ctx: BlockContext) -> None:
        """Cross-parameter and rate-dependent rules; raise ParamError."""

    def data(self, ctx: BlockContext) -> dict:
        """Constants for the numba functions (arrays or scalars), derived from the parameters."""
        return {}

    def state(self, ctx: BlockContext) -> dict:
        """Initial state arrays."""
        return {}

    def lookahead(self) -> int:
        """How many of its own future output samples the block knows from its state alone
        (a delay of N samples knows N). A block with a lookahead defines `ahead(...)`, which
        writes those samples into its output port's argument, here a (rows × width) frame,
        without changing the state. The engine uses it to carry feedback across nodes: the
        consumer receives the next frame before the producer has computed it."""
        return 0

    # -- introspection used by the compiler and the docs --
    @classmethod
    def functions(cls) -> dict[str, tuple[str, ...]]:
        return dict(cls._fn_args)

    @classmethod
    def raising_functions(cls) -> set[str]:
        """The per-sample functions whose code can raise (with error_model="numpy" and no
        bounds checks, only an explicit raise can): the kernel records which block it is
        running only before those, so that a failure names its block at no cost to the rest."""
        out = set()
        for name in cls._fn_args:
            fn = getattr(cls, name)
            try:
                source = inspect.getsource(getattr(fn, "py_func", fn))
            except (OSError, TypeError):
                out.add(name)
                continue
            if re.search(r"\braise\b", source):
                out.add(name)
        return out

    def feedthrough(self) -> dict[str, bool]:
        """Per input port: does the output depend on its current value?"""
        return feedthrough_of(type(self), self.ports()[0])

    @classmethod
    def source_hash(cls) -> str:
        """A hash of the block's source file (part of the kernel cache key)."""
        try:
            source = inspect.getsource(inspect.getmodule(cls))
        except (OSError, TypeError):
            source = cls.__qualname__
        return hashlib.sha256(source.encode()).hexdigest()[:16]

    @classmethod
    def summary(cls) -> str:
        return (cls.__doc__ or "").strip().splitlines()[0]

    @classmethod
    def param(cls, name: str) -> Param | None:
        return next((p for p in cls.params if p.name == name), None)

    @classmethod
    def documentation(cls) -> str:
        return render_documentation(cls)


class IOBlock(Block):
    """A block that touches the outside world (a device, a file, the console, a viewer).

    It runs in plain Python at the edge of its node, exchanging frames with the compiled kernel:
    a source's `produce(k0, n)` returns, per output port, its samples for base-rate samples
    k0 … k0+n-1 (rows = the port's ticks in that range) before the kernel runs; a sink's
    `consume(k0, n, frames)` receives its inputs' samples after the kernel has run. A block is
    either a source (no inputs) or a sink (no outputs). `open(ctx)` runs before the first frame
    and `close()` after the last, also when the run fails.
    """

    io = True
    sample_time = "inherited from the inputs (sinks), or the base rate / rate: (sources)"

    def open(self, ctx: BlockContext) -> None:
        self.ctx = ctx

    def produce(self, k0: int, n: int) -> dict:
        raise NotImplementedError

    def consume(self, k0: int, n: int, frames: dict) -> None:
        pass

    def close(self) -> None:
        pass

    def feedthrough(self) -> dict[str, bool]:
        return {p.name: True for p in self.ports()[0]}


def feedthrough_of(cls: type[Block], ins) -> dict[str, bool]:
    """An input is direct feedthrough exactly when step() or output() takes it."""
    if cls.io:
        return {p.name: True for p in ins}
    direct = set(cls._fn_args.get("step", ())) | set(cls._fn_args.get("output", ()))
    return {p.name: (p.group or port_arg(p.name, True)) in direct for p in ins}


def registry() -> dict[str, type[Block]]:
    return _REGISTRY


def default_params(cls: type[Block]) -> SimpleNamespace:
    """The parameters at their defaults, coerced like values from a graph file."""
    return SimpleNamespace(**{p.name: p.coerce(p.default) for p in cls.params})


# ----------------------------------------------------------------------- documentation
def render_documentation(cls: type[Block]) -> str:
    doc = textwrap.dedent("\n".join((cls.__doc__ or "").strip("\n").splitlines()[1:])).strip("\n")
    lines = [f"{cls.type} ({cls.domain}) — {cls.summary()}"]
    if doc:
        lines += ["", textwrap.indent(doc, "    ")]
    example = cls(cls.type, default_params(cls)) if not any(p.required for p in cls.params) else None
    ins, outs = (example.ports() if example else (list(cls.inputs), list(cls.outputs)))
    feed = example.feedthrough() if example else feedthrough_of(cls, ins)
    lines += ["", "Ports"]
    if not ins and not outs:
        lines.append("  (none)")
    for p in ins:
        width = _width_doc(p.width)
        ft = "   feedthrough: " + ("yes" if feed.get(p.name) else "no")
        rate = "   rate: any (sampled at the block's ticks)" if p.rate == "any" else ""
        unit = f" [{p.unit}]" if p.unit else ""
        lines.append(f"  in   {p.name:<10} width {width:<12} {p.dtype:<8}{ft}{rate}")
        if p.doc:
            lines.append(f"       {p.doc}{unit}")
    for p in outs:
        width = _width_doc(p.width, output=True)
        unit = f" [{p.unit}]" if p.unit else ""
        dtype = "dtype of input" if p.dtype == "same" else p.dtype
        lines.append(f"  out  {p.name:<10} width {width:<12} {dtype}")
        if p.doc:
            lines.append(f"       {p.doc}{unit}")
    if cls.ports is not Block.ports:
        lines.append("  (the ports depend on the parameters; shown for the defaults)")
    if example is not None and any(feed.values()) and feed != feedthrough_of(cls, ins):
        lines.append("  (feedthrough depends on the parameters; shown for the defaults)")
    lines += ["", "Parameters"]
    if not cls.params:
        lines.append("  (none)")
    for p in cls.params:
        default = "required" if p.required else _show_default(p.default)
        lines.append(f"  {p.name:<14} {p.kind:<10} default: {default}")
        lines.append(f"  {'':<14} allowed: {p.allowed()}")
        if p.doc:
            lines += [f"  {'':<14} {line}" for line in textwrap.wrap(p.doc, 72)]
    lines += ["", f"Sample time:  {cls.sample_time}"]
    state_doc = inspect.getdoc(cls.state) if cls.state is not Block.state else None
    lines.append(f"States:       {state_doc.strip() if state_doc else 'none'}")
    if cls.io:
        lines.append("Functions:    Python, at the edge of its node (an I/O block), per frame")
    else:
        fns = " + ".join(cls._fn_args)
        lines.append(f"Functions:    {fns} (numba, per sample)")
    return "\n".join(lines)


def _width_doc(width, output: bool = False) -> str:
    if width is None:
        return "inherited" if output else "any"
    if isinstance(width, str):
        return f"len({width})"
    return str(width)


def _show_default(value) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show_default(v) for v in value) + "]"
    return str(value)


def allowed_dtypes() -> str:
    return one_of(DTYPES)
