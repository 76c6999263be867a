"""lsl_out: signals of the graph published as a Lab Streaming Layer stream."""
from __future__ import annotations

import time

import numpy as np

from pipeline.block import In, IOBlock, Param, ParamError
from pipeline.errors import UserError

from . import lsl_config

FORMATS = ("double64", "float32")
#: how long close() lets liblsl send what it still queues before the outlet goes (destroying an
#: outlet at once dropped 2500 of a 4000-sample burst here; waiting 50 ms dropped none)
LINGER_S = 0.5


class LslOut(IOBlock):
    """Publishes signals as an LSL stream (outlet) for other lab software (a recorder, a viewer).

    stream sample k = [in1(k), …, inN(k)]   the inputs side by side, one channel per element
    The stream has the declared name, stream_type and source_id (default
    rehabflow:<block>:<name>), the block's rate as nominal rate, and in its description each
    channel's label and unit (`labels`, `units`). channel_format double64 carries float64
    samples bit for bit; float32 halves the bandwidth and rounds.
    Time stamps: LSL's local_clock (CLOCK_MONOTONIC on Linux, the clock LSL relates between
    hosts and LabRecorder aligns streams by), anchored once, at the first frame, to the instant
    sample 0 was due (the frame is released when its last sample is due), then advanced by the
    sample clock: t(k) = t₀ + k / rate. So they are exactly regular and follow the graph's
    sample clock, not the jitter of frame releases; in a simulation faster than real time they
    run ahead of local_clock.
    wait_for_consumer > 0: the run starts only once an inlet has connected (a recorder must be
    listening), else it stops before it starts. close() gives liblsl LINGER_S to deliver what it
    still queues. backend simulated publishes nothing (no network) and counts the samples.
    """

    type = "lsl_out"
    domain = "io"
    params = (
        Param("backend", "choice", default="lsl", choices=("lsl", "simulated"),
              doc="lsl: a real outlet; simulated: no network"),
        Param("name", "string", default="", doc="the stream's name"),
        Param("stream_type", "string", default="rehabflow", doc="the stream's type"),
        Param("source_id", "string", default="",
              doc="the stream's source_id ('' = rehabflow:<block>:<name>)"),
        Param("session_id", "string", default="",
              doc="the LSL session (SessionID) to publish in ('' = LSL's default session)"),
        Param("inputs", "int", default=1, range="[1, 64]", doc="number of inputs in1..inN"),
        Param("labels", "data", default=[],
              doc="one label per channel ([] = in1, in2.1, in2.2, …)"),
        Param("units", "data", default="", doc="one unit for every channel, or one per channel"),
        Param("channel_format", "choice", default="double64", choices=FORMATS,
              doc="the stream's sample format"),
        Param("wait_for_consumer", "float", default=0.0, unit="s", range="[0, inf)",
              doc="wait this long for an inlet before the run (0: do not wait)"),
    )
    inputs = (In("in1", dtype="any", doc="a signal to publish (any width)"),)

    @classmethod
    def implementation(cls, params):
        return SimulatedLslOut if params.backend == "simulated" else cls

    def ports(self):
        return [In(f"in{i + 1}", dtype="any") for i in range(self.p.inputs)], []

    def check(self, ctx):
        widths = [ctx.in_widths.get(f"in{i + 1}") or 1 for i in range(self.p.inputs)]
        channels = sum(widths)
        labels, units = self.p.labels, self.p.units
        if not isinstance(labels, list) or not all(isinstance(x, str) and x for x in labels):
            raise ParamError("labels", f"expected a list of labels, got {labels!r}", "a list of strings")
        if labels and len(labels) != channels:
            raise ParamError("labels", f"{len(labels)} labels for {channels} channels",
                             f"{channels} labels, or [] for the defaults")
        if isinstance(units, list):
            if len(units) != channels or not all(isinstance(x, str) for x in units):
                raise ParamError("units", f"expected {channels} units, got {units!r}",
                                 f"one string, or a list of {channels}")
        elif not isinstance(units, str):
            raise ParamError("units", f"expected a string or a list, got {units!r}", "a string")
        why = lsl_config.check_session_id(self.p.session_id)
        if why:
            raise ParamError("session_id", why, "letters, digits, _ . - (≤ 64), or ''")
        if self.p.backend == "lsl" and not self.p.name:
            raise ParamError("name", "an LSL stream needs a name", "name: e.g. rehabflow-alpha")

    def live_check(self, ctx):
        if lsl_config.pylsl_missing():
            raise ParamError("backend", "pylsl is not installed", f"{lsl_config.EXTRA_HINT}, "
                             "or backend: simulated")

    def channel_labels(self, ctx) -> list[str]:
        """The declared labels, or in1, in2.1, in2.2, … (one-based elements of wide inputs)."""
        if self.p.labels:
            return list(self.p.labels)
        out = []
        for i in range(self.p.inputs):
            width = ctx.in_widths.get(f"in{i + 1}") or 1
            out += [f"in{i + 1}"] if width == 1 else [f"in{i + 1}.{j + 1}" for j in range(width)]
        return out

    # -- the LSL backend --
    def open(self, ctx):
        self.ctx = ctx
        self.ratio = int(round(ctx.base_rate / ctx.fs))
        self.outlet, self.anchor, self.sent = None, None, 0
        self.state = "opening"
        pylsl = lsl_config.pylsl(self.p.session_id, self.name)
        self.clock = pylsl.local_clock
        labels = self.channel_labels(ctx)
        source_id = self.p.source_id or f"rehabflow:{self.name}:{self.p.name}"
        info = pylsl.StreamInfo(self.p.name, self.p.stream_type, len(labels), ctx.fs,
                                self.p.channel_format, source_id)
        info.set_channel_labels(labels)
        if self.p.units:
            units = self.p.units if isinstance(self.p.units, list) else [self.p.units] * len(labels)
            info.set_channel_units(units)
        info.desc().append_child("acquisition").append_child_value("manufacturer", "rehabflow") \
            .append_child_value("block", self.name)
        self.stream = f"{self.p.name!r} ({len(labels)} ch {self.p.channel_format} at {ctx.fs:g} Hz)"
        self.outlet = pylsl.StreamOutlet(info)
        wait = self.p.wait_for_consumer
        if wait > 0 and not self.outlet.wait_for_consumers(wait):
            self.outlet = None
            raise UserError(f"block '{self.name}': no LSL inlet connected to stream {self.stream} "
                            f"within {wait:g} s", block=self.name,
                            allowed="a consumer (a recorder, a viewer) connected before the run",
                            hint="start the recorder first, or wait_for_consumer: 0 to run without one")
        self.state = "publishing"

    def consume(self, k0, n, frames):
        parts = [np.asarray(frames[f"in{i + 1}"]) for i in range(self.p.inputs)]
        rows = len(parts[0])
        if not rows:
            return
        samples = np.concatenate([p.reshape(rows, -1) for p in parts], axis=1)
        first = -(-k0 // self.ratio)
        if self.anchor is None:       # sample 0 was due (k0 + n) base samples before now
            self.anchor = self.clock() - (k0 + n) / self.ctx.base_rate
        stamps = self.anchor + np.arange(first, first + rows) / self.ctx.fs
        self.outlet.push_chunk(samples, timestamp=stamps.tolist())
        self.sent += rows

    def status(self):
        out = {"state": getattr(self, "state", "closed"), "sent": getattr(self, "sent", 0)}
        if getattr(self, "outlet", None) is not None:
            out.update(stream=self.stream, consumers=self.outlet.have_consumers())
        return out

    def close(self):
        outlet, self.outlet = getattr(self, "outlet", None), None
        if outlet is not None and outlet.have_consumers():
            time.sleep(LINGER_S)
        del outlet                    # pylsl destroys the outlet (and its servers) here
        self.state = "closed"


class SimulatedLslOut(LslOut):
    """lsl_out with backend simulated: counts what it would publish, opens nothing."""

    implements = LslOut

    def open(self, ctx):
        self.ctx = ctx
        self.sent = 0
        self.state = "simulated"

    def consume(self, k0, n, frames):
        self.sent += len(frames["in1"])

    def close(self):
        pass
