"""Live runs of a stimulator graph against the Rehastim2 emulator, for the stop-condition tests and
for bench/stim_bench.py (which prints their figures): a run in a thread with its events, a
fault injected while it stimulates, and what the emulator saw — when StopChannelListMode came
after the fault, and whether any pulse it delivered was outside the envelope."""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from pathlib import Path

import pipeline
from pipeline.block import RunContext
from pipeline.runtime import Listener

GRAPHS = Path(__file__).resolve().parent / "graphs"
STIM_LOOP = GRAPHS / "stim_loop.yaml"
TWO_NODES = GRAPHS / "stim_two_nodes.yaml"
ENVELOPE = {"max_current": 15, "max_pulse_width": 300, "max_charge": 4, "max_step": 2, "max_on": 30}  # the graphs'
PERIOD = 0.05          # s: their stimulation period (20 Hz)


class Events(Listener):
    """The run's events as they come (any thread), and the session or launcher it began with."""

    def __init__(self):
        self.items: list[dict] = []
        self.run = None
        self._changed = threading.Condition()

    def begin(self, run) -> None:
        self.run = run

    def event(self, event: dict) -> None:
        with self._changed:
            self.items.append(event)
            self._changed.notify_all()

    def wait_for(self, kind: str, timeout: float = 30.0) -> dict | None:
        with self._changed:
            self._changed.wait_for(lambda: any(e["kind"] == kind for e in self.items), timeout)
            return next((e for e in self.items if e["kind"] == kind), None)

    def of(self, kind: str) -> list[dict]:
        with self._changed:
            return [e for e in self.items if e["kind"] == kind]


@dataclass
class LiveRun:
    """A live run going in a thread: its RunContext (the operator's controls), events, report."""

    context: RunContext
    events: Events
    thread: threading.Thread
    report: object = None
    error: BaseException | None = None

    def join(self, timeout: float = 300.0):      # (it includes compiling: minutes on a cold cache)
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the live run did not end"
        return self


def start_live(graph, emulator, *, placement: str = "in-process", arming: str = "auto", shadow: bool = False,
               set_args=(), duration: float | None = None, record=None, listeners=(),
               port_setting: str = "port") -> LiveRun:
    """pipeline.run(graph, live=True) against `emulator`, in a thread (`port_setting`, the
    graph's variable or BLOCK.PARAM for the port, set to the emulator's)."""
    context, events = RunContext(), Events()
    holder = LiveRun(context, events, None)

    def run():
        try:
            holder.report = pipeline.run(graph, live=True, arming=arming, shadow=shadow, placement=placement,
                                         set_args=[f"{port_setting}={emulator.port}", *set_args], duration=duration,
                                         listeners=[events, *listeners], run_context=context, record=record)
        except BaseException as exc:       # the test looks at it
            holder.error = exc
    holder.thread = threading.Thread(target=run, name="live-run", daemon=True)
    holder.thread.start()
    return holder


@dataclass
class StopFigure:
    """One stop condition: the fault at `fault_at`, the first StopChannelListMode the emulator
    received after it at `stop_at`, and the moment the device stopped at `stopped_at` (all on
    the emulator's clock, s; a device error stops the device itself, at once); `deadline`: how
    long the condition takes to hold by definition (stale_after for stale inputs and a stalled
    loop)."""

    name: str
    fault_at: float
    stop_at: float | None
    stopped_at: float | None
    deadline: float = 0.0
    reason: str = ""
    outside: list = field(default_factory=list)      # pulses delivered outside the envelope
    after_stop: list = field(default_factory=list)   # pulses with current after the stop

    @property
    def latency(self) -> float:
        """From the moment the stop condition holds to the stop on the wire (s)."""
        return math.inf if self.stop_at is None else self.stop_at - self.fault_at - self.deadline

    @property
    def ended_after(self) -> float:
        """From the moment the stop condition holds to the device stopped (s)."""
        return math.inf if self.stopped_at is None else self.stopped_at - self.fault_at - self.deadline


def stop_figure(name: str, emulator, fault_at: float, events: Events | None = None, deadline: float = 0.0) -> StopFigure:
    """What the emulator saw after a fault at `fault_at` (its clock)."""
    stops = [t for t in emulator.stop_times() if t >= fault_at]
    ended = [t for t, what in emulator.events() if t >= fault_at and what.startswith(("stopped", "watchdog"))]
    stopped = events.of("stimulation_stopped") if events is not None else []
    pulses = emulator.pulses()
    stopped_at = ended[0] if ended else None
    after = [p for p in pulses if p.current_ma > 0 and (stopped_at is None or p.t > stopped_at)]
    return StopFigure(name, fault_at, stops[0] if stops else None, stopped_at, deadline,
                      stopped[0]["reason"] if stopped else "", outside_envelope(pulses),
                      after if stopped_at is not None else [])


def outside_envelope(pulses, envelope: dict = ENVELOPE, period: float = PERIOD) -> list:
    """The pulses that break a limit: current, width, charge of the delivered pulse, the step
    from the channel's previous pulse, the time a channel has been on."""
    wrong, last, on_since = [], {}, {}
    for pulse in pulses:
        charge = pulse.current_ma * max(pulse.width_us, 20) / 1000.0
        step = abs(pulse.current_ma - last.get(pulse.channel, 0))
        if pulse.current_ma > 0:
            on_since.setdefault(pulse.channel, pulse.t)
        else:
            on_since.pop(pulse.channel, None)
        on_for = pulse.t - on_since.get(pulse.channel, pulse.t)
        if (pulse.current_ma > envelope["max_current"] or pulse.width_us > envelope["max_pulse_width"]
                or charge > envelope["max_charge"] + 1e-9 or step > envelope["max_step"]
                or on_for > envelope["max_on"] + period):
            wrong.append(pulse)
        last[pulse.channel] = pulse.current_ma
    return wrong


def wait_stimulating(emulator, timeout: float = 240.0) -> bool:
    """Until the emulator delivers pulses with current (the run compiles its kernels first: on a
    cold cache, in CI, that takes minutes)."""
    return emulator.wait_until(lambda device: any(p.current_ma > 0 for p in device.pulses), timeout)
