"""Live runs: frames paced by the monotonic clock, their task execution time measured, overruns
handled by a declared policy — what xPC Target does for a real-time target application.

**When a frame runs.** Frame w covers base-rate samples [k0, k0+n). It is *released* when its
last sample is due, at R_w = t0 + (k0 + n) / (rate · speed): by then a device has acquired those
samples, so a live source's `produce(k0, n)` can return them. Its deadline is the next frame's
release. t0 is the session's start instant, shared by every node of a session (a node converts
the leader's wall-clock start instant to its own monotonic clock), so nodes stay in step through
their deadlines, never by free-running loops.

**How it waits**, and at which priority (`live: {priority: auto | realtime | normal}`). Measured
here (bench/live_bench.py, a 2-vCPU VM shared with other work, load 5): an ordinary process that
sleeps to a deadline wakes a median 80–100 µs late and p99 4–15 ms late, whenever another
process holds the core; spinning on the clock does not help it (a spinning process uses up its
share and is preempted just before its release: p99 got worse, 14 ms). Under SCHED_FIFO the
kernel wakes the pacing thread within ~25 µs and nothing ordinary preempts it: sleeping until
SPIN = 100 µs before the release and spinning the rest made every frame start within a few µs
(p99 3 µs, no overrun at load 5). So:
- `realtime`: the pacing thread (only it: not the recorder's, not zenoh's, not child processes)
  runs under SCHED_FIFO for the run, sleeps, then spins the last SPIN; refused clearly where the
  system does not allow it;
- `normal`: it sleeps to the release, nothing else (median ~0.1 ms late);
- `auto` (the default): realtime where the system allows it, else normal (said in the status).

**What it measures**, per frame: the start lateness (actual start − R_w, the frame-start jitter),
the task execution time TET (end of the frame's work − its start: kernel and I/O), and whether it
overran (ended after its deadline). A frame that overruns pushes the next one late; the pacer never
skips a frame (a skipped frame would corrupt filter state and the sample clock), it runs late ones
back to back until it has caught up.

**Overrun policy** (`live: {overrun: …}`): count (only count), warn (count and say so, at most
once a second), stop (end the run: the sinks go to their safe state and the recording says why).

**No pause for garbage collection**: a live run's loop runs inside `pipeline.heap.frozen_heap`,
so Python's collector never goes over the process's objects while it is paced (a full collection
with the main job's kernels loaded pauses every thread 135-175 ms here).
"""
from __future__ import annotations

import os
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..errors import UserError

SPIN = 100e-6              # s: under SCHED_FIFO, spun on the clock before a release (see above)
OVERRUN_POLICIES = ("count", "warn", "stop")
PRIORITIES = ("auto", "realtime", "normal")
FIFO_PRIORITY = 50         # SCHED_FIFO priority of a pacing thread (1 … 99; above kernel worker defaults)
WINDOW_SECONDS = 5.0       # the statistics shown live cover this much wall time


class Overrun(Exception):
    """The overrun policy `stop` ended the run."""

    def __init__(self, frame: int, tet: float, period: float, lateness: float = 0.0):
        cause = (f"it started {lateness * 1e3:.3f} ms late (the process was not scheduled in time) and its "
                 f"work took {tet * 1e3:.3f} ms" if lateness + tet > period > tet
                 else f"task execution time {tet * 1e3:.3f} ms")
        super().__init__(f"frame {frame} overran its deadline: {cause}, for a frame of {period * 1e3:.3f} ms "
                         f"(overrun policy: stop)")
        self.frame = frame


@dataclass
class FrameTiming:
    """One frame's timing, seconds: how late it started, how long its work took, whether it
    ended after its deadline, and how many of its inputs from other nodes were missing at their
    deadline (replaced by the missing-input policy)."""

    lateness: float
    tet: float
    overran: bool
    missed: int = 0

    def row(self) -> tuple:
        """Its row in a timing frame (pipeline.frames.TIMING_COLUMNS)."""
        return (self.lateness, self.tet, float(self.overran), float(self.missed))


class TimingStats:
    """The timing of the last frames (a ring) and counts since the start of the run."""

    def __init__(self, frames: int):
        self.size = max(int(frames), 1)
        self.lateness = np.zeros(self.size)
        self.tet = np.zeros(self.size)
        self.count = 0
        self.overruns = 0
        self.misses = 0              # inputs from other nodes missing at their deadline
        self.lateness_max = 0.0
        self.tet_max = 0.0

    def add(self, timing: FrameTiming) -> None:
        i = self.count % self.size
        self.lateness[i], self.tet[i] = timing.lateness, timing.tet
        self.count += 1
        self.overruns += timing.overran
        self.misses += timing.missed
        self.lateness_max = max(self.lateness_max, timing.lateness)
        self.tet_max = max(self.tet_max, timing.tet)

    def add_rows(self, rows) -> None:
        """Frames timed elsewhere (a node's timing frame: pipeline.frames.TIMING_COLUMNS)."""
        for lateness, tet, overran, missed in rows:
            self.add(FrameTiming(float(lateness), float(tet), bool(overran), int(missed)))

    def summary(self) -> dict:
        """Median, p99 and max (µs) over the recent frames, the maxima and counts of the run."""
        n = min(self.count, self.size)
        late, tet = self.lateness[:n] * 1e6, self.tet[:n] * 1e6
        pick = (lambda a, q: round(float(np.percentile(a, q)), 1)) if n else (lambda a, q: 0.0)
        return {"frames": self.count, "overruns": self.overruns, "misses": self.misses,
                "tet_us": {"p50": pick(tet, 50), "p99": pick(tet, 99), "max": round(float(tet.max()), 1) if n else 0.0,
                           "run_max": round(self.tet_max * 1e6, 1)},
                "jitter_us": {"p50": pick(late, 50), "p99": pick(late, 99),
                              "max": round(float(late.max()), 1) if n else 0.0,
                              "run_max": round(self.lateness_max * 1e6, 1)}}


@dataclass(frozen=True)
class LiveOptions:
    """How a live run (paced by the wall clock) behaves; every member of a session agrees on it.

    speed: pacing, × real time (None: a simulation, as fast as possible, never skips a frame);
    overrun: what a frame that ends after its deadline does (OVERRUN_POLICIES); priority:
    PRIORITIES. Between nodes (pipeline/transport): deadline is how long after a window is due
    a node waits for a missing input (None: one frame's duration, at least 2 ms); missing: "hold"
    repeats the input's last received sample, "zeros" feeds zeros; reconnect: seconds a live
    session keeps running without a lost node (its inputs replaced by the policy) before it
    stops; 0 stops at once. arming: whether an actuator that needs arming (a stimulator) may
    arm — never (`--shadow`, or no terminal to ask), auto (`--arm`: when its gate opens),
    operator (when the operator says so); shadow: `--shadow`, every actuator disarmed (it
    drives nothing and records, per update, what it would have sent).
    """

    speed: float | None = None
    deadline: float | None = None
    missing: str = "hold"
    reconnect: float = 0.0
    overrun: str = "warn"
    priority: str = "auto"
    arming: str = "never"       # may an actuator that needs arming arm: never | auto | operator
    shadow: bool = False        # every actuator disarmed: it records what it would have sent

    @property
    def live(self) -> bool:
        return self.speed is not None

    def deadline_for(self, frame_seconds: float) -> float:
        if self.deadline is not None:
            return self.deadline
        return max(frame_seconds, 0.002)

    @classmethod
    def from_graph(cls, spec: dict | None, speed: float | None) -> "LiveOptions":
        """From a graph's `live:` mapping (checked when the graph was read: pipeline/graph/live.py)."""
        spec = dict(spec or {})
        deadline = spec.get("deadline_ms")
        return cls(speed, None if deadline is None else deadline / 1000.0, spec.get("missing", "hold"),
                   float(spec.get("reconnect_s", 0.0)), spec.get("overrun", "warn"),
                   spec.get("priority", "auto"))


class Pacer:
    """Releases frames at their instants on the monotonic clock and times them. `t0` (monotonic
    seconds) is the instant sample 0 was due: set it when the run starts."""

    def __init__(self, base_rate: float, speed: float, frame: int, policy: str = "warn",
                 warn=None, spin: float = 0.0, t0: float = 0.0):
        if policy not in OVERRUN_POLICIES:
            raise UserError(f"live: overrun must be one of {', '.join(OVERRUN_POLICIES)}, got {policy!r}")
        self.seconds_per_sample = 1.0 / (base_rate * speed)
        self.t0, self.policy, self.spin = t0, policy, spin
        self.warn = warn or (lambda text: None)
        self._warned_at = -1.0
        self.stats = TimingStats(int(WINDOW_SECONDS / (frame * self.seconds_per_sample)) + 1)
        self.frame = 0
        self._started = 0.0

    def due(self, end_sample: int) -> float:
        """The release instant (monotonic) of the frame ending at `end_sample`."""
        return self.t0 + end_sample * self.seconds_per_sample

    def release(self, end_sample: int) -> float:
        """Wait until the frame ending at `end_sample` is released; returns its lateness (s)."""
        due = self.due(end_sample)
        now = time.monotonic()
        if due - now > self.spin:
            time.sleep(due - now - self.spin)
        while time.monotonic() < due:
            pass
        return self.begin(end_sample)

    def begin(self, end_sample: int) -> float:
        """The frame's work begins now (a node paced by its inputs' arrival does not wait for the
        release): returns its lateness (s)."""
        self._started = time.monotonic()
        return self._started - self.due(end_sample)

    def done(self, next_end_sample: int, lateness: float, missed: int = 0,
             end: float | None = None) -> FrameTiming:
        """The frame's work ended at `end` (monotonic; None: now): its timing, counted, and the
        overrun policy applied (raises Overrun under `stop`). next_end_sample: where the next
        frame ends (its release is this frame's deadline); missed: its inputs replaced for being
        late."""
        if end is None:
            end = time.monotonic()
        deadline = self.t0 + next_end_sample * self.seconds_per_sample
        timing = FrameTiming(lateness, end - self._started, end > deadline, missed)
        self.stats.add(timing)
        self.frame += 1
        if timing.overran:
            period = deadline - (self._started - lateness)
            if self.policy == "stop":
                raise Overrun(self.frame - 1, timing.tet, period, lateness)
            if self.policy == "warn" and end - self._warned_at >= 1.0:
                self._warned_at = end
                self.warn(f"overrun at frame {self.frame - 1}: task execution time "
                          f"{timing.tet * 1e3:.3f} ms, {self.stats.overruns} overrun(s) so far")
        return timing


@contextmanager
def pacing_priority(priority: str):
    """Run the block (the pacing loop) at this priority, in this thread only; yields the spin
    the Pacer should use (SPIN under SCHED_FIFO, 0 otherwise) and the class it got."""
    if priority not in PRIORITIES:
        raise UserError(f"live: priority must be one of {', '.join(PRIORITIES)}, got {priority!r}")
    if priority == "normal":
        yield 0.0, "normal"
        return
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
    except (OSError, AttributeError) as exc:
        if priority == "realtime":
            raise UserError(f"live: priority realtime needs SCHED_FIFO, which this system refused ({exc})",
                            hint="run as a user allowed real-time scheduling (e.g. rtprio in "
                                 "/etc/security/limits.conf), or use priority: auto or normal") from None
        yield 0.0, "normal"          # auto: what the system allows
        return
    try:
        yield SPIN, "realtime"
    finally:
        os.sched_setscheduler(0, before[0], before[1])
