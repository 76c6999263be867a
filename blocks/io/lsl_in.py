"""lsl_in: a Lab Streaming Layer stream into the graph, at the block's rate."""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from pipeline.block import IOBlock, Out, Param, ParamError
from pipeline.errors import UserError

from . import lsl_config
from .lsl_resolve import channel_indices, check_stream, describe, find_stream
from .stream_buffer import StreamBuffer

LATE = ("hold", "zeros")
ON_LOST = ("stop", "continue")
#: the quote that would end a value early in liblsl's XPath query
QUOTE = "'"


class LslIn(IOBlock):
    """Takes a live LSL stream (an EMG amplifier, a data glove, another lab tool) into the graph.

    y(k) = s(j₀ + k)[select]   the stream's samples in arrival order, the first frame taking
                               the newest ones (j₀: samples that arrived before it, skipped)
    The stream is found by name and/or stream_type (and source_id) within resolve_timeout, in
    the LSL session session_id; its nominal rate must be the block's rate and its channel count
    `channels`, else the run stops before it starts, saying what was looked for and seen.
    select picks channels by one-based index or by the labels of the stream's description.
    Each frame takes exactly the rows it needs from the block's buffer:
      late     samples not there yet: the frame waits up to `deadline` for them (0: not at
               all), then fills them with the last sample, held (zeros before the first), or
               with zeros (late: zeros). Counted as missing. Filled rows do not consume the
               stream: samples that arrive late go to the next frames.
      backlog  samples waiting beyond max_backlog (the source's clock runs fast, or a burst)
               are dropped, oldest first, and counted: the block's delay stays bounded.
      lost     no sample for lost_after seconds (or liblsl reports the source gone): reported,
               counted, and the run stops (on_lost: stop) or goes on filling by `late`, without
               waiting (continue); a stream with a source_id that comes back is taken again.
    The wall clock decides only how long to wait and when a stream is lost, never a value.
    backend simulated stands in for the stream (no network): Gaussian noise of standard
    deviation `level` from numpy's PCG64 seeded with `seed`, the same bytes on every run.
    LSL is loaded with rehabflow's confined configuration (README "Lab Streaming Layer").
    """

    type = "lsl_in"
    domain = "io"
    acquisition = True      # the outside world: a replay plays the recorded samples instead
    params = (
        Param("backend", "choice", default="lsl", choices=("lsl", "simulated"),
              doc="lsl: a real stream; simulated: seeded noise, no network"),
        Param("channels", "int", range="[1, inf)", doc="the stream's channel count (checked)"),
        Param("name", "string", default="", doc="the stream's name ('' = any)"),
        Param("stream_type", "string", default="", doc="the stream's type, e.g. EMG ('' = any)"),
        Param("source_id", "string", default="", doc="the stream's source_id ('' = any)"),
        Param("session_id", "string", default="",
              doc="the LSL session (SessionID) to look in ('' = LSL's default session)"),
        Param("select", "data", default=[],
              doc="channels to output: one-based indices or labels ([] = all)"),
        Param("late", "choice", default="hold", choices=LATE,
              doc="samples still missing at the deadline: hold the last sample, or zeros"),
        Param("deadline", "float", default=0.1, unit="s", range="[0, inf)",
              doc="how long a frame waits for its samples (0: fill at once)"),
        Param("max_backlog", "float", default=0.1, unit="s", range="[0, inf)",
              doc="samples waiting beyond this are dropped, oldest first"),
        Param("lost_after", "float", default=1.0, unit="s", range="(0, inf)",
              doc="no sample for this long: the stream is lost"),
        Param("on_lost", "choice", default="stop", choices=ON_LOST,
              doc="a lost stream stops the run, or the block goes on filling by late"),
        Param("resolve_timeout", "float", default=5.0, unit="s", range="(0, inf)",
              doc="how long to look for the stream before the run"),
        Param("seed", "int", default=0, range="[0, inf)", doc="simulated: the noise's seed"),
        Param("level", "float", default=1.0, range="[0, inf)",
              doc="simulated: the noise's standard deviation (the stream's units)"),
    )
    outputs = (Out("out", doc="the stream's samples (width: len(select), else channels), in its units"),)
    sample_time = "the base rate, or rate: (the stream's nominal rate must equal it)"

    @classmethod
    def implementation(cls, params):
        return SimulatedLslIn if params.backend == "simulated" else cls

    def output_widths(self, in_widths):
        select = self.p.select
        return {"out": len(select) if isinstance(select, list) and select else self.p.channels}

    def check(self, ctx):
        _check_select(self.p.select, self.p.channels)
        why = lsl_config.check_session_id(self.p.session_id)
        if why:
            raise ParamError("session_id", why, "letters, digits, _ . - (≤ 64), or ''")
        if self.p.backend != "lsl":
            return
        if not (self.p.name or self.p.stream_type):
            raise ParamError("name", "give the stream's name or stream_type (or both)",
                             "name: the stream's name, stream_type: e.g. EMG")
        for param in ("name", "stream_type", "source_id"):
            if QUOTE in getattr(self.p, param):
                raise ParamError(param, f"{param} may not contain {QUOTE}", "a name without quotes")

    def live_check(self, ctx):
        if lsl_config.pylsl_missing():
            raise ParamError("backend", "pylsl is not installed", f"{lsl_config.EXTRA_HINT}, "
                             "or backend: simulated")

    # -- the LSL backend --
    def open(self, ctx):
        self.ctx = ctx
        self.ratio = int(round(ctx.base_rate / ctx.fs))
        self.inlet = None
        self.state = "resolving"
        self.received = self.missing = self.dropped = self.skipped = self.losses = 0
        self.started = False
        pylsl = lsl_config.pylsl(self.p.session_id, self.name)
        self.lost_error = pylsl.util.LostError
        info = find_stream(pylsl, name=self.p.name, stream_type=self.p.stream_type,
                           source_id=self.p.source_id, timeout=self.p.resolve_timeout,
                           block=self.name, where=lsl_config.config_in_effect())
        check_stream(info, rate=ctx.fs, channels=self.p.channels, block=self.name)
        self.stream = describe(info)
        # the inlet keeps what the block may still take (the backlog) and what a loss holds back
        buffered = max(1, math.ceil(self.p.max_backlog + self.p.lost_after))
        self.inlet = pylsl.StreamInlet(info, max_buflen=buffered, recover=True)
        try:
            labels = self.inlet.info(timeout=self.p.resolve_timeout).get_channel_labels() or []
            self.indices = channel_indices(self.p.select, labels, self.p.channels, self.name, self.stream)
            self.inlet.open_stream(timeout=self.p.resolve_timeout)
        except pylsl.util.TimeoutError:
            self.close()
            raise UserError(f"block '{self.name}': LSL stream {self.stream} was found but did not "
                            f"answer within {self.p.resolve_timeout:g} s", block=self.name,
                            hint="is its program still running? resolve_timeout gives it longer") from None
        except Exception:
            self.close()
            raise
        self.buffer = StreamBuffer(len(self.indices))
        self.backlog_limit = math.ceil(self.p.max_backlog * ctx.fs)
        self.last_arrival = time.monotonic()
        self.state = "streaming"

    def produce(self, k0, n):
        first = -(-k0 // self.ratio)
        rows = -(-(k0 + n) // self.ratio) - first
        if not rows:
            return {"out": np.zeros((0, self.buffer.width))}
        self.next_sample = first          # the block's sample index of the buffer's oldest row
        self._receive(rows, wait=False)
        if not self.started:            # start with the newest samples, not those since open()
            self.skipped = self.buffer.keep_newest(rows)
            self.started = True
        if len(self.buffer) < rows and self.p.deadline > 0 and self.state != "lost":
            self._receive(rows, wait=True)
        if len(self.buffer) < rows:
            self._check_lost()
        out, missing = self.buffer.take(rows, self.p.late)
        self.missing += missing
        self.dropped += self.buffer.drop_oldest_beyond(self.backlog_limit)
        return {"out": out}

    def _receive(self, rows: int, wait: bool) -> None:
        """Move what has arrived into the buffer; with wait, until it holds `rows` rows or the
        deadline has passed."""
        until = time.monotonic() + (self.p.deadline if wait else 0.0)
        while self.inlet is not None:
            need = rows - len(self.buffer)
            timeout = until - time.monotonic() if wait and need > 0 else 0.0
            try:
                samples, _ = self.inlet.pull_chunk(timeout=max(timeout, 0.0), min_samples=1,
                                                   max_samples=max(need, 1024), as_numpy=True)
            except self.lost_error:
                samples = None
            if samples is None:         # liblsl gives up on a source without a source_id
                self.inlet = None
                self._lose("liblsl reports its source gone")
                return
            if len(samples):
                self._arrived(samples)
            elif timeout <= 0.0:
                return

    def _arrived(self, samples: np.ndarray) -> None:
        self.buffer.push(samples[:, self.indices])
        self.received += len(samples)
        self.last_arrival = time.monotonic()
        if self.state == "lost":
            self.state = "streaming"
            self._report(f"LSL stream {self.stream} is back ({self.missing} samples filled so far)")

    def _check_lost(self) -> None:
        silent = time.monotonic() - self.last_arrival
        if self.state != "lost" and silent > self.p.lost_after:
            self._lose(f"no sample for {silent:.1f} s")

    def _lose(self, why: str) -> None:
        self.losses += 1
        self.state = "lost"
        at = f" at sample {self.next_sample + len(self.buffer)}"
        if self.p.on_lost == "stop":
            raise UserError(f"block '{self.name}': LSL stream {self.stream} was lost{at}: {why}",
                            block=self.name, allowed="on_lost: continue (fill by late) to go on without it")
        fill = "zeros" if self.p.late == "zeros" else "its last sample, held"
        self._report(f"LSL stream {self.stream} lost{at}: {why}; going on with {fill}")

    def _report(self, text: str) -> None:
        print(f"rehabflow: block '{self.name}' (lsl_in): {text}", file=sys.stderr, flush=True)

    def status(self):
        out = {"state": getattr(self, "state", "closed")}
        if hasattr(self, "buffer"):
            out.update(stream=self.stream, received=self.received, missing=self.missing,
                       dropped=self.dropped, skipped=self.skipped, losses=self.losses,
                       backlog=len(self.buffer))
        return out

    def close(self):
        inlet, self.inlet = getattr(self, "inlet", None), None
        if inlet is not None:
            inlet.close_stream()
        if getattr(self, "state", "closed") != "lost":
            self.state = "closed"


class SimulatedLslIn(LslIn):
    """lsl_in with backend simulated: seeded Gaussian noise instead of a stream, no network."""

    implements = LslIn

    def open(self, ctx):
        self.ctx = ctx
        self.ratio = int(round(ctx.base_rate / ctx.fs))
        self.width = self.output_widths({})["out"]
        self.generator = np.random.Generator(np.random.PCG64(self.p.seed))
        self.samples = 0

    def produce(self, k0, n):
        rows = -(-(k0 + n) // self.ratio) - -(-k0 // self.ratio)
        self.samples += rows
        return {"out": self.p.level * self.generator.standard_normal((rows, self.width))}

    def status(self):
        return {"state": "simulated", "samples": getattr(self, "samples", 0)}

    def close(self):
        pass


def _check_select(select, channels: int) -> None:
    """select: [] or a list of one-based indices within channels, or a list of labels."""
    allowed = f"a list of one-based indices 1 … {channels}, or of channel labels"
    if not isinstance(select, list):
        raise ParamError("select", f"expected a list, got {select!r}", allowed)
    if all(isinstance(i, int) and not isinstance(i, bool) for i in select):
        beyond = [i for i in select if not 1 <= i <= channels]
        if beyond:
            raise ParamError("select", f"index {beyond[0]} is not a channel of {channels}", allowed)
    elif not all(isinstance(label, str) and label for label in select):
        raise ParamError("select", "mixes indices and labels, or has an empty label", allowed)
