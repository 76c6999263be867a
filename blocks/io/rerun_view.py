import time

import numpy as np

from pipeline.block import In, IOBlock, Param, ParamError


class RerunView(IOBlock):
    """Shows its inputs in rerun: a viewer it spawns, a gRPC server viewers connect to, a file.

    panel_i(t) = in_i(k),   t = k / rate  (the sample clock, timeline "t")
    Each input is one panel (a vector input one series per element): `plot` lines, points,
    events (a marker where the input turns nonzero) or text (its value where it changes). The
    samples are gathered into batches of `batch` seconds of sample clock and sent as columns
    from the viewer's own thread, never from the kernels'. When the viewer falls behind
    (`when_behind`): wait holds the session back (a file stays complete), drop leaves the batch
    out and counts it (a live session never waits), auto waits while the run goes faster than
    the wall clock (a simulation) and drops while it follows it (live). Servers listen on
    127.0.0.1 unless `bind` says otherwise. For a whole graph without a block, use
    `rehabflow run --view / --rrd`.
    """

    type = "rerun_view"
    domain = "io"
    params = (Param("inputs", "int", default=1, range="[1, 64]", doc="number of inputs in1..inN"),
              Param("names", "data", default=None, doc="a name per input (default: the inputs' port names)"),
              Param("plot", "choice", default="lines", choices=("lines", "points", "events", "text"),
                    doc="how every input is shown"),
              Param("to", "choice", default="file", choices=("file", "viewer", "serve", "file+viewer"),
                    doc="file: an .rrd; viewer: spawn the rerun viewer; serve: a gRPC server"),
              Param("file", "string", default="view.rrd", doc="the .rrd (relative to the graph file)"),
              Param("port", "int", default=0, range="[0, 65535]", doc="the gRPC server's port (0: a free one)"),
              Param("bind", "string", default="127.0.0.1", doc="the address the gRPC server listens on"),
              Param("batch", "float", default=0.1, unit="s", range="(0, 10]",
                    doc="sample-clock time gathered before a batch is logged"),
              Param("when_behind", "choice", default="auto", choices=("auto", "wait", "drop"),
                    doc="what the session does when the viewer falls behind"))
    sample_time = "inherited from the inputs"

    def ports(self):
        return [In(f"in{i + 1}", dtype="any") for i in range(self.p.inputs)], []

    def check(self, ctx):
        names = self._names()
        if len(names) != self.p.inputs or len(set(names)) != len(names) or not all(
                isinstance(n, str) and n and "/" not in n for n in names):
            raise ParamError("names", f"expected {self.p.inputs} different names without '/', got {self.p.names!r}",
                             f"a list of {self.p.inputs} names, e.g. [emg, alpha]")

    def _names(self) -> list:
        if self.p.names is None:
            return [f"{self.name}.in{i + 1}" for i in range(self.p.inputs)]
        return list(self.p.names) if isinstance(self.p.names, (list, tuple)) else [self.p.names]

    def open(self, ctx):
        # here: rerun costs ~0.5 s to import, and only a graph with this block needs it
        from pipeline.view.blueprint import blueprint
        from pipeline.view.facts import GraphFacts, SignalFacts
        from pipeline.view.layout import Layout, Panel
        from pipeline.view.logger import FrameLogger
        from pipeline.view.sinks import Targets, open_stream
        from pipeline.view.worker import LoggingThread
        self.ctx = ctx
        self.signals = {}
        for i, name in enumerate(self._names()):
            port = f"in{i + 1}"
            self.signals[port] = SignalFacts(name, ctx.fs, ctx.in_widths.get(port, 1), ctx.in_dtypes.get(port, "float64"))
        facts = GraphFacts(self.name, ctx.base_rate, {}, [], {s.name: s for s in self.signals.values()})
        layout = Layout([Panel(s.name, self.p.plot, [s.name]) for s in self.signals.values()])
        to = self.p.to
        targets = Targets(spawn="viewer" in to, rrd=self.path(self.p.file) if "file" in to else None,
                          serve_port=self.p.port if to == "serve" else None, bind=self.p.bind)
        self.stream, self.url = open_stream(targets, "rehabflow", self.name, blueprint(layout))
        logger = FrameLogger(self.stream, layout, facts)
        logger.begin()
        self.worker = LoggingThread(logger, paced=self.p.when_behind == "drop")
        self.worker.start()
        self.ratio = int(round(ctx.base_rate / ctx.fs))
        self.pending = {port: [] for port in self.signals}
        self.pending_first = None
        self.pending_rows = 0
        self.started = (time.monotonic(), None)

    def consume(self, k0, n, frames):
        if not len(frames["in1"]):
            return
        first = -(-k0 // self.ratio)
        if self.pending_first is None:
            self.pending_first = first
        for port, rows in frames.items():
            self.pending[port].append(np.array(rows, copy=True))
        self.pending_rows += len(frames["in1"])
        if self.pending_rows >= self.p.batch * self.ctx.fs:
            self._hand_over(first + len(frames["in1"]))

    def _hand_over(self, end: int) -> None:
        """Queue the gathered samples as one batch (choosing, for auto, wait or drop)."""
        batch = {self.signals[port].name: (self.pending_first, np.concatenate(parts))
                 for port, parts in self.pending.items() if parts}
        if self.p.when_behind == "auto":
            self.worker.paced = not self._faster_than_wall_clock(end)
        self.worker.put(batch)
        self.pending = {port: [] for port in self.signals}
        self.pending_first, self.pending_rows = None, 0

    def _faster_than_wall_clock(self, end: int) -> bool:
        wall0, _ = self.started
        return end / self.ctx.fs > 2.0 * (time.monotonic() - wall0) + self.p.batch

    def close(self):
        if not hasattr(self, "worker"):
            return
        if self.pending_rows:
            self._hand_over(self.pending_first + self.pending_rows)
        self.worker.finish()
        self.stream.flush()
        if self.p.to != "serve":
            self.stream.disconnect()

    def status(self):
        if not hasattr(self, "worker"):
            return {"state": "closed"}
        return {"state": "viewing", "dropped_batches": self.worker.dropped,
                "failure": str(self.worker.failure) if self.worker.failure else ""}
