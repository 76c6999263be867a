"""A session in one process: every node of a model, run frame by frame as fast as possible
(or paced), each input frame copied from the node that produced it.
"""
from __future__ import annotations

import queue
import time
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from ..block import RunContext
from ..changes import ParamChange
from ..compiler import plan_node
from ..compiler.parallel import load_kernels
from ..errors import Loc, UserError, did_you_mean, one_of
from ..heap import frozen_heap
from ..validation import Model, ahead_signals
from .ending import Ending, ending_of
from .lab import LabModel
from .listener import Result, _Collector
from .node import Node, RunFailure
from .pacing import LiveOptions, Pacer, pacing_priority
from .schedule import Schedule, ticks


class Session:
    """All nodes of a model in one process, run as fast as possible (or paced)."""

    #: listeners get the tapped signals in batches of about this much sample-clock time: the
    #: kernel appends them to its output arrays, so a frame costs no Python work per tap
    batch_seconds = 0.25

    def __init__(self, model: Model, taps: list | None = None, frame: int | None = None):
        """taps: the signals ("block.port" or (block, port)) listeners see; None = every output."""
        self.model = model
        self.frame = int(frame or model.frame)
        self.taps = self._taps(taps)
        self.batch_samples = max(self.frame, int(round(self.batch_seconds * model.base_rate)))
        consumed_elsewhere = {
            src for (dst, _), src in model.driver.items()
            if model.blocks[src[0]].node != model.blocks[dst].node}
        self.ahead = ahead_signals(model, self.frame)
        self.nodes: dict[str, Node] = {}
        self.startup = {"compile_seconds": 0.0, "cached": True}
        plans = {}
        for node in self._node_order():
            outputs = [s for s in model.signals()
                       if model.blocks[s[0]].node == node and (s in consumed_elsewhere or s in self.taps)]
            ahead = [s for s in outputs if s in self.ahead]
            batched = [s for s in outputs if s in self.taps and s not in consumed_elsewhere]
            plans[node] = plan_node(model, node, outputs, self.frame, ahead, batched, self.batch_samples)
        # what the cache lacks compiled on every CPU first (compiler/parallel.py)
        for (node, plan), kernel in zip(plans.items(), load_kernels(plans.values())):
            self.startup["compile_seconds"] += kernel.seconds
            self.startup["cached"] &= kernel.cached
            self.nodes[node] = Node(plan, kernel)
        self._producer = {p.signal: (node, p) for node in self.nodes.values() for p in node.outputs}
        self._ahead_producer = {p.signal: (node, p) for node in self.nodes.values() for p in node.plan.ahead}

    def _taps(self, taps) -> list[tuple]:
        if taps is None:
            return self.model.signals()
        return [resolve_signal(self.model, tap, "--tap") for tap in taps]

    def _node_order(self) -> list[str]:
        model = self.model
        deps = {n: set() for n in model.nodes}
        for (dst, _), src in model.driver.items():
            a, b = model.blocks[src[0]].node, model.blocks[dst].node
            if a != b and src not in self.ahead:     # a frame ahead: no need to wait for it
                deps[b].add(a)
        order, done = [], set()
        while len(order) < len(deps):
            ready = [n for n in deps if n not in done and deps[n] <= done]
            if not ready:
                raise AssertionError("node cycle survived validation")
            order.append(ready[0])
            done.add(ready[0])
        return order

    def node_of(self, block: str) -> Node:
        return self.nodes[self.model.blocks[block].node]

    def reset(self) -> None:
        for node in self.nodes.values():
            node.reset()

    def run(self, samples: int, listeners=(), keep: bool = True, changes=(),
            live: LiveOptions | None = None, start_at: float | None = None, warn=None,
            run: RunContext | None = None) -> Result:
        """Run base-rate samples 0 … samples-1.

        listeners see every tapped frame; keep=True also collects them into Result.signals.
        changes: ParamChange values applied exactly at their sample (frames are split there).
        live: a live run, paced at live.speed × real time by the monotonic clock from start_at
        (monotonic seconds; None: when everything is open), with its overrun policy; warn(text)
        hears of overruns (None: a simulation, as fast as possible). run: what the I/O blocks
        are told about the run (pipeline.block.RunContext: its arming, its emergency stop; made
        here when not given); before a live run's first frame every kernel runs once on its real
        shapes (Node.warm_up).
        However the run ends, the I/O blocks go to their safe state and close first, then every
        listener ends with the result so far and its Ending (the exception is raised again).
        """
        self.reset()
        for change in changes:
            self.check_change(change)
        collector = _Collector(self.taps) if keep else None
        listeners = list(listeners) + ([collector] if collector else [])
        progress = _Progress()
        pacer = None
        if live is not None and live.live:
            pacer = Pacer(self.model.base_rate, live.speed, self.frame, live.overrun, warn)
        delivery = _Delivery(self, listeners, pacer is not None)
        run = run or RunContext()           # the run's own, or one whose controls the caller holds
        run.live, run.emit, run.frame, run.lab_model = pacer is not None, delivery.emit, self.frame, LabModel
        run.arming = live.arming if pacer is not None else "never"      # a simulation never arms
        run.shadow = pacer is not None and live.shadow
        for listener in listeners:
            listener.begin(self)
        ending = Ending("failed", "the run did not start")
        try:
            if pacer is not None:             # every node's rules before any device opens
                for node in self.nodes.values():
                    node.live_check()
            for node in self.nodes.values():
                node.open(run)
            if pacer is not None:
                for node in self.nodes.values():
                    node.warm_up()
            # live: no garbage collection pause over the objects that exist before it starts
            # (collected first, at the ordinary priority)
            with (frozen_heap() if pacer is not None else nullcontext()), \
                    pacing_priority(live.priority if pacer is not None else "normal") as (spin, _):
                if pacer is not None:
                    pacer.spin = spin
                    pacer.t0 = time.monotonic() if start_at is None else start_at   # all open: it starts
                    for node in self.nodes.values():
                        node.start(pacer.t0)
                self._loop(samples, listeners, pacer, sorted(changes, key=lambda c: c.sample), progress, delivery)
            ending = Ending("stopped" if progress.stopped else "complete")
        except BaseException as exc:
            ending = ending_of(exc)
            raise
        finally:
            for node in self.nodes.values():
                node.close()                   # the devices safe first, then the listeners
                node.restore_parameters()      # the changes made while it ran leave the model
            delivery.deliver(progress.reached)  # what ran before an interruption is kept
            result = self._result(collector, progress, ending, pacer)
            for listener in listeners:
                listener.end(result)
        return result

    def check_change(self, change: ParamChange) -> None:
        self.node_of(change.block).check_param(change.block, change.param, change.value)

    def _loop(self, samples, listeners, pacer, changes, progress, delivery) -> None:
        progress.start = time.perf_counter()
        pending = list(changes)
        stoppable = [node for node in self.nodes.values() if node.plan.uses_stop]
        steps = [(node, node.stepper()) for node in self.nodes.values()]
        for node in self.nodes.values():
            if node.plan.ahead:
                node.step(0, 0)      # the first frame of each delay sent ahead: its initial state
        windows = Schedule(samples, self.frame, changes)
        hold = delivery.hold if delivery.per_frame else None      # (no call per frame for nothing)
        for w, (k0, n) in enumerate(windows):
            while pending and pending[0].sample <= k0:
                change = pending.pop(0)
                self.node_of(change.block).set_param(change.block, change.param, change.value)
                for listener in listeners:
                    listener.param_change(change)
            if k0 + n - delivery.batch_start > self.batch_samples and k0 > delivery.batch_start:
                delivery.deliver(k0)
            lateness = pacer.release(k0 + n) if pacer is not None else 0.0
            done = n
            for node in self.nodes.values():     # frames sent ahead, before anyone overwrites them
                for port in node.remote_inputs:
                    if port.signal in self._ahead_producer:
                        producer, out = self._ahead_producer[port.signal]
                        rows = ticks(k0, n, out.ratio)
                        node.input_frame(port)[:rows] = producer.ahead_frame(out, rows)
            for node, run_frame in steps:
                for port in node.remote_inputs:
                    if port.signal not in self._ahead_producer:
                        producer, out = self._producer[port.signal]
                        got = producer.output_frame(out)
                        node.input_frame(port)[: len(got)] = got
                try:
                    done = min(done, run_frame(k0, done))
                except (RunFailure, UserError):
                    raise
                except Exception as exc:     # a block raised inside the kernel
                    raise node.failure(exc) from exc
            if hold is not None:
                hold(k0, done)
            progress.reached = k0 + done
            if any(node.stop_requested for node in stoppable):
                progress.stopped = True
                break
            if pacer is not None:
                following = windows[w + 1] if w + 1 < len(windows) else (k0 + n, self.frame)
                delivery.timing.add(w, pacer.done(sum(following), lateness))

    def _result(self, collector, progress, ending, pacer) -> Result:
        signals, rates = {}, {}
        for sig in self.taps:
            name = f"{sig[0]}.{sig[1]}"
            rates[name] = self.model.signal_rate(sig)
            if collector is None:
                continue
            block = self.model.blocks[sig[0]]
            width, dtype = block.out_widths[sig[1]], block.out_dtypes[sig[1]]
            parts = collector.chunks[sig]
            data = np.concatenate(parts) if parts else np.zeros((0, width), dtype)
            signals[name] = data[:, 0] if width == 1 else data
        seconds = time.perf_counter() - progress.start if progress.start else 0.0
        timing = {"session": pacer.stats.summary()} if pacer is not None else {}
        return Result(self.model, signals, rates, progress.reached, seconds, progress.stopped,
                      dict(self.startup), ending, timing)


@dataclass
class _Progress:
    """How far a run got (kept outside the loop, so a run that ends by an exception still
    knows): base samples run, whether a block stopped it, when its loop started."""

    reached: int = 0
    stopped: bool = False
    start: float = 0.0


class _Delivery:
    """What the listeners get, batch by batch: the tapped signals' samples (per-frame copies of
    those the kernel does not batch itself) and a live run's frame timing."""

    def __init__(self, session: "Session", listeners, live: bool):
        self.listeners = listeners
        self.taps = [(sig,) + session._producer[sig] for sig in session.taps]
        self.per_frame = [(sig, node, port) for sig, node, port in self.taps if not port.batched]
        self.held = {sig: [] for sig, _, _ in self.per_frame}
        self.timing = _TimingBatch(listeners, list(session.nodes.values())) if live else None
        self.batch_start = 0          # the first base sample not yet delivered
        self.events: queue.SimpleQueue = queue.SimpleQueue()    # I/O blocks' events, any thread

    def emit(self, kind: str, **fields) -> None:
        """An I/O block's event (RunContext.emit): delivered with the next batch."""
        self.events.put({"kind": kind, **fields})

    def hold(self, k0: int, done: int) -> None:
        """Keep this frame's rows of the per-frame taps (the next frame overwrites them)."""
        for sig, node, port in self.per_frame:
            self.held[sig].append(node.output_frame(port)[: ticks(k0, done, port.ratio)].copy())

    def deliver(self, end: int) -> None:
        """Hand base samples batch_start … end-1 (and the frames timed meanwhile) to the listeners."""
        first = self.batch_start
        if end > first:
            frames = {}
            for sig, node, port in self.taps:
                if port.batched:
                    rows = node.drain(port)[: ticks(first, end - first, port.ratio)]
                else:
                    parts = self.held[sig]
                    rows = parts[0] if len(parts) == 1 else np.concatenate(parts)
                    parts.clear()
                frames[sig] = (-(-first // port.ratio), rows)
            self.batch_start = end     # before the listeners: one that raises does not see them twice
            for listener in self.listeners:
                listener.frame(first, end - first, frames)
        if self.timing is not None:
            self.timing.flush()
        while not self.events.empty():
            event = self.events.get_nowait()
            for listener in self.listeners:
                listener.event(event)


class _TimingBatch:
    """A live run's frame timing and its devices' state, handed to the listeners with each
    batch of signals."""

    def __init__(self, listeners, nodes):
        self.listeners, self.nodes = listeners, nodes
        self.rows: list = []
        self.first = 0

    def add(self, window: int, timing) -> None:
        if not self.rows:
            self.first = window
        self.rows.append(timing.row())

    def flush(self) -> None:
        if not self.rows:
            return
        rows = np.asarray(self.rows, dtype=np.float64)
        devices = {name: state for node in self.nodes for name, state in node.io_status().items()}
        for listener in self.listeners:
            listener.timing("session", self.first, rows, devices)
        self.rows = []


def resolve_signal(model: Model, name, option: str) -> tuple:
    """("block", "port") for "block.port" (or a tuple), or a UserError naming what exists."""
    sig = tuple(name.rsplit(".", 1)) if isinstance(name, str) else tuple(name)
    signals = model.signals()
    if sig not in signals:
        names = [f"{b}.{p}" for b, p in signals]
        raise UserError(f"{option} {name if isinstance(name, str) else '.'.join(name)}: no such block output",
                        loc=Loc(option), allowed=one_of(names), hint=did_you_mean(str(name), names))
    return sig


def run_model(model: Model, duration: float | None = None, samples: int | None = None,
              taps=None, frame: int | None = None) -> Result:
    if samples is None:
        seconds = duration if duration is not None else model.duration
        if seconds is None:
            raise UserError("no duration: give --duration SECONDS or 'duration:' in the graph",
                            loc=Loc(model.file))
        samples = int(round(seconds * model.base_rate))
    session = Session(model, taps=taps, frame=frame)
    return session.run(samples)
