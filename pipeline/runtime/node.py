"""A compiled node: a kernel, its memory, the frames that enter and leave it, its I/O blocks.

`Node.step(k0, n)` runs base-rate samples k0 … k0+n-1. It never knows where its input frames
came from, so the same node runs in-process (`Session`) or behind zenoh publishers and
subscribers (`pipeline.transport.node_runner`).
"""
from __future__ import annotations

import functools
from types import SimpleNamespace

import numpy as np

from ..block import ParamError, ParamTypeError, RunContext
from ..compiler import Kernel, NodePlan
from ..errors import Loc, UserError, did_you_mean, one_of
from ..validation import check_live
from .schedule import ticks


class RunFailure(Exception):
    """A failure inside a running graph, attributed to its node and block."""

    def __init__(self, node: str, block: str | None, message: str):
        self.node, self.block = node, block
        where = f"block '{block}' in node '{node}'" if block else f"node '{node}'"
        super().__init__(f"{where} failed: {message}")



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
        # an I/O block's instance stays while it runs (a change replaces its parameters only)
        self._initial_insts = [(info, info.inst, info.inst.p) for info in plan.blocks + plan.io_blocks]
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

    def open(self, run: RunContext | None = None) -> None:
        """Open every I/O block, telling it about the run (RunContext)."""
        for info in self.plan.io_blocks:
            if run is not None:
                info.ctx.run = run
            self._io_call(info, info.inst.open, info.ctx)

    def start(self, t0: float) -> None:
        """A live run starts: each I/O block learns its t0 (RunContext.t0) and may start its device."""
        for info in self.plan.io_blocks:
            info.ctx.run.t0 = t0
            self._io_call(info, info.inst.start)

    def warm_up(self) -> None:
        """Run the kernel once over a frame of the real shapes and put its memory back: every
        piece of compiled code has run before anything is armed, and nothing of the run changes
        (I/O blocks are not called: no device sees this frame)."""
        saved = self.M.copy()
        try:
            self._kernel(0, self.plan.max_frame)
        except Exception as exc:           # a block that fails on the real shapes fails here
            raise self.failure(exc) from exc
        finally:
            self.M[:] = saved

    def close(self) -> None:
        """However the run ended: every I/O block to its safe state (actuators first), then
        closed. Neither step may stop the others."""
        ordered = sorted(self.plan.io_blocks, key=lambda info: not info.cls.actuator)
        for step in ("safe", "close"):
            for info in ordered:
                try:
                    getattr(info.inst, step)()
                except Exception:  # reaching every block matters more than one's error
                    pass

    def live_check(self) -> None:
        """Before a live run opens anything: each I/O block's live-only rules (UserError)."""
        check_live(self.plan.io_blocks, self.plan.max_frame)

    def io_status(self) -> dict:
        """The state of each I/O block ("block" -> its status() dict)."""
        out = {}
        for info in self.plan.io_blocks:
            try:
                out[info.name] = info.inst.status()
            except Exception as exc:     # a status query must never disturb the run
                out[info.name] = {"state": f"status failed: {type(exc).__name__}"}
        return out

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
        self.restore_parameters()

    def restore_parameters(self) -> None:
        """The model's blocks back to their initial instances and parameter values (a change
        replaces them while it runs; the model itself must come out of a run as it went in)."""
        for info, inst, params in self._initial_insts:
            info.inst = inst
            inst.p = params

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
                if data.size != rows * port.width:
                    raise RunFailure(self.name, info.name, f"produce() gave {data.shape} samples on port "
                                     f"'{name}' for samples {k0}…{k0 + n - 1}: expected {rows} rows of {port.width}")
                self._frames[port.frame_var][:rows] = data.reshape(rows, port.width)

    def _consume(self, k0: int, done: int) -> None:
        for info, ports in self.sinks:
            frames = {name: self.output_frame(port) for name, port in ports}
            self._io_call(info, info.inst.consume, k0, done, frames)

    def check_param(self, block: str, param: str, value, base=None):
        """The block instance with `param` = value, validated, and its data; UserError if not
        allowed. base: the instance to change (default: the one in force)."""
        info = self.plan.model.blocks[block]
        base = info.inst if base is None else base
        spec = info.cls.param(param)
        where = Loc(f"change {block}.{param}")
        if spec is None:
            names = [p.name for p in info.cls.params]
            raise UserError(f"{block} ({info.cls.type}) has no parameter '{param}'", loc=where,
                            allowed=one_of(names), hint=did_you_mean(param, names))
        try:
            coerced = spec.coerce(value)
            params = SimpleNamespace(**{**vars(base.p), param: coerced})
            inst = info.cls(block, params, base.folder)
            if inst.ports() != (info.inputs, info.outputs):
                raise ParamError(param, "it would change the block's ports", "a value with the same ports")
            inst.check(info.ctx)
            data = inst.data(info.ctx)
            # the state is kept across a change, so its arrays must keep their sizes (a window
            # length that sizes a ring buffer would have the kernel index past it)
            state = inst.state(info.ctx) if not info.cls.io else {}
        except ParamTypeError as exc:
            raise UserError(f"{block}.{param}: {exc.message}", loc=where, allowed=exc.allowed) from None
        except ParamError as exc:
            raise UserError(f"{block}.{param}: {exc.message}", loc=where, allowed=exc.allowed) from None
        names = self.plan.block_vars.get(block, {})
        for what, arrays in (("data", data), ("state", state)):
            for key, value_ in arrays.items():
                var = names.get(key)
                if var is None or np.shape(value_) != self.view(var).shape and np.ndim(value_) != 0:
                    raise UserError(f"{block}.{param} cannot change while running: it changes the size of "
                                    f"the block's {what} '{key}'", loc=where,
                                    hint="set it before the run with --set instead")
        return inst, data

    def set_param(self, block: str, param: str, value) -> None:
        """Change a parameter now: the block's constants change, its state is kept (an I/O
        block, open, takes the new parameters itself: IOBlock.apply_change)."""
        inst, data = self.check_param(block, param, value)
        info = self.plan.model.blocks[block]
        if info.cls.io:
            self._io_call(info, info.inst.apply_change, param, inst.p)
            return
        names = self.plan.block_vars[block]
        for key, value_ in data.items():
            self.view(names[key])[...] = value_
        info.inst = inst

    def state_of(self, block: str) -> dict:
        """The current state arrays of a block (views), for tests and inspection."""
        names = self.plan.block_vars.get(block, {})
        return {k: self.view(v) for k, v in names.items() if v in self.plan.state_vars}
