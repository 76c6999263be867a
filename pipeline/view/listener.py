"""`rehabflow run --view / --rrd`: a session listener that shows any graph in rerun, with the
layout made for it, without editing the graph.

It receives every tapped frame (the layout's signals: the runner taps them), copies it and
hands it to the viewer's own thread (pipeline/view/worker.py), so that logging never runs on
the kernels' thread.
"""
from __future__ import annotations

from ..runtime import Listener
from ..validation import resolved_graph
from .blueprint import blueprint
from .facts import GraphFacts, SignalFacts, wires_of
from .layout import Layout, layout_for
from .logger import FrameLogger
from .sinks import Targets, open_stream
from .worker import LoggingThread


class ViewListener(Listener):
    """Logs a session's layout signals to rerun: a spawned viewer, a gRPC server, an .rrd."""

    def __init__(self, model, targets: Targets, paced: bool, recording_id: str | None = None):
        """paced: the run follows the wall clock (then a viewer that falls behind loses
        batches instead of slowing the session)."""
        self.facts: GraphFacts = facts_of_model(model)
        self.layout: Layout = layout_for(self.facts)
        self.targets = targets
        self.paced = paced
        self.recording_id = recording_id or model.name
        self.url: str | None = None
        self._stream = None
        self._thread: LoggingThread | None = None
        self._failure: BaseException | None = None

    @property
    def taps(self) -> list[tuple]:
        """The signals to tap for the layout, as (block, port)."""
        return [tuple(name.rsplit(".", 1)) for name in self.layout.signals()]

    @property
    def dropped(self) -> int:
        return self._thread.dropped if self._thread else 0

    @property
    def failure(self) -> BaseException | None:
        return self._failure or (self._thread.failure if self._thread else None)

    # -- Listener --
    def begin(self, session) -> None:
        self.start()

    def start(self) -> None:
        """Open the sinks and the viewer's thread (a session calls it through begin())."""
        if self._thread is not None:
            return
        self._stream, self.url = open_stream(self.targets, "rehabflow", self.recording_id, blueprint(self.layout))
        logger = FrameLogger(self._stream, self.layout, self.facts)
        logger.begin()
        self._thread = LoggingThread(logger, paced=self.paced)
        self._thread.start()

    def frame(self, k0: int, n: int, frames: dict) -> None:
        if self._thread is None:
            return
        batch = {f"{sig[0]}.{sig[1]}": (first, rows.copy()) for sig, (first, rows) in frames.items()
                 if len(rows)}
        if batch:
            self._thread.put(batch, (k0 / self.facts.base_rate, (k0 + n) / self.facts.base_rate))

    def end(self, result) -> None:
        """Log what is queued and flush the sinks (an .rrd is complete when this returns)."""
        if self._thread is None:
            return
        self._thread.finish()
        try:
            self._stream.flush()
        except RuntimeError as exc:     # the viewer went away (closed, crashed): the run is fine
            self._failure = exc
        if self.targets.serve_port is None:
            self._stream.disconnect()

    def close(self) -> None:
        """Stop serving (a gRPC server sink stays up for its viewers until then)."""
        if self._stream is not None:
            self._stream.disconnect()


def facts_of_model(model) -> GraphFacts:
    """The facts of a validated Model (a run about to be viewed)."""
    resolved = resolved_graph(model)
    signals = {}
    for block, port in model.signals():
        info = model.blocks[block]
        name = f"{block}.{port}"
        signals[name] = SignalFacts(name, model.signal_rate((block, port)), info.out_widths[port],
                                    info.out_dtypes[port])
    return GraphFacts(model.name, model.base_rate, resolved["blocks"], wires_of(resolved), signals,
                      list(model.flat.views))
