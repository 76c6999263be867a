"""The Rehastim2's behaviour as the fact sheet's §6–§9 describe it, without any I/O: what the
device answers, when it sends Init, its watchdog, its stimulation state and the pulses it would
deliver. Time is passed in (seconds on the emulator's clock); emulator.py runs it on a pty.

Connection: while disconnected the device sends `Init [own counter, 1, version 1]` every 500 ms;
an InitAck with result 0 connects it (other commands are ignored until then, by default).
Connected, any valid packet (one without a transfer error) restarts a 1.2 s watchdog; when it
runs out, stimulation stops, the mode returns to start mode, the device is disconnected and
sends Init again.

Commands (each answered after `answer_delay`, echoing the PC's packet number):

    GetStimulationMode     [pn, 11, 0, mode]
    InitChannelListMode    start mode only (−3); 7 bytes, n ≤ 7, t1 code ≤ 2048, execution ≤ 1
                           (−2); t1 or t2 under the firmware's 8 ms clamped or refused (option);
                           → initialized, [pn, 31, 0]
    StartChannelListMode   initialized or started only (−3); 4 bytes per active channel, mode ≤ 2,
                           width ≤ 500, current ≤ 130, t1 ≥ pulses per group · t2 (−2); widths
                           under 20 µs raised to 20; → started, [pn, 33, 0]
    StopChannelListMode    → start mode, [pn, 35, 0]
    SinglePulse            start mode only (−3); channel ≤ 7 and the ranges above (−2); [pn, 37, 0]
    Watchdog, InitAck      no answer
    any other number       [pn, 3, command] (UnknownCommand)
    a bad checksum/length  the command's ack with −1 and the frame's packet number
    while an answer is     the command's ack with −8, the command not carried out
    still to go out

Pulses (a model: the firmware's own timing is not documented beyond this): the first
StartChannelListMode starts the list at once, and it repeats every t1 from then; each period
takes the parameters in force when it starts (an update changes the next period, not the one
running). In a period the active channels fire in increasing number in 1.5 ms slots (a slot is
kept even for a channel that does not fire); a doublet or triplet repeats the channel's pulse
t2 and 2·t2 later; a low-frequency channel fires in periods 0, n+1, 2(n+1), … only. In one-shot
mode (t1 code 0) each StartChannelListMode runs the list once, at once. A stop (command,
StimulationError, watchdog, restart) cancels every pulse not yet due. Every pulse is logged,
0 mA ones included (the slot fires; no current flows).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field, replace
from typing import Callable

from .codec import (ACK_OF, BUSY, DataLengthError, FIRMWARE_MIN_INTER_PULSE_CODE,
                    FIRMWARE_MIN_MAIN_CODE, FieldError, GetStimulationMode, GetStimulationModeAck,
                    INITIALIZED, Init, InitAck, InitChannelListMode, OK, PARAMETER_ERROR,
                    PROTOCOL_VERSION, PacketCounter, START_MODE, STARTED, STIMULATION_MODES,
                    SinglePulse, StartChannelListMode, StimulationError, StopChannelListMode,
                    TRANSFER_ERROR, UnknownCommand, UnknownCommandError, WRONG_MODE, Watchdog,
                    encode, inter_pulse_interval_ms, main_interval_ms, parse, BY_COMMAND)
from .framing import BadFrame, FrameDecoder, RawPacket

SLOT_S = 0.0015            # the time reserved per active channel (DOC)


@dataclass(frozen=True)
class DeviceOptions:
    """How the emulated device behaves where the sources leave it open ([uncertain] in the fact
    sheet), and its timing."""

    answer_delay: float = 0.010         # s before an answer goes out (DOC: ≤ 100 ms, < 20 ms on average)
    init_period: float = 0.5            # s between Inits while disconnected
    watchdog_timeout: float = 1.2       # s without a valid packet before the device drops the PC
    short_intervals: str = "clamp"      # t1 or t2 under 8 ms: "clamp" to 8 ms, or "reject" (−2)
    empty_channel_list: str = "reject"  # an InitChannelListMode without active channels: "reject" (−2) or "accept"
    allow_reinit: bool = False          # InitChannelListMode while initialized or started (else −3)
    answer_before_connect: bool = False  # answer commands before the InitAck (else ignore them)
    check_init_ack_number: bool = False  # connect only on an InitAck echoing the last Init's number
    min_width_us: int = 20              # widths below this are raised to it (DOC: 20 µs "in current version")

    def __post_init__(self):
        if self.short_intervals not in ("clamp", "reject"):
            raise ValueError(f"short_intervals = {self.short_intervals!r}: allowed 'clamp' or 'reject'")
        if self.empty_channel_list not in ("reject", "accept"):
            raise ValueError(f"empty_channel_list = {self.empty_channel_list!r}: allowed 'reject' or 'accept'")


@dataclass(frozen=True)
class Pulse:
    """One pulse the device would have delivered: its time (s), channel, width, current and the
    channel's mode (0 single, 1 doublet, 2 triplet), which pulse of the group it is (0–2), and
    whether it came from the channel list or a SinglePulse."""

    t: float
    channel: int
    width_us: int
    current_ma: int
    mode: int = 0
    repeat: int = 0
    source: str = "list"


@dataclass(frozen=True)
class PacketRecord:
    """A frame received or sent at t: its bytes, and what they were (the packet, or why not)."""

    t: float
    direction: str             # "in" or "out"
    wire: bytes
    number: int | None = None
    packet: object | None = None
    problem: str | None = None   # a bad frame's reason, garbage, a parameter error, a fault applied


@dataclass(frozen=True)
class Outgoing:
    """A frame the device has to send at `due`."""

    due: float
    wire: bytes
    number: int
    packet: object
    answer: bool               # an answer to a command (counts for busy −8)


@dataclass
class _ListState:
    """The running channel list: its parameters and timing."""

    params: InitChannelListMode
    entries: dict = field(default_factory=dict)     # channel -> ChannelEntry in force
    origin: float | None = None                      # start of period 0 (periodic mode)
    periods: int = 0                                 # periods scheduled so far (or one-shot runs)


class Rehastim2Device:
    """The device state machine. `receive(data, t)` takes the bytes the PC sent; `advance(t)`
    returns the frames due by t (the caller sends them and reports them with `sent`);
    `next_deadline(t)` tells when to call `advance` again. Logs: `pulses`, `received`, `sent`,
    `events`; each new record also goes to `listener` (for a recording)."""

    def __init__(self, options: DeviceOptions | None = None, listener: Callable[[str, object], None] | None = None):
        self.options = options or DeviceOptions()
        self.listener = listener
        self.connected = False
        self.mode = START_MODE
        self.silent = False                  # a fault: the serial side reads and sends nothing
        self.drop_answers = 0                # a fault: answers to drop (math.inf: all)
        self._counter = PacketCounter()
        self._decoder = FrameDecoder()
        self._outbox: list[Outgoing] = []
        self._next_init = 0.0
        self._last_init_number: int | None = None
        self._last_valid: float | None = None
        self._list: _ListState | None = None
        self._scheduled: list[Pulse] = []    # pulses of the running periods, not yet due
        self.pulses: list[Pulse] = []
        self.received: list[PacketRecord] = []
        self.sent: list[PacketRecord] = []
        self.events: list[tuple[float, str]] = []
        self.keepalive_gaps: list[float] = []     # between valid packets while connected (from the InitAck)
        self.watchdog_timeouts: list[float] = []  # when the device's watchdog ran out
        self._logs = {"pulse": self.pulses, "received": self.received, "sent": self.sent,
                      "event": self.events}

    def times_of(self, packet_type) -> list[float]:
        """When each valid packet of a type arrived (StartChannelListMode: the updates on the
        wire; StopChannelListMode: the stops)."""
        return [r.t for r in self.received if isinstance(r.packet, packet_type)]

    # --- the clock ---
    def next_deadline(self, t: float) -> float:
        """The next time a frame is due (an answer, an Init) or the watchdog runs out. Pulses
        need no call at their time: they are logged at their own times whenever the device is
        advanced past them."""
        times = [o.due for o in self._outbox]
        if not self.connected:
            times.append(self._next_init)
        elif self._last_valid is not None:
            times.append(self._last_valid + self.options.watchdog_timeout)
        return min(times) if times else t + 1.0

    def advance(self, t: float) -> list[Outgoing]:
        """Everything due by t: pulses, the watchdog, Init; returns the frames to send now (none
        while `silent`: a dead serial side, behind which stimulation and the watchdog go on)."""
        self._run_until(t)
        due = [o for o in self._outbox if o.due <= t]
        self._outbox = [o for o in self._outbox if o.due > t]
        return [] if self.silent else due

    def sent_frame(self, t: float, outgoing: Outgoing, wire: bytes, problem: str | None = None) -> None:
        """The caller sent `wire` for `outgoing` at t (wire differs when a fault changed it)."""
        self._record("sent", PacketRecord(t, "out", wire, outgoing.number, outgoing.packet, problem))

    def _run_until(self, t: float) -> None:
        """The watchdog and the pulses up to t, in time order; Init when due."""
        if self.connected and self._last_valid is not None:
            expiry = self._last_valid + self.options.watchdog_timeout
            if expiry <= t:
                self.watchdog_timeouts.append(expiry)
                self._emit_pulses(expiry, before=True)   # a pulse due at the expiry is not delivered
                self._stop(expiry, "watchdog timeout: no valid packet for "
                           f"{self.options.watchdog_timeout:g} s")
                self._disconnect(expiry)
        self._emit_pulses(t)
        if not self.connected and self._next_init <= t:
            number = self._counter.take()
            self._last_init_number = number
            self._queue(self._next_init, Init(version=PROTOCOL_VERSION), number, answer=False)
            # the next one a period later (those a late caller missed are skipped, not bunched)
            while self._next_init <= t:
                self._next_init += self.options.init_period

    # --- bytes in ---
    def receive(self, data: bytes, t: float) -> None:
        """The PC's bytes, read at t (lost while `silent`)."""
        self._run_until(t)
        if self.silent:
            return
        for item in self._decoder.feed(data):
            if isinstance(item, RawPacket):
                self._on_packet(item, t)
            elif isinstance(item, BadFrame):
                self._on_bad_frame(item, t)
            else:
                self._record("received", PacketRecord(t, "in", item.data, problem="garbage"))

    def _on_bad_frame(self, bad: BadFrame, t: float) -> None:
        self._record("received", PacketRecord(t, "in", bad.frame, bad.number, problem=bad.reason))
        command = BY_COMMAND.get(bad.command) if bad.command is not None else None
        if self.connected and command in ACK_OF and bad.number is not None:
            self._answer(t, ACK_OF[command], TRANSFER_ERROR, bad.number)

    def _on_packet(self, raw: RawPacket, t: float) -> None:
        kind = BY_COMMAND.get(raw.command)
        try:
            packet, problem = parse(raw), None
        except UnknownCommandError:
            packet, problem = None, "unknown command"
        except (DataLengthError, FieldError) as exc:
            packet, problem = None, f"parameter error: {exc}"
        if not self.connected and kind is not InitAck and not self.options.answer_before_connect:
            ignored = "ignored: not connected" + (f" ({problem})" if problem else "")
            self._record("received", PacketRecord(t, "in", raw.frame, raw.number, packet, ignored))
            return
        self._record("received", PacketRecord(t, "in", raw.frame, raw.number, packet, problem))
        if kind is InitAck:
            if packet is not None:
                self._on_init_ack(packet, raw.number, t)
            return
        if self.connected:
            self.keepalive_gaps.append(t - self._last_valid)
            self._last_valid = t
        if kind is Watchdog:
            return
        if kind not in ACK_OF:                      # unknown here, or a packet only the device sends
            self._queue(self._answer_time(t), UnknownCommand(command=raw.command), raw.number, answer=True)
        elif self._answer_pending():
            self._answer(t, ACK_OF[kind], BUSY, raw.number)
        elif self.mode not in self._modes_for(kind):
            self._answer(t, ACK_OF[kind], WRONG_MODE, raw.number)
        elif packet is None:
            self._answer(t, ACK_OF[kind], PARAMETER_ERROR, raw.number)
        else:
            self._answer(t, ACK_OF[kind], self._carry_out(packet, t), raw.number)

    def _modes_for(self, kind) -> tuple[int, ...]:
        """The stimulation modes a command is allowed in (DOC figure 4)."""
        if (kind is InitChannelListMode and not self.options.allow_reinit) or kind is SinglePulse:
            return (START_MODE,)
        if kind is StartChannelListMode:
            return (INITIALIZED, STARTED)
        return (START_MODE, INITIALIZED, STARTED)

    def _on_init_ack(self, ack: InitAck, number: int, t: float) -> None:
        if self.connected:
            self.keepalive_gaps.append(t - self._last_valid)
            self._last_valid = t
            return
        if not ack.ok or self.options.check_init_ack_number and number != self._last_init_number:
            return
        self.connected = True
        self.mode = START_MODE
        self._last_valid = t
        self._event(t, "connected")

    # --- the commands ---
    def _carry_out(self, packet, t: float) -> int:
        """Carry out a command; returns the ack's result."""
        if isinstance(packet, GetStimulationMode):
            return OK
        if isinstance(packet, StopChannelListMode):
            self._stop(t, "stopped: StopChannelListMode")
            return OK
        if isinstance(packet, InitChannelListMode):
            return self._init_list(packet, t)
        if isinstance(packet, StartChannelListMode):
            return self._start_list(packet, t)
        if isinstance(packet, SinglePulse):
            self._emit_pulses(t)
            self._record("pulse", Pulse(t, packet.channel, max(packet.width_us, self.options.min_width_us),
                                  packet.current_ma, source="single"))
            return OK
        raise AssertionError(f"no handler for {packet}")

    def _init_list(self, packet: InitChannelListMode, t: float) -> int:
        if not packet.active_channels and self.options.empty_channel_list == "reject":
            return PARAMETER_ERROR
        main, inter = packet.main_code, packet.inter_pulse_code
        if (0 < main < FIRMWARE_MIN_MAIN_CODE) or inter < FIRMWARE_MIN_INTER_PULSE_CODE:
            if self.options.short_intervals == "reject":
                return PARAMETER_ERROR
            main = main if main == 0 else max(main, FIRMWARE_MIN_MAIN_CODE)
            inter = max(inter, FIRMWARE_MIN_INTER_PULSE_CODE)
        if self.mode != START_MODE:
            self._stop(t, "stopped: InitChannelListMode again")
        self._list = _ListState(replace(packet, main_code=main, inter_pulse_code=inter))
        self._set_mode(t, INITIALIZED)
        return OK

    def _start_list(self, packet: StartChannelListMode, t: float) -> int:
        params = self._list.params
        if len(packet.entries) != len(params.active_channels):
            return PARAMETER_ERROR
        if not params.one_shot and packet.entries:
            groups = max(e.pulses_per_group for e in packet.entries)
            if main_interval_ms(params.main_code) < groups * inter_pulse_interval_ms(params.inter_pulse_code):
                return PARAMETER_ERROR            # DOC: t1 ≥ pulses per group · t2
        self._emit_pulses(t)
        minimum = self.options.min_width_us
        self._list.entries = {c: replace(e, width_us=max(e.width_us, minimum))
                              for c, e in zip(params.active_channels, packet.entries)}
        if params.one_shot:
            self._schedule_period(t)
        elif self._list.origin is None:
            self._list.origin = t               # period 0 starts now
        self._set_mode(t, STARTED)
        self._emit_pulses(t)
        return OK

    # --- pulses ---
    def _next_period_start(self) -> float | None:
        state = self._list
        if self.mode != STARTED or state is None or state.origin is None or state.params.one_shot:
            return None
        return state.origin + state.periods * main_interval_ms(state.params.main_code) / 1000.0

    def _emit_pulses(self, t: float, before: bool = False) -> None:
        """Schedule each period that has started by t and log each pulse due by t (before: only
        those due before t), in time order."""
        while True:
            start = self._next_period_start()
            pulse_t = self._scheduled[0].t if self._scheduled else math.inf
            if start is not None and start <= t and start <= pulse_t:
                self._schedule_period(start)
            elif pulse_t < t or (pulse_t == t and not before):
                self._record("pulse", self._scheduled.pop(0))
            else:
                return

    def _schedule_period(self, start: float) -> None:
        state = self._list
        params, period = state.params, state.periods
        state.periods += 1
        t2 = inter_pulse_interval_ms(params.inter_pulse_code) / 1000.0
        fires_low = period % (params.low_frequency_factor + 1) == 0
        for slot, channel in enumerate(params.active_channels):
            if channel in params.low_frequency_channels and not fires_low:
                continue
            entry = state.entries[channel]
            for repeat in range(entry.pulses_per_group):
                pulse = Pulse(start + slot * SLOT_S + repeat * t2, channel, entry.width_us,
                              entry.current_ma, entry.mode, repeat)
                bisect.insort(self._scheduled, pulse, key=lambda p: p.t)

    # --- state ---
    def _stop(self, t: float, why: str) -> None:
        """Stimulation stops at t: pulses not delivered before t are cancelled, start mode (a
        command at t comes after the pulses due at t: receive() delivered them first)."""
        self._emit_pulses(t, before=True)
        self._scheduled.clear()
        self._list = None
        if self.mode != START_MODE:
            self._event(t, why)
        self.mode = START_MODE

    def _disconnect(self, t: float) -> None:
        self.connected = False
        self._last_valid = None
        self._next_init = t
        self._event(t, "disconnected")

    def _set_mode(self, t: float, mode: int) -> None:
        if mode != self.mode:
            self.mode = mode
            self._event(t, STIMULATION_MODES[mode])

    # --- faults ---
    def note(self, t: float, what: str) -> None:
        """Log an event from outside (a fault injected)."""
        self._event(t, what)

    def stimulation_error(self, t: float, error: int) -> None:
        """The device detects an error (−1 emergency switch, −2 electrode, −3 module): it stops,
        returns to start mode and, if connected, sends StimulationError with its own number."""
        packet = StimulationError(error=error)
        self._run_until(t)
        self._event(t, f"stimulation error {error}: {packet.description}")
        self._stop(t, f"stopped: {packet.description}")
        if self.connected:
            self._queue(t, packet, self._counter.take(), answer=False)

    def restart(self, t: float) -> None:
        """A spontaneous restart: stimulation stops, disconnected, Init again at once."""
        self._run_until(t)
        self._event(t, "restart")
        self._stop(t, "stopped: restart")
        self._outbox.clear()
        self._decoder = FrameDecoder()
        if self.connected:
            self._disconnect(t)
        self._next_init = t

    # --- helpers ---
    def _answer_time(self, t: float) -> float:
        """Answers go out in order, each `answer_delay` after its command at the earliest."""
        return max([t + self.options.answer_delay] + [o.due for o in self._outbox if o.answer])

    def _answer(self, t: float, ack_type, result: int, number: int) -> None:
        if ack_type is GetStimulationModeAck:
            packet = GetStimulationModeAck(result=result, mode=self.mode if result == OK else None)
        else:
            packet = ack_type(result=result)
        self._queue(self._answer_time(t), packet, number, answer=True)

    def _answer_pending(self) -> bool:
        return any(o.answer for o in self._outbox)

    def _queue(self, due: float, packet, number: int, answer: bool) -> None:
        if answer and self.drop_answers:
            self.drop_answers -= 1
            self._event(due, f"answer dropped (fault): {packet}")
            return
        self._outbox.append(Outgoing(due, encode(packet, number), number, packet, answer))
        self._outbox.sort(key=lambda o: o.due)

    def _event(self, t: float, what: str) -> None:
        self._record("event", (t, what))

    def _record(self, kind: str, record) -> None:
        self._logs[kind].append(record)
        if self.listener is not None:
            self.listener(kind, record)
