"""Runtime: compiled nodes, and a session that runs them frame by frame in one process.

A `Node` is the unit the transport will distribute: a kernel, its pools, the frames that enter
it (`inputs`) and leave it (`outputs`). `Node.step(k0, n)` runs base-rate samples k0 … k0+n-1.
It never knows where its input frames came from, so the same node runs in-process (here) or
behind zenoh publishers and subscribers.

`Session` compiles every node of a model and runs them as fast as possible: per frame, nodes
in dependency order, each input frame copied from the node that produced it.
"""
from __future__ import annotations

import bisect
import functools
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from .block import ParamError, ParamTypeError
from .compiler import Kernel, NodePlan, ahead_signals, load_kernel, plan_node
from .errors import Loc, UserError
from .model import Model


class RunFailure(Exception):
    """A failure inside a running graph, attributed to its node and block."""

    def __init__(self, node: str, block: str | None, message: str):
        self.node, self.block = node, block
        where = f"block '{block}' in node '{node}'" if block else f"node '{node}'"
        super().__init__(f"{where} failed: {message}")


class Schedule(Sequence):
    """The windows (k0, n) of a run: frames of `frame` base samples, cut where a parameter
    changes (a change takes effect at the first sample of a window). Every node of a session,
    in one process or over zenoh, runs the same windows; a window's index is the sequence
    number of its frames. Computed on demand: memory grows with the changes, not the length."""

    def __init__(self, samples: int, frame: int, changes=()):
        cuts = sorted({c.sample for c in changes if 0 < c.sample < samples})
        self.frame = int(frame)
        self._starts, self._firsts, count = [], [], 0
        for start, end in zip([0] + cuts, cuts + [samples]):
            self._starts.append((start, end))
            self._firsts.append(count)
            count += -(-(end - start) // self.frame)
        self._count = count if samples > 0 else 0

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if i < 0:
            i += self._count
        if not 0 <= i < self._count:
            raise IndexError(i)
        seg = bisect.bisect_right(self._firsts, i) - 1
        start, end = self._starts[seg]
        k0 = start + (i - self._firsts[seg]) * self.frame
        return k0, min(self.frame, end - k0)


def ticks(k0: int, n: int, ratio: int) -> int:
    """How many samples of a signal at `ratio` fall in base samples k0 … k0+n-1."""
    return -(-(k0 + n) // ratio) - -(-k0 // ratio)


class Node:
    def __init__(self, plan: NodePlan, kernel: Kernel):
        self.plan = plan
        self.name = plan.node
        self.kernel = kernel
        pools = plan.layout.pools()
        self.M = pools["m"]           # the kernel's only array: F, I, B and L are views of it
        # the compiled entry point itself (no type matching on each call), bound to M
        overloads = list(kernel.function.overloads.values())
        entry = overloads[0].entry_point if len(overloads) == 1 else kernel.function
        self._kernel = functools.partial(entry, self.M)
        self.F, self.I, self.B = pools["f"], pools["i"], pools["b"]
        self._initial = self.M.copy()
        self._initial_insts = [(info, info.inst) for info in plan.blocks]
        self.inputs = plan.inputs
        self.outputs = plan.outputs
        self._frames = {p.frame_var: self.view(p.frame_var)
                        for p in plan.inputs + plan.outputs + plan.ahead}
        self._counters = self.view("counters")
        self._current = self.view("current")
        self._stop = self.view("stop")
        model = plan.model
        inputs_by_signal = {p.signal: p for p in plan.inputs}
        outputs_by_signal = {p.signal: p for p in plan.outputs}
        # I/O sources fill input frames before the kernel; sinks read output frames after it
        self.sources = [(b, [(o.name, inputs_by_signal[(b.name, o.name)]) for o in b.outputs
                             if (b.name, o.name) in inputs_by_signal])
                        for b in plan.io_blocks if not b.inputs]
        self.sinks = [(b, [(p.name, outputs_by_signal[model.driver[(b.name, p.name)]]) for p in b.inputs])
                      for b in plan.io_blocks if b.inputs]
        local = {b.name for b in plan.io_blocks}
        #: inputs that another node produces (the transport, or the session, fills them)
        self.remote_inputs = [p for p in plan.inputs if p.signal[0] not in local]

    def open(self) -> None:
        for info in self.plan.io_blocks:
            self._io_call(info, info.inst.open, info.ctx)

    def close(self) -> None:
        for info in self.plan.io_blocks:
            try:
                info.inst.close()
            except Exception:  # closing must reach every block
                pass

    def _io_call(self, info, fn, *args):
        try:
            return fn(*args)
        except UserError:
            raise
        except Exception as exc:
            raise RunFailure(self.name, info.name, f"{type(exc).__name__}: {exc}") from exc

    def view(self, var: str) -> np.ndarray:
        return self.plan.layout.view({"f": self.F, "i": self.I, "b": self.B}, var)

    def reset(self) -> None:
        """Back to the initial state and the initial parameter values (batches emptied)."""
        self.M[:] = self._initial
        for info, inst in self._initial_insts:
            info.inst = inst

    @property
    def stop_requested(self) -> bool:
        """A block (stop_simulation) asked to end the run after the last sample stepped."""
        return bool(self._stop[0])

    def input_frame(self, port) -> np.ndarray:
        return self._frames[port.frame_var]

    def ahead_frame(self, port, rows: int) -> np.ndarray:
        """The next window's first `rows` samples of a signal sent ahead (a view)."""
        return self._frames[port.frame_var][:rows]

    def output_frame(self, port) -> np.ndarray:
        """The samples of `port` produced by the last step (a view: copy it to keep it); for a
        batched port, every sample since it was last drained."""
        return self._frames[port.frame_var][: self._counters[port.counter]]

    def drain(self, port) -> np.ndarray:
        """A batched port's samples since the last drain (a view, valid until the next step)."""
        rows = self.output_frame(port)
        self._counters[port.counter] = 0
        return rows

    def step(self, k0: int, n: int) -> int:
        """Run base-rate samples k0 … k0+n-1; returns how many ran (fewer if a block stopped:
        then `stop_requested` is set)."""
        if self.sources:
            self._produce(k0, n)
        try:
            done = self._kernel(k0, n)
        except Exception as exc:  # a block raised inside the kernel
            raise self.failure(exc) from exc
        if self.sinks:
            self._consume(k0, done)
        return done

    def stepper(self):
        """What a frame loop calls: step(k0, n) -> samples run. For a node without I/O blocks
        it is the kernel itself, bound to the node's memory: no Python frame per call (a third
        of a 20-sample frame's cost), but a block's exception comes out as it was raised, so
        the loop turns it into failure(exc) (RunFailure and UserError pass as they are)."""
        return self.step if (self.sources or self.sinks) else self._kernel

    def failure(self, exc: Exception) -> RunFailure:
        """A block's exception out of the kernel, as a RunFailure naming the block (the one
        the kernel recorded last) and this node."""
        index = int(self._current[0])
        block = self.plan.blocks[index].name if 0 <= index < len(self.plan.blocks) else None
        return RunFailure(self.name, block, f"{type(exc).__name__}: {exc}")

    def _produce(self, k0: int, n: int) -> None:
        for info, ports in self.sources:
            produced = self._io_call(info, info.inst.produce, k0, n)
            for name, port in ports:
                rows = ticks(k0, n, port.ratio)
                data = np.asarray(produced[name], dtype=self._frames[port.frame_var].dtype)
                self._frames[port.frame_var][:rows] = data.reshape(rows, port.width)

    def _consume(self, k0: int, done: int) -> None:
        for info, ports in self.sinks:
            frames = {name: self.output_frame(port) for name, port in ports}
            self._io_call(info, info.inst.consume, k0, done, frames)

    def check_param(self, block: str, param: str, value):
        """The block instance with `param` = value, validated; UserError if not allowed."""
        info = self.plan.model.blocks[block]
        spec = info.cls.param(param)
        where = Loc(f"change {block}.{param}")
        if spec is None:
            from .errors import did_you_mean, one_of
            names = [p.name for p in info.cls.params]
            raise UserError(f"{block} ({info.cls.type}) has no parameter '{param}'", loc=where,
                            allowed=one_of(names), hint=did_you_mean(param, names))
        try:
            coerced = spec.coerce(value)
            params = SimpleNamespace(**{**vars(info.inst.p), param: coerced})
            inst = info.cls(block, params, info.inst.folder)
            if inst.ports() != (info.inputs, info.outputs):
                raise ParamError(param, "it would change the block's ports", "a value with the same ports")
            inst.check(info.ctx)
            data = inst.data(info.ctx)
        except ParamTypeError as exc:
            raise UserError(f"{block}.{param}: {exc.message}", loc=where, allowed=exc.allowed) from None
        except ParamError as exc:
            raise UserError(f"{block}.{param}: {exc.message}", loc=where, allowed=exc.allowed) from None
        names = self.plan.block_vars.get(block, {})
        for key, value_ in data.items():
            var = names.get(key)
            if var is None or np.shape(value_) != self.view(var).shape and np.ndim(value_) != 0:
                raise UserError(f"{block}.{param} cannot change while running: it changes the size of "
                                f"the block's data '{key}'", loc=where,
                                hint="set it before the run with --set instead")
        return inst, data

    def set_param(self, block: str, param: str, value) -> None:
        """Change a parameter now: the block's constants change, its state is kept."""
        inst, data = self.check_param(block, param, value)
        names = self.plan.block_vars[block]
        for key, value_ in data.items():
            self.view(names[key])[...] = value_
        self.plan.model.blocks[block].inst = inst

    def state_of(self, block: str) -> dict:
        """The current state arrays of a block (views), for tests and inspection."""
        names = self.plan.block_vars.get(block, {})
        return {k: self.view(v) for k, v in names.items() if v in self.plan.state_vars}


@dataclass(frozen=True)
class ParamChange:
    """A parameter value that takes effect at a base-rate sample index."""

    sample: int
    block: str
    param: str
    value: object

    def describe(self) -> str:
        return f"{self.block}.{self.param} = {self.value!r} at sample {self.sample}"


class Listener:
    """Receives the tapped signals frame by frame (a recorder, a viewer, the in-memory collector)."""

    def begin(self, session: "Session") -> None:
        pass

    def frame(self, k0: int, n: int, frames: dict) -> None:
        """frames: signal -> (index of its first sample at its own rate, samples (rows × width))."""

    def param_change(self, change: ParamChange) -> None:
        pass

    def end(self, result: "Result | None") -> None:
        """Called once at the end; result is None when the run failed."""


@dataclass
class Result:
    model: Model
    signals: dict                      # "block.port" -> array (samples first; 1-D if width 1)
    rates: dict                        # "block.port" -> Hz
    samples: int                       # base-rate samples run
    seconds: float                     # wall time of the run loop
    stopped_early: bool = False
    startup: dict = field(default_factory=dict)

    def save(self, path, names=None) -> None:
        """Write signals (all, or those in `names`) to an .npz: "block.port" arrays and their
        "block.port@rate"."""
        arrays = {k: v for k, v in self.signals.items() if names is None or k in names}
        for name in list(arrays):
            arrays[f"{name}@rate"] = np.float64(self.rates[name])
        meta = {"graph": self.model.name, "file": self.model.file, "base_rate": self.model.base_rate,
                "frame": self.model.frame, "samples": self.samples}
        arrays["@meta"] = np.asarray(json.dumps(meta))
        try:
            np.savez(path, **arrays)
        except OSError as exc:
            raise UserError(f"cannot write {path}: {exc.strerror}", loc=Loc(str(path))) from None


class _Collector(Listener):
    """Keeps every tapped frame in memory, for Result.signals."""

    def __init__(self, taps):
        self.chunks = {sig: [] for sig in taps}

    def frame(self, k0, n, frames):
        for sig, (_, data) in frames.items():
            if sig in self.chunks:
                self.chunks[sig].append(data.copy())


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
        for node in self._node_order():
            outputs = [s for s in model.signals()
                       if model.blocks[s[0]].node == node and (s in consumed_elsewhere or s in self.taps)]
            ahead = [s for s in outputs if s in self.ahead]
            batched = [s for s in outputs if s in self.taps and s not in consumed_elsewhere]
            plan = plan_node(model, node, outputs, self.frame, ahead, batched, self.batch_samples)
            kernel = load_kernel(plan.source)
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

    def run(self, samples: int, listeners=(), keep: bool = True, speed: float | None = None,
            changes=()) -> Result:
        """Run base-rate samples 0 … samples-1.

        listeners see every tapped frame; keep=True also collects them into Result.signals.
        speed paces the run at that multiple of real time (None: as fast as possible).
        changes: ParamChange values applied exactly at their sample (frames are split there).
        """
        self.reset()
        for change in changes:
            self.check_change(change)
        collector = _Collector(self.taps) if keep else None
        listeners = list(listeners) + ([collector] if collector else [])
        for listener in listeners:
            listener.begin(self)
        for node in self.nodes.values():
            node.open()
        result = None
        try:
            k0, stopped, seconds = self._loop(samples, listeners, speed, sorted(changes, key=lambda c: c.sample))
            result = self._result(collector, k0, seconds, stopped)
        finally:
            for node in self.nodes.values():
                node.close()
            for listener in listeners:
                listener.end(result)
        return result

    def check_change(self, change: ParamChange) -> None:
        self.node_of(change.block).check_param(change.block, change.param, change.value)

    def _loop(self, samples, listeners, speed, changes):
        reached = batch_start = 0          # base samples run so far; the batch's first one
        stopped = False
        start = time.perf_counter()
        pending = list(changes)
        taps = [(sig,) + self._producer[sig] for sig in self.taps]
        per_frame = [(sig, node, port) for sig, node, port in taps if not port.batched]
        held = {sig: [] for sig, _, _ in per_frame}
        stoppable = [node for node in self.nodes.values() if node.plan.uses_stop]
        steps = [(node, node.stepper()) for node in self.nodes.values()]
        for node in self.nodes.values():
            if node.plan.ahead:
                node.step(0, 0)      # the first frame of each delay sent ahead: its initial state
        for k0, n in Schedule(samples, self.frame, changes):
            while pending and pending[0].sample <= k0:
                change = pending.pop(0)
                self.node_of(change.block).set_param(change.block, change.param, change.value)
                for listener in listeners:
                    listener.param_change(change)
            if k0 + n - batch_start > self.batch_samples and k0 > batch_start:
                self._deliver(batch_start, k0, taps, held, listeners)
                batch_start = k0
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
            for sig, node, port in per_frame:
                held[sig].append(node.output_frame(port)[: ticks(k0, done, port.ratio)].copy())
            reached = k0 + done
            if any(node.stop_requested for node in stoppable):
                stopped = True
                break
            if speed:
                lag = start + reached / self.model.base_rate / speed - time.perf_counter()
                if lag > 0:
                    time.sleep(lag)
        self._deliver(batch_start, reached, taps, held, listeners)
        return reached, stopped, time.perf_counter() - start

    def _deliver(self, first: int, end: int, taps, held, listeners) -> None:
        """Hand the samples of base samples first … end-1 to the listeners."""
        if end <= first:
            return
        frames = {}
        for sig, node, port in taps:
            if port.batched:
                rows = node.drain(port)[: ticks(first, end - first, port.ratio)]
            else:
                parts = held[sig]
                rows = parts[0] if len(parts) == 1 else np.concatenate(parts)
                parts.clear()
            frames[sig] = (-(-first // port.ratio), rows)
        for listener in listeners:
            listener.frame(first, end - first, frames)

    def _result(self, collector, k0, seconds, stopped) -> Result:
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
        return Result(self.model, signals, rates, k0, seconds, stopped, dict(self.startup))


def resolve_signal(model: Model, name, option: str) -> tuple:
    """("block", "port") for "block.port" (or a tuple), or a UserError naming what exists."""
    sig = tuple(name.rsplit(".", 1)) if isinstance(name, str) else tuple(name)
    signals = model.signals()
    if sig not in signals:
        from .errors import did_you_mean, one_of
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
