"""The `rehastim2` sink: a Hasomed Rehastim2 driven from a graph over ScienceMode2, its safety
envelope enforced inside the block, independent of every block upstream."""
from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np

from pipeline.block import In, IOBlock, Param, ParamError
from pipeline.errors import UserError

from blocks.stimulation.safety_envelope import POLICIES, REHASTIM2, Envelope, EnvelopeError, declared_envelope

from .codec import (CHANNELS, FIRMWARE_MIN_INTER_PULSE_CODE, FIRMWARE_MIN_MAIN_CODE, MAX_WIDTH_US, START_MODE,
                    FieldError, StopChannelListMode, inter_pulse_code_for_interval, main_code_for_frequency,
                    main_interval_ms)
from .link import NoAnswer, Rehastim2Link
from .stimulator import Command, Settings, State, Stimulator, limit_counts

MODES = ("single", "doublet", "triplet")          # pulses per group: 1, 2, 3 (codec SINGLE … TRIPLET)
FROM_INPUT = "input"
CURRENT = In("current", doc="the current per channel (in the order of `channels`)", unit="mA")
PULSE_WIDTH = In("pulse_width", doc="the pulse width per channel (pulse_width: input)", unit="µs")
MODE = In("mode", doc="per channel 0 single, 1 doublet, 2 triplet (mode: input)")


class Rehastim2(IOBlock):
    """Hasomed Rehastim2 over ScienceMode2 (serial, 460800 8E1): one stimulation update per input sample.

    Per update, for each channel c of `channels` (the device's channels 1–8):
        (I_c, w_c) = envelope(current_c, pulse_width_c)      clamped or refused as declared
        StartChannelListMode: mode_c, w_c µs, I_c mA         I_c whole mA, w_c whole µs
    The device repeats the channel list every t1 = 1000 / frequency ms (t1 = 1 + 0.5·c ms: 20 Hz
    is code 98) with the last update; doublets and triplets repeat a pulse t2 = inter_pulse ms
    apart. The inputs' rate is the update rate: at most the frequency.

    A live run opens `port`, waits for the device's Init and answers it (nothing is sent
    before), checks that stimulation is off, and hands the link to the stimulator's thread
    (blocks/io/rehastim2/stimulator.py): it arms when the gate opens — a first frame computed
    on fresh inputs, and the operator's A (or `rehabflow arm`), or at once with `--arm` — by
    initialising the channel list; each update is then sent and acknowledged, and a
    keep-alive is sent only while frames keep coming. Stimulation stops (StopChannelListMode,
    then the port closed; latched) within one stimulation period on an emergency stop (Space,
    `rehabflow estop`, Ctrl-C, SIGTERM, a node of the session lost), when the inputs are older
    than `stale_after` or no frame came for that long, on a device error (electrode, emergency
    switch, module; every stimulator of the session then stops), when the device does not
    answer within 100 ms, and however the run ends (its end, an overrun, an error, process
    exit). `--shadow` connects but never arms: it records, per update, what it would have sent.
    A run that is not live opens nothing: the envelope is applied and its hits recorded.

    envelope (required live; see blocks/stimulation/safety_envelope.py): for every channel
    max_current (mA), max_pulse_width (µs), frequency [low, high] (Hz), max_charge (µC per
    phase), max_step (mA per update), max_on (s), and on_violation clamp | refuse; per-channel
    overrides under channels: {N: {...}}. An envelope beyond the Rehastim2's 130 mA, 500 µs,
    1–50 Hz is refused. Every limit hit is an event: shown on the terminal and recorded.
    """

    type = "rehastim2"
    domain = "io"
    actuator = True
    params = (
        Param("port", "string", default="", doc="the serial port, e.g. /dev/ttyUSB0 (`rehabflow emulate "
              "rehastim2` prints an emulator's); required live"),
        Param("channels", "int_vector", default=[1, 2], range="[1, 8]",
              doc="the device's channels the inputs' elements drive (1–4 module A, 5–8 module B)"),
        Param("labels", "data", default=None, doc="a name per channel for the terminal (e.g. [FPL, EDC])"),
        Param("frequency", "float", default=20.0, unit="Hz", range="(0, inf)",
              doc="stimulation frequency, 1000 / t1 (t1 in 0.5 ms steps: 20, 40, 50 Hz …)"),
        Param("pulse_width", "data", default=250, unit="µs",
              doc="the pulse width, one for all channels or one per channel, or 'input' (port pulse_width)"),
        Param("mode", "data", default="single",
              doc="single, doublet or triplet (one, or one per channel), or 'input' (port mode: 0, 1, 2)"),
        Param("inter_pulse", "float", default=8.0, unit="ms", range="[8, 129]",
              doc="t2, between the pulses of a doublet or triplet (firmware minimum 8 ms)"),
        Param("envelope", "data", default=None, doc="the safety envelope (see above); required live"),
        Param("stale_after", "float", default=0.1, unit="s", range="(0, 1]",
              doc="stop when no frame came, or the inputs from other nodes are older than this"),
        Param("keep_alive", "float", default=0.5, unit="s", range="(0, 1]",
              doc="the longest the link may stay silent while frames come (the device gives up at 1.2 s)"),
    )
    inputs = (CURRENT,)
    optional_ports = (PULSE_WIDTH, MODE)
    sample_time = "inherited from the inputs: one update per input sample (the stimulation rate, at most `frequency`)"

    def ports(self):
        width = len(self.p.channels)
        ins = [dataclasses.replace(CURRENT, width=width)]
        if self.p.pulse_width == FROM_INPUT:
            ins.append(dataclasses.replace(PULSE_WIDTH, width=width))
        if self.p.mode == FROM_INPUT:
            ins.append(dataclasses.replace(MODE, width=width))
        return ins, []

    # ------------------------------------------------------------------ checks
    def check(self, ctx):
        channels = self.channels()
        self.main_code()
        if self.p.pulse_width != FROM_INPUT:
            self.widths()
        if self.p.mode != FROM_INPUT:
            self._check_intervals(max(self.modes()))
        if self.p.labels is not None and (not isinstance(self.p.labels, (list, tuple))
                                          or len(self.p.labels) != len(channels)):
            raise ParamError("labels", f"expected {len(channels)} names, one per channel, got {self.p.labels!r}",
                             f"a list of {len(channels)} names")
        if ctx.rate is not None and ctx.rate > self.p.frequency + 1e-9:
            raise ParamError("frequency", f"the inputs come at {ctx.rate:g} Hz, faster than the stimulation "
                             f"frequency {self.p.frequency:g} Hz: updates would overwrite each other",
                             f"inputs at ≤ {self.p.frequency:g} Hz (a rate_transition before the block)")
        if self.p.envelope is not None:
            self.envelope(ctx)

    def channels(self) -> tuple:
        channels = tuple(int(c) for c in self.p.channels)
        if len(set(channels)) != len(channels):
            raise ParamError("channels", f"a channel is named twice: {list(channels)}", "each of 1–8 once")
        stray = [c for c in channels if c not in CHANNELS]
        if stray:
            raise ParamError("channels", f"the Rehastim2 has no channel {stray[0]}", "1–8 (1–4 module A, 5–8 module B)")
        return channels

    def main_code(self) -> int:
        try:
            code = main_code_for_frequency(self.p.frequency)
        except FieldError as exc:
            raise ParamError("frequency", f"{self.p.frequency:g} Hz is not a Rehastim2 frequency", exc.allowed) from None
        low, high = REHASTIM2.frequency
        if not low <= self.p.frequency <= high or code < FIRMWARE_MIN_MAIN_CODE:
            raise ParamError("frequency", f"{self.p.frequency:g} Hz is beyond the Rehastim2's range",
                             f"{low:g}–{high:g} Hz, as 1000 / (1 + 0.5·c) Hz")
        return code

    def inter_pulse_code(self) -> int:
        try:
            code = inter_pulse_code_for_interval(self.p.inter_pulse)
        except FieldError as exc:
            raise ParamError("inter_pulse", f"{self.p.inter_pulse:g} ms is not a Rehastim2 interval", exc.allowed) from None
        return max(code, FIRMWARE_MIN_INTER_PULSE_CODE)

    def _check_intervals(self, mode: int) -> None:
        """t1 ≥ pulses per group · t2 (DOC), for the largest mode used."""
        t1, t2 = main_interval_ms(self.main_code()), 1.5 + 0.5 * self.inter_pulse_code()
        if t1 < (mode + 1) * t2:
            raise ParamError("inter_pulse", f"a {MODES[mode]} needs {mode + 1} × {t2:g} ms within the "
                             f"{t1:g} ms period", f"inter_pulse ≤ {t1 / (mode + 1):g} ms, or a lower frequency")

    def widths(self) -> np.ndarray:
        return self._per_channel("pulse_width", self.p.pulse_width, lambda w: 0 <= w <= MAX_WIDTH_US,
                                 f"0–{MAX_WIDTH_US} µs")

    def modes(self) -> np.ndarray:
        names = self.p.mode if isinstance(self.p.mode, (list, tuple)) else [self.p.mode]
        wrong = [m for m in names if m not in MODES]
        if wrong:
            raise ParamError("mode", f"mode {wrong[0]!r}", "single, doublet or triplet (or 'input')")
        return self._per_channel("mode", [MODES.index(m) for m in names], lambda m: True, "")

    def _per_channel(self, name, value, valid, allowed) -> np.ndarray:
        count = len(self.p.channels)
        values = value if isinstance(value, (list, tuple)) else [value]
        if len(values) not in (1, count) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                    and valid(v) for v in values):
            raise ParamError(name, f"expected one value or {count} (one per channel), got {value!r}",
                             allowed or f"one value or {count}")
        return np.broadcast_to(np.asarray(values, dtype=float), (count,)).copy()

    def envelope(self, ctx) -> Envelope:
        spec = dict(self.p.envelope) if isinstance(self.p.envelope, dict) else self.p.envelope
        policy = spec.pop("on_violation", "clamp") if isinstance(spec, dict) else "clamp"
        if policy not in POLICIES:
            raise ParamError("envelope", f"on_violation {policy!r}", "clamp or refuse")
        try:
            limits = declared_envelope(spec, self.channels(), REHASTIM2)
            interval = 1.0 / ctx.rate if ctx.rate else None
            return Envelope(limits, policy, frequency=self.p.frequency, update_interval=interval)
        except EnvelopeError as exc:
            raise ParamError("envelope", exc.message, exc.allowed) from None

    def live_check(self, ctx):
        if self.p.envelope is None:
            raise ParamError("envelope", "a live stimulator needs a safety envelope, and none is declared",
                             "envelope: {max_current, max_pulse_width, frequency, max_charge, max_step, "
                             "max_on} (mA, µs, Hz, µC, mA, s)")
        if not self.p.port:
            raise ParamError("port", "a live stimulator needs its serial port",
                             "port: /dev/ttyUSB0, or the port `rehabflow emulate rehastim2` prints")
        frame_seconds = ctx.run.frame / ctx.base_rate if ctx.run.frame else 0.0
        if ctx.rate and frame_seconds > 1.0 / ctx.rate + 1e-12:
            raise ParamError("frequency", f"a frame of {frame_seconds * 1e3:g} ms holds several updates at "
                             f"{ctx.rate:g} Hz: all but the last of each frame would be lost",
                             f"a frame of at most {1e3 / ctx.rate:g} ms (--frame)")
        if frame_seconds and self.p.stale_after < 2 * frame_seconds:
            raise ParamError("stale_after", f"{self.p.stale_after * 1e3:g} ms is less than two frames "
                             f"({2 * frame_seconds * 1e3:g} ms): a frame on time would look stale",
                             f"stale_after ≥ {2 * frame_seconds:g} s")

    # ------------------------------------------------------------------ the run
    def open(self, ctx):
        super().open(ctx)
        self.stimulator = None
        self.sim_envelope = self.envelope(ctx) if self.p.envelope is not None else None
        self.sim_hits = Counter()         # (channel, limit) -> hits, when not live
        self.first_tick = None
        self.ratio = int(round(ctx.base_rate / ctx.rate)) if ctx.rate else 1
        self.fixed_width = None if self.p.pulse_width == FROM_INPUT else self.widths()
        self.fixed_mode = None if self.p.mode == FROM_INPUT else self.modes()
        if not ctx.run.live:
            return
        link = Rehastim2Link.open(self.p.port)
        try:
            mode = link.connect()
            if mode != START_MODE:       # still stimulating for an earlier session: stopped first
                link.request(StopChannelListMode())
        except NoAnswer:
            link.close()
            raise UserError(f"the Rehastim2 on {self.p.port} does not answer after the handshake",
                            hint="switch it off and on again") from None
        except BaseException:
            link.close()
            raise
        settings = Settings(self.channels(), self.main_code(), self.inter_pulse_code(), self.sim_envelope,
                            self.p.stale_after, self.p.keep_alive, ctx.base_rate)
        self.stimulator = Stimulator(link, settings, ctx.run, ctx.name)
        ctx.run.emit("stimulator_connected", block=ctx.name, sample=0, port=self.p.port,
                     state=str(self.stimulator.state))

    def consume(self, k0, n, frames):
        currents = frames["current"]
        rows = len(currents)
        first = -(-k0 // self.ratio)                          # the block's first tick in this frame
        widths = frames["pulse_width"] if self.fixed_width is None else np.broadcast_to(self.fixed_width, currents.shape)
        modes = frames["mode"] if self.fixed_mode is None else np.broadcast_to(self.fixed_mode, currents.shape)
        commands = [Command((first + row) * self.ratio, tuple(currents[row]), tuple(widths[row]),
                            tuple(_mode(m) for m in modes[row])) for row in range(rows)]
        if self.stimulator is None:
            self._simulate(commands)
            return
        fresh = self.ctx.run.inputs_age() <= self.p.stale_after
        self.stimulator.beat(fresh)
        self.stimulator.hand(commands[-1] if commands else None)

    def _simulate(self, commands) -> None:
        """Not live: no device; the envelope applied (its hits recorded), nothing sent."""
        if self.sim_envelope is None:
            return
        channels = self.channels()
        for command in commands:
            _, _, hits = self.sim_envelope.apply(dict(zip(channels, command.current)), dict(zip(channels, command.width)))
            for hit in hits:
                self.sim_hits[(hit.channel, hit.limit)] += 1
                self.ctx.run.emit("limit", block=self.ctx.name, sample=command.sample, **hit.as_event())

    def safe(self):
        stimulator = getattr(self, "stimulator", None)
        if stimulator is not None:
            stimulator.stop("the run ended")

    def close(self):
        stimulator = getattr(self, "stimulator", None)
        if stimulator is not None:
            stimulator.close()

    def status(self):
        stimulator = getattr(self, "stimulator", None)
        if stimulator is None:
            hits = getattr(self, "sim_hits", Counter())
            out = {"state": "simulated" if hasattr(self, "sim_hits") else "closed",
                   "hits": sum(hits.values()), "limits": limit_counts(hits)}
            if getattr(self, "sim_envelope", None) is not None:
                out["envelope"] = self.sim_envelope.summary()
            return out
        out = stimulator.status()
        out["port"] = self.p.port
        if self.p.labels is not None:
            out["labels"] = [str(label) for label in self.p.labels]
        return out


def _mode(value) -> int:
    """A mode input's value: 0, 1 or 2 (anything else: single, the mildest)."""
    value = float(value)
    return int(value) if math.isfinite(value) and value in (0.0, 1.0, 2.0) else 0


__all__ = ["Rehastim2", "State"]
