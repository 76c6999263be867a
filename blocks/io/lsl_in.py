"""lsl_in: a Lab Streaming Layer stream into the graph, at the block's rate."""
from __future__ import annotations

import numpy as np

from pipeline.block import Out, Param, ParamError

from . import lsl_config
from .backend_block import BackendBlock
from .lsl_inlet import LATE, ON_LOST, InletReader

#: the quote that would end a value early in liblsl's XPath query
QUOTE = "'"


class LslIn(BackendBlock):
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
    The wall clock decides only how long to wait and when a stream is lost, never a value. A
    run that is not live reads a real stream in real time too: its frame is at most lost_after.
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

    def longest_frame(self, rate: float) -> int | None:
        """A real stream arrives in real time, also in a simulation: a frame takes no more than
        lost_after of samples, so a stream that stops is noticed within a frame or two."""
        if self.p.backend == "simulated":
            return None
        return max(1, int(self.p.lost_after * rate))

    def live_check(self, ctx):
        lsl_config.check_installed(self.p.backend)

    def open(self, ctx):
        self.ctx = ctx
        self.ratio = int(round(ctx.base_rate / ctx.fs))
        if self.p.backend == "simulated":
            self.backend = SimulatedStream(self.p, self.output_widths({})["out"])
        else:
            self.backend = InletReader(self.p, self.name)
        self.backend.open(ctx.fs)      # finds and checks the stream: errors before the first frame

    def produce(self, k0, n):
        first = -(-k0 // self.ratio)
        rows = -(-(k0 + n) // self.ratio) - first
        return {"out": self.backend.take(first, rows)}



class SimulatedStream:
    """backend simulated: seeded Gaussian noise instead of a stream, no network."""

    def __init__(self, params, width: int):
        self.level, self.width = params.level, width
        self.generator = np.random.Generator(np.random.PCG64(params.seed))
        self.samples = 0

    def open(self, rate: float) -> None:
        pass

    def take(self, first: int, rows: int) -> np.ndarray:
        self.samples += rows
        return self.level * self.generator.standard_normal((rows, self.width))

    def status(self) -> dict:
        return {"state": "simulated", "samples": self.samples}

    def close(self) -> None:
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
