from pipeline.block import IOBlock, Out, Param, ParamError


class RecordedSignal(IOBlock):
    """Plays signals back from a recording, sample for sample (stands in for a source on replay).

    y(k) = the recorded sample k of each mapped signal
    `rehabflow replay` puts this block in place of the graph's acquisition blocks (and of
    blocks named with --map); each output port plays one recorded signal at its recorded rate
    and width, so the graph downstream computes exactly what it computed when recorded.
    """

    type = "recorded_signal"
    domain = "io"
    params = (Param("recording", "string", doc="path of the MCAP recording"),
              Param("signals", "data", doc="output port: recorded signal name (block.port)"))
    sample_time = "the recorded rate of its signals (set by replay)"

    def _recording(self):
        from pipeline.recording import load_cached   # here: mcap loads only for graphs that replay
        return load_cached(self.p.recording)

    def ports(self):
        if not isinstance(self.p.signals, dict) or not self.p.signals:
            raise ParamError("signals", "expected a mapping of port: recorded signal", "{out: emg.out}")
        rec = self._recording()
        outs = []
        for port, name in self.p.signals.items():
            if name not in rec.signals:
                raise ParamError("signals", f"the recording has no signal '{name}'",
                                 ", ".join(sorted(rec.signals)))
            sig = rec.signals[name]
            outs.append(Out(port, width=sig.width, dtype=sig.dtype))
        return [], outs

    def open(self, ctx):
        self.ctx = ctx
        rec = self._recording()
        self.data = {}
        for port, name in self.p.signals.items():
            sig = rec.signals[name]
            if sig.gaps or (len(sig.index) and sig.index[0] != 0):
                raise ParamError("signals", f"recorded signal '{name}' is not complete from sample 0 "
                                 f"(gaps at {sig.gaps[:3]})", "a recording without gaps")
            self.data[port] = sig.data.reshape(len(sig.data), -1)
        self.ratio = int(round(ctx.base_rate / ctx.fs))

    def produce(self, k0, n):
        first = -(-k0 // self.ratio)
        rows = -(-(k0 + n) // self.ratio) - first
        out = {}
        for port, data in self.data.items():
            if first + rows > len(data):
                raise ParamError("signals", f"the recording ends at sample {len(data)} of "
                                 f"'{self.p.signals[port]}'", "a replay no longer than the recording")
            out[port] = data[first:first + rows]
        return out
