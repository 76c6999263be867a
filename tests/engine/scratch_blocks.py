"""Block types that exist only for the engine's own tests (registered by the `scratch_blocks`
fixture for one test at a time, so the library's registry stays the shipped one).

They are module attributes because a generated kernel imports the block classes it calls.
"""
import gc
import time

import numpy as np

from pipeline.block import Block, In, IOBlock, Out, Param, ParamError, compiled, compiled_helper, registry

PULSE = In("pulse", width=1, doc="added to the output where the port exists")
ECHO = Out("echo", width=1, doc="the sum, where the port exists")


@compiled_helper
def _twice(x):
    return 2.0 * x


@compiled_helper
def _check_positive(x):
    if x < 0.0:
        raise ValueError("negative input")
    return x


class ScratchOptional(Block):
    """Adds an optional input to its input, and writes an optional echo of the sum.

    y(k) = u(k) + pulse(k)    (pulse = 0 where the port is absent)
    """

    type = "scratch_optional"
    domain = "scratch"
    params = (Param("with_ports", "bool", default=False, doc="the pulse input and echo output exist"),)
    optional_ports = (PULSE, ECHO)

    def ports(self):
        extra_in, extra_out = ([PULSE], [ECHO]) if self.p.with_ports else ([], [])
        return [In("in", width=1)] + extra_in, [Out("out", width=1)] + extra_out

    @compiled
    def step(u, pulse, y, echo):
        y[0] = u[0] + pulse[0]
        echo[0] = y[0]


class ScratchClash(Block):
    """Its data() entry has the name of its input port: refused when the node is planned.

    y(k) = u(k)
    """

    type = "scratch_clash"
    domain = "scratch"
    inputs = (In("in"),)
    outputs = (Out("out"),)

    def data(self, ctx):
        return {"u": np.zeros(1)}

    @compiled
    def step(u, y):
        for j in range(y.size):
            y[j] = u[j]


class ScratchUnbound(Block):
    """Takes an argument that is nothing of the block's.

    y(k) = u(k)
    """

    type = "scratch_unbound"
    domain = "scratch"
    inputs = (In("in"),)
    outputs = (Out("out"),)

    @compiled
    def step(u, y, gain):
        y[0] = u[0] * gain


class ScratchRaises(Block):
    """Doubles its input (a helper), and refuses a negative one (through a helper that raises).

    y(k) = 2 u(k), u(k) ≥ 0
    """

    type = "scratch_raises"
    domain = "scratch"
    inputs = (In("in", width=1),)
    outputs = (Out("out", width=1),)

    @compiled
    def step(u, y):
        y[0] = _twice(_check_positive(u[0]))


class ScratchDelay(Block):
    """A one-sample delay with an output and an update function (documentation example).

    y(k) = x,  x ← u(k)
    """

    type = "scratch_delay"
    domain = "scratch"
    params = (Param("initial", "float", default=0.5, unit="V", range="[-10, 10]", doc="first output"),)
    inputs = (In("in", width=1, doc="what comes out one sample later", unit="V"),)
    outputs = (Out("out", width=1, doc="the delayed input", unit="V"),)

    def state(self, ctx):
        """x: the held sample."""
        return {"x": np.full(1, self.p.initial)}

    @compiled
    def output(x, y):
        y[0] = x[0]

    @compiled
    def update(x, u):
        x[0] = u[0]


SCRATCH_TYPES = (ScratchOptional, ScratchClash, ScratchUnbound, ScratchRaises, ScratchDelay)

# defining a block class registers it: take them out again (the fixture puts them back per test)
for _cls in SCRATCH_TYPES:
    registry().pop(_cls.type)


class ScratchActuator(IOBlock):
    """A stand-in for a device a live run drives: it notes every frame, its safe state and its
    closing in a journal file (so a test in another process can read them), and can take
    `delay` seconds per frame (a device that stalls, or a node that overruns).

    journal lines: "open", "frame K0 N", "safe", "close"; with note_heap, "frame K0 N frozen" or
    "frame K0 N collected" (whether its process's objects were out of the garbage collector's
    passes: pipeline/heap.py)
    """

    type = "scratch_actuator"
    domain = "scratch"
    actuator = True
    params = (Param("journal", "string", doc="file the block appends its calls to"),
              Param("delay", "float", default=0.0, unit="s", range="[0, 10]", doc="sleep per frame"),
              Param("safe_value", "float", default=0.0, doc="written by safe()"),
              Param("refuse_live", "bool", default=False, doc="live_check refuses the run"),
              Param("note_heap", "bool", default=False, doc="each frame's line says whether the heap was frozen"))
    inputs = (In("in", width=1),)

    def live_check(self, ctx):
        if self.p.refuse_live:
            raise ParamError("refuse_live", "the device is not connected", "a connected device")

    def open(self, ctx):
        self.ctx = ctx
        self._note("open")

    def consume(self, k0, n, frames):
        if self.p.delay:
            time.sleep(self.p.delay)
        heap = (" frozen" if gc.get_freeze_count() else " collected") if self.p.note_heap else ""
        self._note(f"frame {k0} {n}{heap}")

    def safe(self):
        self._note(f"safe {self.p.safe_value:g}")

    def close(self):
        self._note("close")

    def status(self):
        return {"state": "driving"}

    def _note(self, text: str) -> None:
        with open(self.p.journal, "a", encoding="utf-8") as journal:
            journal.write(text + "\n")


SCRATCH_TYPES = SCRATCH_TYPES + (ScratchActuator,)
for _cls in (ScratchActuator,):
    registry().pop(_cls.type)


class ScratchDial(IOBlock):
    """A sink with a tunable setting: it notes (sample, setting) per frame in `seen`, and fails
    a frame that reaches an instance it did not open (a change must keep the open instance).
    """

    type = "scratch_dial"
    domain = "scratch"
    params = (Param("setting", "float", default=1.0, tunable=True, doc="noted with each frame"),)
    inputs = (In("in", width=1),)
    seen: list = []

    def open(self, ctx):
        self.ctx = ctx
        self.opened = True

    def consume(self, k0, n, frames):
        if not getattr(self, "opened", False):
            raise RuntimeError("a frame reached an instance that was never opened")
        ScratchDial.seen.append((k0, self.p.setting))


SCRATCH_TYPES = SCRATCH_TYPES + (ScratchDial,)
registry().pop(ScratchDial.type)


class ScratchTrouble(IOBlock):
    """A source of zeros that makes trouble for its node from `at` seconds of sample clock on:
    stall (one produce() that sleeps `seconds`: a hung loop), slow (every produce() sleeps
    `seconds`: frames overrun), raise (an exception: the run fails). `began` is the monotonic
    instant the trouble began (for tests that time what follows).

    y(k) = 0
    """

    type = "scratch_trouble"
    domain = "scratch"
    params = (Param("trouble", "choice", default="stall", choices=("stall", "slow", "raise")),
              Param("at", "float", default=1.0, unit="s", range="[0, inf)", doc="when the trouble begins"),
              Param("seconds", "float", default=0.5, unit="s", range="[0, 10]", doc="stall / slow: how long"))
    outputs = (Out("out", width=1),)
    began: float | None = None          # the last run's (class-wide: the test has no instance)

    def open(self, ctx):
        self.ctx, self.troubled = ctx, False
        ScratchTrouble.began = None

    def produce(self, k0, n):
        if k0 >= self.p.at * self.ctx.base_rate and (not self.troubled or self.p.trouble == "slow"):
            if not self.troubled:
                self.troubled, ScratchTrouble.began = True, time.monotonic()
            if self.p.trouble == "raise":
                raise RuntimeError("the scratch source failed on purpose")
            time.sleep(self.p.seconds)
        ratio = round(self.ctx.base_rate / self.ctx.fs)
        return {"out": np.zeros((-(-(k0 + n) // ratio) - -(-k0 // ratio), 1))}     # one row per tick


SCRATCH_TYPES = SCRATCH_TYPES + (ScratchTrouble,)
registry().pop(ScratchTrouble.type)
