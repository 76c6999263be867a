"""lsl_out: signals of the graph published as a Lab Streaming Layer stream."""
from __future__ import annotations

import numpy as np

from pipeline.block import In, Param, ParamError

from . import lsl_config
from .backend_block import BackendBlock
from .lsl_outlet import FORMATS, OutletWriter


class LslOut(BackendBlock):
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
    listening), else it stops before it starts. close() gives liblsl half a second to deliver
    what it still queues. backend simulated publishes nothing (no network), counts the samples.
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
        lsl_config.check_installed(self.p.backend)

    def channel_labels(self, ctx) -> list[str]:
        """The declared labels, or in1, in2.1, in2.2, … (one-based elements of wide inputs)."""
        if self.p.labels:
            return list(self.p.labels)
        out = []
        for i in range(self.p.inputs):
            width = ctx.in_widths.get(f"in{i + 1}") or 1
            out += [f"in{i + 1}"] if width == 1 else [f"in{i + 1}.{j + 1}" for j in range(width)]
        return out

    def open(self, ctx):
        self.ctx = ctx
        self.ratio = int(round(ctx.base_rate / ctx.fs))
        if self.p.backend == "simulated":
            self.backend = SimulatedOutlet()
        else:
            self.backend = OutletWriter(self.p, self.name)
        self.backend.open(ctx, self.channel_labels(ctx))   # a missing consumer: before the run

    def consume(self, k0, n, frames):
        parts = [np.asarray(frames[f"in{i + 1}"]) for i in range(self.p.inputs)]
        rows = len(parts[0])
        if rows:
            samples = np.concatenate([part.reshape(rows, -1) for part in parts], axis=1)
            self.backend.push(k0, n, -(-k0 // self.ratio), samples)



class SimulatedOutlet:
    """backend simulated: counts what it would publish, opens nothing."""

    def __init__(self):
        self.sent = 0

    def open(self, ctx, labels: list[str]) -> None:
        pass

    def push(self, k0: int, n: int, first: int, samples: np.ndarray) -> None:
        self.sent += len(samples)

    def status(self) -> dict:
        return {"state": "simulated", "sent": self.sent}

    def close(self) -> None:
        pass
