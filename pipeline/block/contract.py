"""The block contract: what a block type declares, and nothing about transport or threads.

A block type is a subclass of `Block` in `blocks/<domain>/`. It declares

- its **parameters** (`Param`: kind, default, unit, allowed range), checked at load time;
- its **ports** (`In`, `Out`: width, dtype, rate rule). A block's only input and output are
  `in` and `out`; numbered ports are `in1`, `in2`, … as in Simulink; ports whose meaning matters
  have names (`alpha`). A block whose ports depend on its parameters overrides `ports()`;
- the arrays its per-sample functions need: `data()` (constants derived from the parameters) and
  `state()` (initial state, reset at start);
- its per-sample computation as functions marked `@compiled` (pipeline.block.compiled): either
  `step(...)` (outputs and state update in one, for blocks whose every input is direct
  feedthrough), or `output(...)` and `update(...)` (Simulink's mdlOutputs / mdlUpdate).

**Binding.** The arguments of those functions are bound by name: `u` is port `in`, `u1` is
`in1`, `y` is `out`, `y1` is `out1`, any other port by its own name; ports declared with
`group="u"` arrive as one tuple `u`; `k` is the block's own sample index; `stop` is the node's
stop flag (write 1 to end the run); every other name is an entry of `data()` or `state()`. A
name that would bind to two of these (a port and a data entry, say) is refused when the node is
planned. An input is direct feedthrough exactly when `step` or `output` takes it, so the
declaration cannot drift from the code.

**Optional ports.** A block whose ports depend on its parameters (a reset input only when
`external_reset: level`, say) lists every port it can have in `optional_ports`, and `ports()`
returns those a configuration has. Its functions may take any of them: where the configuration
lacks one, an input reads zeros and an output is written to a buffer nobody reads, so one
signature serves every configuration.

**Backends.** A type whose configurations run differently (`emg_source` reading a DAQ channel
at frame boundaries instead of sampling its input in the kernel) returns, from
`implementation(params)`, the class that runs this configuration: an I/O block that declares
`implements = TheType`, so it shares the type's name, parameters and documentation and is not
registered itself.

The class docstring is the block's documentation (first line: what it computes, with the paper's
equation number; then the equation); `rehabflow blocks show TYPE` prints it with the ports,
parameters, sample time, feedthrough and states, all read from the declaration.
"""
from __future__ import annotations

import hashlib
import inspect
import threading
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import ClassVar

import numpy as np

from ..signals import EmergencyStop
from .compiled import FUNCTION_ROLES, Compiled
from .params import Param
from .ports import In, Out, port_arg

_REGISTRY: dict[str, type["Block"]] = {}


# ------------------------------------------------------------------------- the contract
def _no_event(kind: str, **fields) -> None:
    """Where a block's events go when nothing listens (a simulation, a test)."""


def _no_age() -> float:
    return 0.0


def _no_lab(path, params, device, ports):
    raise RuntimeError("a simulated device's lab runs only within a run (RunContext.lab_model)")


@dataclass
class RunContext:
    """What an I/O block knows about the run it is in, given when the run opens it.

    live: the run is paced by the wall clock and drives real devices; session: its id ("local"
    in one process); arming: whether an actuator that needs arming (a stimulator) may arm:
    "never" (a simulation, `--shadow`), "auto" (`--arm`: as soon as its gate opens) or
    "operator" (when the operator says so: `operator_armed` is set); emit(kind, **fields): an
    event the terminal shows and the recording keeps (a limit hit, arming, a device error),
    callable from any thread; estop: tripped when the run must stop stimulating now (its
    `reason` says why), to trip too when a device fails (the node tells the rest of the
    session); shadow: the run's actuators are disarmed (they drive nothing, and record what
    they would have sent); inputs_age(): seconds since the node's inputs from other nodes last
    all arrived by their deadline (0 when the node has none, or the run is not live)."""

    live: bool = False
    session: str = "local"
    frame: int = 0                    # the run's frame, base-rate samples (0: not known yet)
    t0: float | None = None           # live: the monotonic instant sample 0 was due (at start())
    arming: str = "never"
    shadow: bool = False              # every actuator disarmed: record what would have been sent
    emit: object = _no_event
    #: runs a simulated device's lab graph (pipeline.runtime.lab.LabModel, given by the run:
    #: blocks never import the runtime)
    lab_model: object = _no_lab
    #: the operator said arm (arming "operator"): set by the terminal's key or `rehabflow arm`
    operator_armed: threading.Event = field(default_factory=threading.Event)
    #: an emergency stop (Space, `rehabflow estop`, the session's estop topic, Ctrl-C or SIGTERM
    #: arriving, a node of the session lost, a device error): an actuator stops at once,
    #: whatever its thread
    estop: EmergencyStop = field(default_factory=EmergencyStop)
    inputs_age: object = _no_age


@dataclass
class BlockContext:
    """What a block instance knows about its place in the graph, after width/rate resolution
    (and, for an I/O block, about the run it is in: `run`)."""

    name: str
    rate: float | None          # Hz; None for a constant (rate-free) signal
    base_rate: float
    in_widths: dict = field(default_factory=dict)
    out_widths: dict = field(default_factory=dict)
    in_dtypes: dict = field(default_factory=dict)
    out_dtypes: dict = field(default_factory=dict)
    in_rates: dict = field(default_factory=dict)
    run: RunContext = field(default_factory=RunContext)

    @property
    def fs(self) -> float:
        """The block's sample rate in Hz (the base rate for a rate-free block)."""
        return self.rate if self.rate is not None else self.base_rate


class Block:
    """The base class of every block type: declarations as class attributes, the per-frame
    shape rules as methods (ports, widths, dtypes, check, data, state) and the per-sample
    computation as @compiled functions; an instance is one block of a graph with its parameter
    values in `p` (see the module docstring for the whole contract)."""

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

    #: every port a block whose ports() depends on its parameters can have (see "Optional
    #: ports" above); its compiled functions may take any of them
    optional_ports: ClassVar[tuple] = ()

    #: set on a class that runs one configuration of another block type (its `implementation`):
    #: it has that type's name and parameters and is not registered itself
    implements: ClassVar[type | None] = None

    # the @compiled functions' argument names (inherited ones too), filled in by __init_subclass__
    _fn_args: ClassVar[dict] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        fn_args = dict(cls._fn_args)  # inherited functions keep their argument names
        for name, value in vars(cls).items():
            if isinstance(value, Compiled):
                if name not in FUNCTION_ROLES:
                    raise TypeError(f"block class {cls.__name__}: @compiled function '{name}' is none of "
                                    f"{', '.join(FUNCTION_ROLES)} (a helper is a module function "
                                    "marked @compiled_helper)")
                fn_args[name] = value.args
            elif name in FUNCTION_ROLES and inspect.isfunction(value):
                raise TypeError(f"block class {cls.__name__}: mark {name}() @compiled (from "
                                "pipeline.block): it is compiled into the node kernel")
        cls._fn_args = fn_args
        if cls.implements is not None:      # one configuration of a registered type
            cls.type, cls.domain, cls.params = cls.implements.type, cls.implements.domain, cls.implements.params
            return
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

    @classmethod
    def implementation(cls, params: SimpleNamespace) -> type["Block"]:
        """The class that runs a block of this type with these parameter values: the type
        itself, unless a configuration runs differently (a device backend reads hardware at
        frame boundaries: an I/O block whose `implements` is this type)."""
        return cls

    def __init__(self, name: str, params: SimpleNamespace, folder: str | None = None):
        self.name = name
        self.p = params
        #: the folder of the graph file that declares the block (None: in-memory graph)
        self.folder = folder

    def path(self, text: str):
        """A file parameter as a path: relative names are relative to the declaring graph file."""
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

    def check_change(self, param: str, old, new, armed: bool) -> None:
        """Whether a change of `param` from `old` to `new` (both coerced, and `new` already past
        the load-time checks) may take effect while the block runs (`rehabflow set`); raise
        ParamError(param, reason, allowed) to refuse it given the block's live state. `armed`:
        the run's actuators may be driving the world now (a live run allowed to arm, not a
        shadow run), so a stimulation limit may only be narrowed. Called on the instance in
        force (an I/O block's is the open one). Default: any value the load-time checks accept."""

    def lookahead(self) -> int:
        """How many of its own future output samples the block knows from its state alone
        (a delay of N samples knows N). A block with a lookahead defines `ahead(...)`, which
        writes those samples into its output port's argument, here a (rows × width) frame,
        without changing the state. The engine uses it to carry feedback across nodes: the
        consumer receives the next frame before the producer has computed it."""
        return 0

    def longest_frame(self, rate: float) -> int | None:
        """The longest frame, in samples of the block's rate (`rate`, Hz), the block can run in
        (None: any): e.g. an analogue output D samples ahead of its writes, or a stream's reader
        that must notice within a frame that it stopped. A simulation chooses its frame within
        it (pipeline.validation.simulation_frame)."""
        return None

    # -- introspection used by the compiler and the docs --
    @classmethod
    def functions(cls) -> dict[str, tuple[str, ...]]:
        return dict(cls._fn_args)

    @classmethod
    def raising_functions(cls) -> set[str]:
        """The per-sample functions whose code can raise (with error_model="numpy" and no
        bounds checks, only an explicit raise can): the kernel records which block it is
        running only before those, so that a failure names its block at no cost to the rest."""
        return {name for name in cls._fn_args if cls.compiled_function(name).can_raise()}

    @classmethod
    def compiled_function(cls, name: str) -> Compiled:
        """The @compiled function of this role, defined here or inherited."""
        for klass in cls.__mro__:
            value = vars(klass).get(name)
            if isinstance(value, Compiled):
                return value
        raise KeyError(name)

    @classmethod
    def optional_port(cls, arg: str) -> In | Out | None:
        """The optional port an argument name binds to, if the block declares one."""
        return next((p for p in cls.optional_ports
                     if port_arg(p.name, isinstance(p, In)) == arg), None)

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



class IOBlock(Block):
    """A block that touches the outside world (a device, a file, the console, a viewer).

    It runs in plain Python at the edge of its node, exchanging frames with the compiled kernel:
    a source's `produce(k0, n)` returns, per output port, its samples for base-rate samples
    k0 … k0+n-1 (rows = the port's ticks in that range) before the kernel runs; a sink's
    `consume(k0, n, frames)` receives its inputs' samples after the kernel has run. A block is
    either a source (no inputs) or a sink (no outputs).

    Life cycle, the same in every run (in-process or a node over zenoh, simulated or live):
    `live_check(ctx)` before anything opens when the run is live (a device that must exist, a
    safe value that must be declared: raise ParamError); `open(ctx)` before the first frame;
    frames; then, however the run ends (its last sample, a stop, an error, Ctrl-C, SIGTERM),
    `safe()` — an actuator's outputs go to their safe state first — and `close()`. `status()`
    describes the block's state while it runs (the terminal, `rehabflow status`).
    """

    io = True
    sample_time = "inherited from the inputs (sinks), or the base rate / rate: (sources)"
    #: it drives something attached to the world (a valve, a stimulator): its safe state matters
    actuator: ClassVar[bool] = False

    def live_check(self, ctx: BlockContext) -> None:
        """Rules that hold only for a live run (the device, its safe value); raise ParamError."""

    def open(self, ctx: BlockContext) -> None:
        self.ctx = ctx

    def start(self) -> None:
        """A live run starts now: ctx.run.t0 is the instant sample 0 was due (start hardware
        tasks here, not in open(), so they start with the session's clock)."""

    def produce(self, k0: int, n: int) -> dict:
        raise NotImplementedError

    def consume(self, k0: int, n: int, frames: dict) -> None:
        pass

    def apply_change(self, param: str, params: SimpleNamespace) -> None:
        """A parameter change takes effect now, between frames (`--change`, `rehabflow set`):
        `params` are the block's parameters with the new value of `param`, checked. The open
        instance is kept (its device stays open). Default: they replace `self.p`; a block that
        derives something from a parameter at open() and lets it change overrides this."""
        self.p = params

    def safe(self) -> None:
        """Put the block's outputs in their safe state now (valves vented, stimulation off).
        Called once however a run ends, before close(); it must not raise (it may be called
        when open() failed half-way)."""

    def close(self) -> None:
        pass

    def status(self) -> dict:
        """A few facts about the block's state for the terminal and `rehabflow status`, e.g.
        {"state": "acquiring", "late": 0}; plain JSON values."""
        return {}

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
