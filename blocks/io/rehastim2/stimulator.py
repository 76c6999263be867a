"""The stimulator's own thread: once a live run has opened the Rehastim2, the only code that
talks to it, and the guard that stops stimulation the moment a stop condition holds.

The control loop (the sink's consume(), once a frame) hands it two things: its heartbeat, and
the newest command (the asked current, width and mode per channel, at a sample). The thread
takes the newest command, puts it through the safety envelope against what the device really
has (so a command superseded before it could be sent never makes the next one jump), sends
it, waits for the answer, and reads what the device says unasked. It sends an update no sooner
than one stimulation period after the last, so that every update is delivered in at least one
period and the envelope's step limit holds from pulse to pulse, even when a late control loop
catches up with frames back to back. Before each thing it does,
and every POLL while it waits, it checks the stop conditions:

    the emergency stop (RunContext.estop: Space, `rehabflow estop`, Ctrl-C or SIGTERM
    arriving, a node of the session lost, another stimulator's device error)
    no heartbeat from the control loop for `stale_after` s (a hung or stalled loop)
    the node's inputs from other nodes older than `stale_after` s (RunContext.inputs_age)
    a StimulationError (electrode, emergency switch, module), an Init (the device dropped the
    connection), no answer within the response time, an answer that is not ok, the port gone

A stop sends StopChannelListMode (when stimulation may be on) and closes the port; it is
latched: the stimulator stays stopped for the rest of the run, which goes on (sensing,
recording) until it ends. A device error also trips the run's emergency stop, so that every
other stimulator of the session stops too.

It never sends a keep-alive of its own accord: only when the loop has handed it something
since the last packet, so that a hung loop, or a hung process, leaves the device's own 1.2 s
watchdog to stop stimulation. Arming is the thread's too: once the gate is open (the device
connected, the envelope checked, a first frame computed on fresh inputs, and the arming
policy's consent) it initialises the channel list; the next update starts stimulation.
"""
from __future__ import annotations

import atexit
import os
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from enum import StrEnum

from blocks.stimulation.safety_envelope import Envelope

from .codec import (ACK_OF, RESULTS, ChannelEntry, Init, InitChannelListMode, StartChannelListMode,
                    StimulationError, StopChannelListMode, StopChannelListModeAck, main_interval_ms)
from .link import RESPONSE_TIME, LinkError, NoAnswer, PortLost, Rehastim2Link

POLL = 0.002              # s: the longest the thread sleeps between two checks of the stop conditions
ANSWER_SLICE = 0.01       # s: the pieces an answer is waited for in (the serial read's own timeout)
STOP_JOIN = 0.5           # s: how long safe() waits for the thread to have stopped
#: SCHED_FIFO priority of the thread, where the system allows it: that of the pacing thread
#: (pipeline/runtime/pacing.py), whose frame's update it sends; it never spins (it waits POLL)
FIFO_PRIORITY = 50
STOP_ATTEMPTS = 5         # StopChannelListMode sent at most this often until the device acknowledges it


class State(StrEnum):
    """Where the stimulator is (shown on the terminal, in `rehabflow status`, in the recording)."""

    DISARMED = "disarmed"        # connected, the channel list not initialised: nothing can stimulate
    SHADOW = "shadow"            # --shadow: never arms; records what it would have sent
    ARMED = "armed"              # the channel list initialised; each update is sent
    STOPPED = "stopped"          # a stop condition held: latched for the rest of the run
    CLOSED = "closed"


@dataclass
class Command:
    """What the control loop asks for at a base-rate sample: per channel (in channel order) the
    current (mA), the pulse width (µs) and the mode (0 single, 1 doublet, 2 triplet)."""

    sample: int
    current: tuple
    width: tuple
    mode: tuple


@dataclass
class Settings:
    """The channel list the graph declares: the channels, the t1 and t2 codes, and the limits."""

    channels: tuple                 # Rehastim2 channel numbers, in the order of the inputs
    main_code: int                  # t1 = 1 + 0.5·c ms
    inter_pulse_code: int           # t2 = 1.5 + 0.5·c ms (doublets, triplets)
    envelope: Envelope
    stale_after: float              # s: no heartbeat, or inputs this old: stop
    keep_alive: float               # s: the longest the link may stay silent while the loop runs
    base_rate: float                # Hz: of the samples commands are stamped with

    @property
    def period(self) -> float:
        """s: the device's stimulation period t1 (each period takes the channel list in force
        when it starts)."""
        return main_interval_ms(self.main_code) / 1000.0


@dataclass
class GuardFacts:
    """How the run is going, as the control loop reports it (read by the thread)."""

    heartbeat: float | None = None      # monotonic: the loop's last frame
    first_frame: bool = False           # a frame computed on fresh inputs: the kernels run, inputs come
    pending: Command | None = None      # the newest command not taken yet
    pending_at: float = 0.0             # monotonic: when it was handed
    handed: bool = False                # something was handed since the last packet sent
    superseded: int = 0                 # commands replaced by a newer one before they were taken


@dataclass
class StopRecord:
    """Why and when stimulation stopped (monotonic times)."""

    reason: str
    detected_at: float
    stop_sent_at: float | None = None   # StopChannelListMode first written (None: nothing was on, or no port)
    acknowledged: bool = False          # the device answered it: stopped
    sample: int = 0


@dataclass
class Counts:
    updates: int = 0                    # updates the device acknowledged
    would_send: int = 0                 # shadow: updates it would have sent
    keep_alives: int = 0
    hits_by: Counter = field(default_factory=Counter)  # (channel, limit) -> envelope limits hit
    last_sent: dict = field(default_factory=dict)     # channel -> (mA, µs, mode) last sent (or would be)


class Stimulator:
    """The thread that owns a connected Rehastim2Link (see the module docstring).

    run: the block's RunContext (estop, operator_armed, arming, shadow, inputs_age, emit);
    block: the block's name, for events."""

    def __init__(self, link: Rehastim2Link, settings: Settings, run, block: str):
        self.link, self.settings, self.run, self.block = link, settings, run, block
        self.state = State.SHADOW if run.shadow else State.DISARMED
        self.facts = GuardFacts()
        self.counts = Counts()
        self.stopped: StopRecord | None = None
        self.armed_at: float | None = None
        self.armed_by: str = ""
        self._last_packet = time.monotonic()     # the handshake was the last one
        self._last_sample = 0
        self._next_slot = -float("inf")          # monotonic: the earliest the next update may go (_update_due)
        self._wake = threading.Condition()
        self._stopping = threading.Lock()         # one stop, whichever thread gets there first
        self._stop_asked: str | None = None       # safe() asked for a stop (its reason)
        self._closing = False
        self._thread = threading.Thread(target=self._run, name=f"rehastim2-{block}", daemon=True)
        atexit.register(self._at_exit)
        self._thread.start()

    # ------------------------------------------------------------------ the control loop's side
    def beat(self, inputs_fresh: bool) -> None:
        """The loop computed a frame (its inputs fresh or not)."""
        with self._wake:
            self.facts.heartbeat = time.monotonic()
            if inputs_fresh:
                self.facts.first_frame = True

    def hand(self, command: Command | None) -> None:
        """The newest command (None: only a frame without one; it still allows a keep-alive)."""
        with self._wake:
            if command is not None:
                if self.facts.pending is not None:
                    self.facts.superseded += 1
                self.facts.pending, self.facts.pending_at = command, time.monotonic()
            self.facts.handed = True
            self._wake.notify()

    def stop(self, reason: str) -> None:
        """Stop stimulation now (safe(): however the run ends) and wait until it has."""
        with self._wake:
            self._stop_asked = self._stop_asked or reason
            self._wake.notify()
        end = time.monotonic() + STOP_JOIN
        while self.stopped is None and self._thread.is_alive() and time.monotonic() < end:
            time.sleep(POLL)
        if self.stopped is None:             # the thread is stuck (a serial write?) or gone: from here
            self._stop_now(reason)

    def close(self) -> None:
        with self._wake:
            self._closing = True
            self._wake.notify()
        self._thread.join(timeout=STOP_JOIN + RESPONSE_TIME)
        if self.stopped is None:
            self._stop_now("the run closed the stimulator")
        self.link.close()
        self.state = State.CLOSED
        atexit.unregister(self._at_exit)

    def _at_exit(self) -> None:
        """The process exits without the run having closed the stimulator."""
        if self.stopped is None:
            self._stop_now("the process is exiting")

    # ------------------------------------------------------------------ the thread
    def _run(self) -> None:
        _as_urgent_as_the_loop()
        try:
            while True:
                with self._wake:
                    if self.stopped is not None:      # latched: nothing more to send, until the close
                        self._wake.wait_for(lambda: self._closing)
                        return
                    held = self.facts.pending is not None and not self._update_due()
                    wait = min(POLL, max(0.0, self._next_slot - time.monotonic())) if held else POLL
                    self._wake.wait_for(lambda: self._closing or self._update_due()
                                        or self._stop_asked is not None, timeout=wait)
                    closing = self._closing
                if self.stopped is None:          # (another thread may have stopped it meanwhile)
                    self._cycle()
                if closing:
                    return
        except Exception as exc:            # whatever went wrong, stimulation stops
            self._stop_now(f"the stimulator's thread failed: {type(exc).__name__}: {exc}")

    def _cycle(self) -> None:
        reason = self._stop_condition()
        if reason is not None:
            self._stop_now(reason)
            return
        if not self._read_device():
            return
        if self.state == State.DISARMED and self._gate_open():
            self._arm()
            if self.stopped is not None:
                return
        with self._wake:
            if self.facts.pending is not None:
                if not self._update_due():
                    return       # held until the last one has had its whole period (_update_due)
                self._next_slot = max(self.facts.pending_at, self._next_slot) + self.settings.period
            command, self.facts.pending = self.facts.pending, None
            handed, self.facts.handed = self.facts.handed, False
        if command is not None and self.state in (State.ARMED, State.SHADOW):
            self._deliver(command)
        elif handed and time.monotonic() - self._last_packet >= self.settings.keep_alive:
            self._send_keep_alive()

    def _stop_condition(self) -> str | None:
        if self.run.estop.is_set():      # first: when the run ends because of a fault, the fault is the reason
            return self.run.estop.reason or "emergency stop"
        if self._stop_asked is not None:
            return self._stop_asked
        facts, now = self.facts, time.monotonic()
        if not facts.first_frame:            # the loop has not run a good frame yet: the gate is shut
            return None
        stale = self.settings.stale_after
        if facts.heartbeat is not None and now - facts.heartbeat > stale:
            return f"the control loop stalled: no frame for {(now - facts.heartbeat) * 1e3:.0f} ms " \
                   f"(stale_after {stale * 1e3:g} ms)"
        age = self.run.inputs_age()
        if age > stale:
            return f"its inputs are stale: nothing from the other nodes by its deadline for {age * 1e3:.0f} ms " \
                   f"(stale_after {stale * 1e3:g} ms)"
        return None

    def _read_device(self) -> bool:
        """What the device sent unasked; False when that stopped stimulation."""
        try:
            unasked = self.link.unsolicited()
        except PortLost as exc:
            self._stop_now(f"the serial port is gone: {exc}", device_error=True)
            return False
        for item in unasked:
            if isinstance(item.packet, StimulationError):
                self._stop_now(f"the device reports an error: {item.packet.description}", device_error=True)
                return False
            if isinstance(item.packet, Init):
                self._stop_now("the device dropped the connection (it sent Init: its watchdog ran out, "
                               "or it restarted)", device_error=True)
                return False
        return True

    # ------------------------------------------------------------------ arming
    def gate(self) -> dict:
        """The arming gate's conditions, each True once met (the device and the envelope were
        checked when the block opened)."""
        policy = self.run.arming
        consent = policy == "auto" or (policy == "operator" and self.run.operator_armed.is_set())
        return {"device": True, "envelope": True, "frame": self.facts.first_frame, "consent": consent}

    def _gate_open(self) -> bool:
        return all(self.gate().values())

    def _arm(self) -> None:
        settings = self.settings
        init = InitChannelListMode(active_channels=tuple(sorted(settings.channels)), main_code=settings.main_code,
                                   inter_pulse_code=settings.inter_pulse_code)
        if not self._acknowledged(init, "the channel list"):
            return
        self.state, self.armed_at = State.ARMED, time.monotonic()
        self.armed_by = "--arm" if self.run.arming == "auto" else "the operator"
        self._emit("armed", by=self.armed_by, channels=list(settings.channels))

    # ------------------------------------------------------------------ updates
    def _update_due(self) -> bool:
        """A command is waiting, and the last update has been in force for a whole stimulation
        period. The envelope's max_step holds from one update to the next; an update the device
        replaced before any period started under it was never delivered, and the subject got
        both steps at once. That happened when a late loop caught up, handing frames back to
        back: updates went out one serial round trip apart. Held back, the newest command is
        sent once the period is over (the ones it superseded are counted). The periods are
        counted from when each update was handed, not sent: in steady running, updates come a
        period apart and go out as they come; a lateness of the thread never adds up."""
        return self.facts.pending is not None and time.monotonic() >= self._next_slot

    def _deliver(self, command: Command) -> None:
        settings, envelope = self.settings, self.settings.envelope
        interval = (command.sample - self._last_sample) / settings.base_rate if self._last_sample else None
        self._last_sample = command.sample
        asked_current = dict(zip(settings.channels, command.current))
        asked_width = dict(zip(settings.channels, command.width))
        currents, widths, hits = envelope.apply(asked_current, asked_width, interval)
        for hit in hits:
            self.counts.hits_by[(hit.channel, hit.limit)] += 1
            self._emit("limit", sample=command.sample, **hit.as_event())
        modes = dict(zip(settings.channels, command.mode))
        entries = {c: ChannelEntry(mode=int(modes[c]), width_us=int(widths[c]), current_ma=int(currents[c]))
                   for c in settings.channels}
        self.counts.last_sent = {c: (e.current_ma, e.width_us, e.mode) for c, e in entries.items()}
        if self.state == State.SHADOW:
            self.counts.would_send += 1
            self._emit("would_send", sample=command.sample, current=[entries[c].current_ma for c in settings.channels],
                       pulse_width=[entries[c].width_us for c in settings.channels],
                       mode=[entries[c].mode for c in settings.channels])
            if time.monotonic() - self._last_packet >= settings.keep_alive:
                self._send_keep_alive()
            return
        if self._acknowledged(StartChannelListMode.for_channels(entries), "an update"):
            self.counts.updates += 1

    def _acknowledged(self, command, what: str) -> bool:
        """Send `command` and wait for its ack; a refusal stops stimulation (a device error),
        no answer has already stopped it (_request)."""
        answer = self._request(command)
        if answer is None:
            return False
        if not answer.ok:
            self._stop_now(f"the device refused {what}: {RESULTS.get(answer.result, answer.result)}",
                           device_error=True)
            return False
        return True

    def _send_keep_alive(self) -> None:
        try:
            self.link.keep_alive()
        except LinkError as exc:
            self._stop_now(f"the serial port is gone: {exc}", device_error=True)
            return
        self._last_packet = time.monotonic()
        self.counts.keep_alives += 1

    def _request(self, packet):
        """Send a command and wait for its answer, checking the stop conditions meanwhile; None
        when stimulation stopped instead (no answer, the port gone, a stop condition)."""
        try:
            number = self.link.send(packet)
        except LinkError as exc:
            self._stop_now(f"the serial port is gone: {exc}", device_error=True)
            return None
        self._last_packet = time.monotonic()
        deadline = self._last_packet + RESPONSE_TIME
        while True:
            try:
                return self.link.wait_answer(number, ACK_OF[type(packet)], timeout=ANSWER_SLICE)
            except NoAnswer:
                pass
            except LinkError as exc:
                self._stop_now(f"the device: {exc}", device_error=True)
                return None
            reason = self._stop_condition()
            if reason is not None:
                self._stop_now(reason)
                return None
            if time.monotonic() >= deadline:
                self._stop_now(f"the device did not answer {type(packet).__name__} within "
                               f"{RESPONSE_TIME * 1e3:g} ms", device_error=True)
                return None

    # ------------------------------------------------------------------ stopping
    def _stop_now(self, reason: str, device_error: bool = False) -> None:
        """StopChannelListMode on the wire (when stimulation may be on), the port closed, latched.
        Called from the thread, or — when it is stuck or gone — from safe() or at exit."""
        with self._stopping:
            if self.stopped is not None:
                return
            record = StopRecord(reason, time.monotonic(), sample=self._last_sample)
            was = self.state
            if was == State.ARMED:
                self._send_stop(record)
            self.link.close()
            self.stopped, self.state = record, State.STOPPED
        if device_error:
            self.run.estop.trip(f"stimulator '{self.block}': {reason}")
        self._emit("stimulation_stopped", sample=record.sample, reason=reason, was=str(was),
                   stop_on_the_wire=record.stop_sent_at is not None, acknowledged=record.acknowledged)

    def _send_stop(self, record: StopRecord) -> None:
        """StopChannelListMode until the device says it has stopped: a device still answering the
        previous command refuses it (−8, busy), and one that does not answer gets it again."""
        for _ in range(STOP_ATTEMPTS):
            try:
                number = self.link.send(StopChannelListMode())
                if record.stop_sent_at is None:
                    record.stop_sent_at = time.monotonic()
                answer = self.link.wait_answer(number, StopChannelListModeAck, timeout=RESPONSE_TIME)
            except NoAnswer:
                continue
            except (LinkError, OSError):
                return                      # the port is gone: the device's watchdog stops it
            if answer.ok:
                record.acknowledged = True
                return

    def _emit(self, kind: str, sample: int | None = None, **fields) -> None:
        try:
            self.run.emit(kind, block=self.block, sample=self._last_sample if sample is None else sample, **fields)
        except Exception:                   # telling must never keep a stop from happening
            pass

    # ------------------------------------------------------------------ reporting
    def status(self) -> dict:
        out = {"state": str(self.state), "updates": self.counts.updates, "hits": sum(self.counts.hits_by.values()),
               "limits": limit_counts(self.counts.hits_by), "superseded": self.facts.superseded}
        if self.settings.envelope is not None:
            out["envelope"] = self.settings.envelope.summary()
        if self.state == State.SHADOW:
            out["would_send"] = self.counts.would_send
        if self.state == State.DISARMED:
            out["gate"] = {name: bool(met) for name, met in self.gate().items()}
        if self.stopped is not None:
            out["reason"] = self.stopped.reason
        out["channels"] = {str(c): {"current": sent[0], "pulse_width": sent[1], "mode": sent[2]}
                           for c, sent in self.counts.last_sent.items()}
        return out


def limit_counts(hits_by: Counter) -> dict:
    """{"ch 2 max_step": 4, …}, the most hit first: what the operator's terminal aggregates."""
    return {f"ch {channel} {limit}": count for (channel, limit), count in hits_by.most_common()}


def _as_urgent_as_the_loop() -> None:
    """This thread under SCHED_FIFO, as the pacing thread is, where the system allows it: an
    update leaves as soon as its frame is computed (an ordinary thread on a busy machine wakes
    milliseconds late); refused, it stays an ordinary thread."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
    except (OSError, AttributeError):
        pass
