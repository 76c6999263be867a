"""The stimulation safety envelope: per channel, what a command may be before it reaches a
stimulator, enforced inside the stimulator's sink, independent of every block upstream.

Declared in the graph, per channel (or once for all channels, with per-channel overrides):

    max_current     mA    the current of a pulse
    max_pulse_width µs    its width (one phase)
    frequency       Hz    [lowest, highest] stimulation frequency
    max_charge      µC    charge per phase, current × width (1 mA × 1 µs = 1 nC)
    max_step        mA    the largest change of a channel's current from one update to the next
    max_on          s     the longest a channel may stimulate without a pause (current > 0); then
                          it is forced off until its command returns to 0

and one policy for a command outside it, `on_violation`: clamp (the command is brought inside:
current and width to their maxima, the charge by lowering the current, the step to ±max_step
from the last current sent) or refuse (the channel is sent 0 mA for this update; a step is
refused by keeping the last current sent). A NaN or infinite command is always refused (0 mA),
whatever the policy. Every hit is reported: the sink records it and shows it.

What leaves the envelope is what the device can deliver: the current on its grid (the
Rehastim2: whole mA), rounded towards the last current sent (so a step never grows by the
rounding), the width floored to whole µs. The charge is that of the pulse the device delivers:
it raises widths under `min_width` (20 µs) to it. Where the step limit and an upper limit
disagree — a decrease of the current held back by max_step while the width has grown past the
charge limit — the upper limit wins: a fast decrease is safe, a pulse above its charge is not.

Each envelope is checked against the device's own ranges (`DeviceRanges`: the Rehastim2's
0–130 mA, 20–500 µs, 1–50 Hz): an envelope beyond them (200 mA, say) is a declaration error.

While a stimulator is armed, its envelope may change (`rehabflow set`) only to a narrower one:
`narrows(old, new)` gives the reason a new envelope is not (or None).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

LIMITS = ("max_current", "max_pulse_width", "frequency", "max_charge", "max_step", "max_on")
POLICIES = ("clamp", "refuse")


@dataclass(frozen=True)
class DeviceRanges:
    """What a stimulator can deliver at all (the Rehastim2: ScienceMode2 protocol ranges)."""

    current: float = 130.0          # mA
    pulse_width: float = 500.0      # µs
    frequency: tuple = (1.0, 50.0)  # Hz
    current_step: float = 1.0       # mA: the resolution of the current (the protocol's whole mA)
    min_width: float = 20.0         # µs: narrower pulses are delivered this wide (the firmware)

    def delivered_width(self, width: float) -> float:
        """The width of the pulse the device delivers for `width` µs."""
        return max(width, self.min_width)

    @property
    def charge(self) -> float:      # µC per phase
        return self.current * self.pulse_width / 1000.0


REHASTIM2 = DeviceRanges()


class EnvelopeError(ValueError):
    """A declared envelope that is incomplete, inconsistent or beyond the device: which limit of
    which channel, and what is allowed."""

    def __init__(self, message: str, allowed: str):
        super().__init__(message)
        self.message, self.allowed = message, allowed


@dataclass(frozen=True)
class ChannelLimits:
    """One channel's limits (units as in the module docstring)."""

    max_current: float
    max_pulse_width: float
    frequency: tuple
    max_charge: float
    max_step: float
    max_on: float

    @classmethod
    def declared(cls, channel: int, spec: dict, device: DeviceRanges) -> "ChannelLimits":
        """From a channel's declaration, every limit present, numeric and within the device."""
        missing = [name for name in LIMITS if name not in spec]
        unknown = [name for name in spec if name not in LIMITS]
        where = f"channel {channel}"
        if unknown:
            raise EnvelopeError(f"{where}: unknown limit {', '.join(map(repr, unknown))}", ", ".join(LIMITS))
        if missing:
            raise EnvelopeError(f"{where}: the envelope has no {', '.join(missing)}",
                                "every one of " + ", ".join(LIMITS))
        low, high = _band(spec["frequency"], where)
        limits = cls(_positive(spec, "max_current", where), _positive(spec, "max_pulse_width", where),
                     (low, high), _positive(spec, "max_charge", where), _positive(spec, "max_step", where),
                     _positive(spec, "max_on", where))
        limits._within(device, where)
        return limits

    def summary(self) -> str:
        """The limits in a line, for the operator's terminal."""
        return (f"≤{self.max_current:g} mA, ≤{self.max_pulse_width:g} µs, {self.frequency[0]:g}–{self.frequency[1]:g} Hz, "
                f"≤{self.max_charge:g} µC, ±{self.max_step:g} mA/update, ≤{self.max_on:g} s on")

    def _within(self, device: DeviceRanges, where: str) -> None:
        beyond = [(f"max_current {self.max_current:g} mA", self.max_current > device.current,
                   f"at most the device's {device.current:g} mA"),
                  (f"max_pulse_width {self.max_pulse_width:g} µs", self.max_pulse_width > device.pulse_width,
                   f"at most the device's {device.pulse_width:g} µs"),
                  (f"frequency {self.frequency[0]:g}–{self.frequency[1]:g} Hz",
                   self.frequency[0] < device.frequency[0] or self.frequency[1] > device.frequency[1],
                   f"within the device's {device.frequency[0]:g}–{device.frequency[1]:g} Hz"),
                  (f"max_charge {self.max_charge:g} µC", self.max_charge > device.charge,
                   f"at most the device's {device.charge:g} µC")]
        below = [(f"max_pulse_width {self.max_pulse_width:g} µs", self.max_pulse_width < device.min_width,
                  f"at least the device's narrowest pulse, {device.min_width:g} µs"),
                 (f"max_step {self.max_step:g} mA", self.max_step < device.current_step,
                  f"at least the device's current resolution, {device.current_step:g} mA"),
                 (f"max_current {self.max_current:g} mA", self.max_current < device.current_step,
                  f"at least the device's current resolution, {device.current_step:g} mA")]
        for what, wrong, allowed in below:
            if wrong:
                raise EnvelopeError(f"{where}: {what} is below what the device can deliver", allowed)
        for what, wrong, allowed in beyond:
            if wrong:
                raise EnvelopeError(f"{where}: {what} is beyond what the device can deliver", allowed)


def _positive(spec: dict, name: str, where: str) -> float:
    value = spec[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < math.inf:
        raise EnvelopeError(f"{where}: {name} must be a positive number, got {value!r}", "a number > 0")
    return float(value)


def _band(value, where: str) -> tuple:
    ok = isinstance(value, (list, tuple)) and len(value) == 2 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < math.inf for v in value)
    if not ok or not value[0] <= value[1]:
        raise EnvelopeError(f"{where}: frequency must be [lowest, highest] in Hz, got {value!r}",
                            "[lowest, highest], 0 < lowest ≤ highest")
    return float(value[0]), float(value[1])


def declared_envelope(spec, channels, device: DeviceRanges = REHASTIM2) -> dict:
    """{channel: ChannelLimits} from a graph's `envelope:` value: a mapping of limits for every
    channel, with optional per-channel overrides under `channels: {N: {...}}`."""
    if not isinstance(spec, dict) or not spec:
        raise EnvelopeError("the stimulator needs a safety envelope", "a mapping of " + ", ".join(LIMITS)
                            + " (optionally channels: {N: {…}} per channel)")
    common = {k: v for k, v in spec.items() if k != "channels"}
    per_channel = spec.get("channels") or {}
    if not isinstance(per_channel, dict):
        raise EnvelopeError("envelope.channels must map channel numbers to limits", "{1: {max_current: 10}}")
    stray = [c for c in per_channel if c not in channels]
    if stray:
        raise EnvelopeError(f"envelope.channels names channel(s) {stray} the stimulator does not drive",
                            "the channels of the block: " + ", ".join(map(str, channels)))
    return {channel: ChannelLimits.declared(channel, {**common, **(per_channel.get(channel) or {})}, device)
            for channel in channels}


@dataclass
class Hit:
    """One limit hit: which channel and limit, what was asked, what was sent."""

    channel: int
    limit: str
    asked: float
    sent: float

    def as_event(self) -> dict:
        asked = self.asked if math.isfinite(self.asked) else repr(self.asked)   # JSON has no NaN
        return {"channel": self.channel, "limit": self.limit, "asked": asked, "sent": self.sent}


@dataclass
class Envelope:
    """The envelope in force in a sink: its limits, its policy, and what it has sent (the last
    current per channel, for the step limit; how long each channel has been on)."""

    limits: dict                          # channel -> ChannelLimits
    policy: str = "clamp"
    frequency: float = 20.0               # Hz: the stimulation frequency (checked once)
    update_interval: float | None = None  # s between updates (default: one per period, 1 / frequency)
    device: DeviceRanges = REHASTIM2
    last_current: dict = field(default_factory=dict)
    on_since: dict = field(default_factory=dict)       # channel -> seconds on so far
    locked_off: set = field(default_factory=set)       # channels past max_on, until released

    def __post_init__(self):
        if self.policy not in POLICIES:
            raise EnvelopeError(f"on_violation must be clamp or refuse, got {self.policy!r}", ", ".join(POLICIES))
        for channel, limits in self.limits.items():
            low, high = limits.frequency
            if not low <= self.frequency <= high:
                raise EnvelopeError(f"channel {channel}: the stimulation frequency {self.frequency:g} Hz is outside "
                                    f"its envelope {low:g}–{high:g} Hz", f"a frequency in {low:g}–{high:g} Hz")
        self.last_current = {channel: 0.0 for channel in self.limits}
        self.on_since = {channel: 0.0 for channel in self.limits}
        if self.update_interval is None:
            self.update_interval = 1.0 / self.frequency

    def summary(self) -> str:
        """The envelope in a line: the limits (per channel where they differ) and the policy."""
        lines = {channel: limits.summary() for channel, limits in self.limits.items()}
        if len(set(lines.values())) == 1:
            return f"{next(iter(lines.values()))}; {self.policy}"
        return "; ".join(f"ch {channel}: {text}" for channel, text in lines.items()) + f"; {self.policy}"

    def apply(self, currents: dict, widths: dict, interval: float | None = None) -> tuple[dict, dict, list]:
        """One update: {channel: mA} and {channel: µs} asked → (currents, widths, hits) to send,
        on the device's grid; interval: s since the previous update (default update_interval),
        what a channel's on-time grows by."""
        period = self.update_interval if interval is None else interval
        out_current, out_width, hits = {}, {}, []
        for channel, limits in self.limits.items():
            current, width, channel_hits = self._channel(channel, limits, float(currents[channel]),
                                                         float(widths[channel]), period)
            out_current[channel], out_width[channel] = current, width
            hits += channel_hits
        return out_current, out_width, hits

    def _channel(self, channel: int, limits: ChannelLimits, current: float, width: float, period: float):
        hits = []
        refuse = self.policy == "refuse"

        def hit(limit, asked, sent):
            hits.append(Hit(channel, limit, asked, sent))
            return sent
        if not (math.isfinite(current) and math.isfinite(width)):
            hit("not a number", current if not math.isfinite(current) else width, 0.0)
            current, width = 0.0, 0.0
        current, width = max(current, 0.0), max(width, 0.0)
        if current > limits.max_current:
            current = hit("max_current", current, 0.0 if refuse else limits.max_current)
        if width > limits.max_pulse_width:
            width = hit("max_pulse_width", width, 0.0 if refuse else limits.max_pulse_width)
            current = 0.0 if refuse else current
        width = math.floor(width + 1e-9)                              # whole µs
        charge_current = limits.max_charge * 1000.0 / self.device.delivered_width(width)   # mA at max_charge
        if current > charge_current:
            current = hit("max_charge", current, 0.0 if refuse else charge_current)
        last = self.last_current[channel]
        if abs(current - last) > limits.max_step + 1e-12:
            stepped = last + math.copysign(limits.max_step, current - last)
            current = hit("max_step", current, last if refuse else stepped)
        current = min(self._on_grid(current, last), self._grid_below(limits.max_current),
                      self._grid_below(charge_current))               # the upper limits win
        current = self._on_time(channel, limits, current, period, hit)
        self.last_current[channel] = current
        return current, float(width), hits

    def _on_grid(self, current: float, last: float) -> float:
        """`current` on the device's grid, rounded towards `last` (down when it is at or above)."""
        steps = current / self.device.current_step
        rounded = math.floor(steps + 1e-9) if current >= last else math.ceil(steps - 1e-9)
        return rounded * self.device.current_step

    def _grid_below(self, limit: float) -> float:
        """The largest current on the device's grid at or below an upper limit."""
        return math.floor(limit / self.device.current_step + 1e-9) * self.device.current_step

    def _on_time(self, channel: int, limits: ChannelLimits, current: float, period: float, hit) -> float:
        if channel in self.locked_off:
            if current <= 0.0:
                self.locked_off.discard(channel)      # released: it may stimulate again
            else:
                return hit("max_on", current, 0.0)
        if current <= 0.0:
            self.on_since[channel] = 0.0
            return current
        self.on_since[channel] += period
        if self.on_since[channel] > limits.max_on + 1e-12:
            self.locked_off.add(channel)
            self.on_since[channel] = 0.0
            return hit("max_on", current, 0.0)
        return current


# ------------------------------------------------------------------ changing it while armed
#: the limits that narrow by going down, with their units (the frequency band narrows by
#: staying inside the old one)
UPPER_LIMITS = {"max_current": "mA", "max_pulse_width": "µs", "max_charge": "µC", "max_step": "mA", "max_on": "s"}


def narrows(old: dict, new: dict) -> str | None:
    """None if the envelope `new` is everywhere equal to or stricter than `old` (both
    {channel: ChannelLimits}, as declared_envelope gives them): on every channel each of
    max_current, max_pulse_width, max_charge, max_step and max_on at most its old value, the
    frequency band inside the old one. Otherwise the reason, naming the first channel and
    limit that would widen — a stimulator that is armed takes only a narrower envelope."""
    if set(new) != set(old):
        return (f"it drives channels {sorted(old)}, and the new envelope is for channels "
                f"{sorted(new)}")
    for channel in sorted(old):
        before, after = old[channel], new[channel]
        for name, unit in UPPER_LIMITS.items():
            was, now = getattr(before, name), getattr(after, name)
            if now > was:
                return f"channel {channel}: {name} would rise from {was:g} to {now:g} {unit}"
        (low, high), (new_low, new_high) = before.frequency, after.frequency
        if new_low < low or new_high > high:
            return (f"channel {channel}: the frequency band {new_low:g}–{new_high:g} Hz is not inside "
                    f"{low:g}–{high:g} Hz")
    return None
