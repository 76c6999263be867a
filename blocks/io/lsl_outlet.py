"""lsl_out's LSL backend: a liblsl outlet with the block's description and sample-clock time
stamps (blocks/io/lsl_out.py documents them)."""
from __future__ import annotations

import time

import numpy as np

from pipeline.errors import UserError

from . import lsl_config

FORMATS = ("double64", "float32")
#: how long close() lets liblsl send what it still queues before the outlet goes (destroying an
#: outlet at once dropped 2500 of a 4000-sample burst here; waiting 50 ms dropped none)
LINGER_S = 0.5


class OutletWriter:
    """One lsl_out block's stream: the outlet made in open(), frames pushed with time stamps
    t(k) = t₀ + k / rate on LSL's local_clock, t₀ taken once at the first frame."""

    def __init__(self, params, block: str):
        self.p, self.block = params, block
        self.outlet, self.anchor, self.sent = None, None, 0
        self.state, self.stream = "opening", ""

    def open(self, ctx, labels: list[str]) -> None:
        p = self.p
        pylsl = lsl_config.pylsl(p.session_id, self.block)
        self.clock, self.ctx = pylsl.local_clock, ctx
        source_id = p.source_id or f"rehabflow:{self.block}:{p.name}"
        info = pylsl.StreamInfo(p.name, p.stream_type, len(labels), ctx.fs, p.channel_format, source_id)
        info.set_channel_labels(labels)
        if p.units:
            info.set_channel_units(p.units if isinstance(p.units, list) else [p.units] * len(labels))
        info.desc().append_child("acquisition").append_child_value("manufacturer", "rehabflow") \
            .append_child_value("block", self.block)
        self.stream = f"{p.name!r} ({len(labels)} ch {p.channel_format} at {ctx.fs:g} Hz)"
        self.outlet = pylsl.StreamOutlet(info)
        if p.wait_for_consumer > 0 and not self.outlet.wait_for_consumers(p.wait_for_consumer):
            self.outlet = None
            raise UserError(f"block '{self.block}': no LSL inlet connected to stream {self.stream} "
                            f"within {p.wait_for_consumer:g} s", block=self.block,
                            allowed="a consumer (a recorder, a viewer) connected before the run",
                            hint="start the recorder first, or wait_for_consumer: 0 to run without one")
        self.state = "publishing"

    def push(self, k0: int, n: int, first: int, samples: np.ndarray) -> None:
        """Publish the block's samples first … first+len(samples)-1 (base samples k0 … k0+n-1)."""
        if self.anchor is None:       # the frame is released when its last sample is due
            self.anchor = self.clock() - (k0 + n) / self.ctx.base_rate
        stamps = self.anchor + np.arange(first, first + len(samples)) / self.ctx.fs
        self.outlet.push_chunk(samples, timestamp=stamps.tolist())
        self.sent += len(samples)

    def status(self) -> dict:
        out = {"state": self.state, "sent": self.sent}
        if self.outlet is not None:
            out.update(stream=self.stream, consumers=self.outlet.have_consumers())
        return out

    def close(self) -> None:
        outlet, self.outlet = self.outlet, None
        if outlet is not None and outlet.have_consumers():
            time.sleep(LINGER_S)
        del outlet                    # pylsl destroys the outlet (and its servers) here
        self.state = "closed"
