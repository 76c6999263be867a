"""What the terminal shows while a live run goes, and what it says at the end about deadlines."""
from __future__ import annotations

import sys
import time

from ..runtime import Listener
from ..runtime.pacing import WINDOW_SECONDS, TimingStats

REDRAW_SECONDS = 0.5


class LiveDisplay(Listener):
    """A line per node, redrawn every half second on a terminal: its task execution time (median,
    p99, max over the last WINDOW_SECONDS), frame-start jitter, overruns, inputs missed and the
    state of its I/O blocks. Off the terminal it prints nothing while the run goes."""

    def __init__(self, speed: float, stream=None):
        self.speed = speed
        self.stream = stream or sys.stderr
        self.on_terminal = self.stream.isatty()
        self.ring = 1
        self.stats: dict = {}
        self.devices: dict = {}
        self._drawn = 0
        self._next = 0.0

    def begin(self, run) -> None:
        """run: the Session (or the launcher) with its model and frame."""
        self.ring = int(WINDOW_SECONDS * run.model.base_rate / run.frame * self.speed) + 1

    def timing(self, node, first_frame, rows, devices) -> None:
        self.stats.setdefault(node, TimingStats(self.ring)).add_rows(rows)
        self.devices[node] = devices
        now = time.monotonic()
        if self.on_terminal and now >= self._next:
            self._next = now + REDRAW_SECONDS
            self._draw()

    def _draw(self) -> None:
        lines = [node_line(node, stats.summary(), self.devices.get(node, {})) for node, stats in self.stats.items()]
        up = f"\x1b[{self._drawn}F" if self._drawn else ""
        self.stream.write(up + "".join(f"\x1b[2K{line}\n" for line in lines))
        self.stream.flush()
        self._drawn = len(lines)

    def end(self, result) -> None:
        if self.on_terminal and self._drawn:
            self.stream.write(f"\x1b[{self._drawn}F\x1b[J")
            self.stream.flush()


def node_line(node: str, summary: dict, devices: dict) -> str:
    tet, jitter = summary["tet_us"], summary["jitter_us"]
    line = (f"{node}: TET {tet['p50']:.0f}/{tet['p99']:.0f}/{tet['max']:.0f} µs (p50/p99/max, last "
            f"{WINDOW_SECONDS:g} s), start jitter p99 {jitter['p99']:.0f} µs, overruns {summary['overruns']}, "
            f"inputs missed {summary['misses']}")
    if devices:
        line += "; " + ", ".join(f"{name}: {describe_device(state)}" for name, state in devices.items())
    return line


def describe_device(state: dict) -> str:
    return " ".join(f"{key} {value}" for key, value in state.items()) or "ok"


def deadline_lines(timing: dict, frame_seconds: float) -> list[str]:
    """How a live run met its deadlines, per node (from Result.timing)."""
    lines = []
    for node, summary in timing.items():
        tet, jitter = summary["tet_us"], summary["jitter_us"]
        frames = summary["frames"]
        share = 100.0 * summary["overruns"] / frames if frames else 0.0
        verdict = "every deadline met" if not summary["overruns"] and not summary["misses"] else \
            f"{summary['overruns']} overrun(s) ({share:.2f}%), {summary['misses']} input(s) missed"
        lines.append(f"deadlines ({node}): {frames} frames of {frame_seconds * 1e3:g} ms, {verdict}; TET max "
                     f"{tet['run_max']:.0f} µs (last {WINDOW_SECONDS:g} s: p50 {tet['p50']:.0f}, p99 {tet['p99']:.0f}); "
                     f"start jitter max {jitter['run_max']:.0f} µs (p50 {jitter['p50']:.0f}, p99 {jitter['p99']:.0f})")
    return lines
