"""What the terminal shows while a live run goes, the keys the operator has, and what it says at
the end about deadlines."""
from __future__ import annotations

import os
import sys
import threading
import time

from ..runtime import Listener
from ..runtime.pacing import WINDOW_SECONDS, TimingStats

REDRAW_SECONDS = 0.5
KEYS = "Space: emergency stop (stimulation off at once)   A: arm the stimulator   Ctrl-C: stop the run"
EVENT_LINES = 3              # the newest events shown under the nodes
RECORDED_ONLY = {"would_send"}   # one per update in --shadow: recorded and counted, not shown
REPEAT_SECONDS = 1.0         # a limit hit on the same channel and limit is shown at most this often


class LiveDisplay(Listener):
    """A line per node, redrawn every half second on a terminal: its task execution time (median,
    p99, max over the last WINDOW_SECONDS), frame-start jitter, overruns, inputs missed and the
    state of its I/O blocks; under them the newest events (limit hits, arming, device errors).
    Off the terminal it prints nothing while the run goes. On a terminal it also reads keys:
    Space sets the run's emergency stop, A arms (controls: the pipeline.block.RunContext the run
    was given)."""

    def __init__(self, speed: float, stream=None, controls=None):
        self.speed = speed
        self.stream = stream or sys.stderr
        self.on_terminal = self.stream.isatty()
        self.controls = controls
        self.ring = 1
        self.stats: dict = {}
        self.devices: dict = {}
        self.events: list = []
        self._drawn = 0
        self._next = 0.0
        self._keys = None
        self._quiet_until: dict = {}

    def begin(self, run) -> None:
        """run: the Session (or the launcher) with its model and frame."""
        self.ring = int(WINDOW_SECONDS * run.model.base_rate / run.frame * self.speed) + 1
        if self.on_terminal and self.controls is not None and sys.stdin.isatty():
            self._keys = KeyReader(self._on_key)
            self._keys.start()

    def timing(self, node, first_frame, rows, devices) -> None:
        self.stats.setdefault(node, TimingStats(self.ring)).add_rows(rows)
        self.devices[node] = devices
        self._redraw()

    def event(self, event) -> None:
        if event.get("kind") in RECORDED_ONLY or self._repeats(event):
            return
        self.events.append(describe_event(event))
        if not self.on_terminal:          # what matters is said even where nothing is redrawn
            self.stream.write(f"{self.events[-1]}\n")
        self._redraw(force=True)

    def _repeats(self, event) -> bool:
        """A limit hit of the same channel and limit within REPEAT_SECONDS of the last one shown:
        counted in the stimulator's line (and recorded), not shown again."""
        if event.get("kind") != "limit":
            return False
        key, now = (event.get("block"), event.get("channel"), event.get("limit")), time.monotonic()
        if now < self._quiet_until.get(key, 0.0):
            return True
        self._quiet_until[key] = now + REPEAT_SECONDS
        return False

    def _on_key(self, key: str) -> None:
        if key == " ":
            self.controls.estop.trip("Space at the terminal")
            self.events.append("EMERGENCY STOP (Space)")
        elif key in "aA":
            self.controls.operator_armed.set()
            self.events.append("arm requested (A)")
        self._redraw(force=True)

    def _redraw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not self.on_terminal or (now < self._next and not force):
            return
        self._next = now + REDRAW_SECONDS
        lines = [line for node, stats in self.stats.items()
                 for line in node_lines(node, stats.summary(), self.devices.get(node, {}))]
        lines += [f"  {text}" for text in self.events[-EVENT_LINES:]]
        if self._keys is not None:
            lines.append(KEYS)
        up = f"\x1b[{self._drawn}F" if self._drawn else ""
        self.stream.write(up + "".join(f"\x1b[2K{line}\n" for line in lines))
        self.stream.flush()
        self._drawn = len(lines)

    def end(self, result) -> None:
        if self._keys is not None:
            self._keys.stop()
        if self.on_terminal and self._drawn:
            self.stream.write(f"\x1b[{self._drawn}F\x1b[J")
            self.stream.flush()
        for text in self.events if self.on_terminal else ():
            self.stream.write(f"{text}\n")


class KeyReader:
    """Single keys from the terminal (cbreak mode) to a callback, on a thread of its own; the
    terminal is put back as it was when it stops."""

    def __init__(self, on_key):
        import termios          # here: only a live run at a terminal reads keys
        self.on_key = on_key
        self.fd = sys.stdin.fileno()
        self._saved = termios.tcgetattr(self.fd)
        self._stopped = threading.Event()

    def start(self) -> None:
        import tty
        tty.setcbreak(self.fd)
        threading.Thread(target=self._read, name="rehabflow-keys", daemon=True).start()

    def _read(self) -> None:
        import select
        while not self._stopped.is_set():
            ready, _, _ = select.select([self.fd], [], [], 0.1)
            if ready:
                key = os.read(self.fd, 1).decode(errors="replace")
                if key:
                    self.on_key(key)

    def stop(self) -> None:
        import termios
        self._stopped.set()
        termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)


def describe_event(event: dict) -> str:
    """One line for an I/O block's event."""
    fields = {k: v for k, v in event.items() if k not in ("kind", "block", "node", "sample")}
    where = event.get("block", "?")
    details = ", ".join(f"{k} {_value(v)}" for k, v in fields.items())
    return f"{event.get('kind', 'event')} ({where}, sample {event.get('sample', '?')})" + (f": {details}" if details else "")


def _value(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def node_lines(node: str, summary: dict, devices: dict) -> list[str]:
    """The node's timing line, then its I/O blocks: a stimulator on lines of its own (its
    state, every channel, the envelope, the limits hit), the others on the node's line."""
    tet, jitter = summary["tet_us"], summary["jitter_us"]
    line = (f"{node}: TET {tet['p50']:.0f}/{tet['p99']:.0f}/{tet['max']:.0f} µs (p50/p99/max, last "
            f"{WINDOW_SECONDS:g} s), start jitter p99 {jitter['p99']:.0f} µs, overruns {summary['overruns']}, "
            f"inputs missed {summary['misses']}")
    others = {name: state for name, state in devices.items() if "envelope" not in state}
    if others:
        line += "; " + ", ".join(f"{name}: {describe_device(state)}" for name, state in others.items())
    lines = [line]
    for name, state in devices.items():
        if name not in others:
            lines += stimulator_lines(name, state)
    return lines


def describe_device(state: dict) -> str:
    return " ".join(f"{key} {value}" for key, value in state.items()) or "ok"


def stimulator_lines(name: str, state: dict) -> list[str]:
    """A stimulator's state for the operator: what it is doing, per channel what it sends, the
    envelope in force and how often each limit was hit."""
    head = f"  {name}: {str(state.get('state', '?')).upper()}"
    if state.get("port"):
        head += f" on {state['port']}"
    if "would_send" in state:
        head += f", {state['would_send']} update(s) not sent (shadow)"
    elif "updates" in state:
        head += f", {state['updates']} update(s)"
    if state.get("reason"):
        head += f" — stopped: {state['reason']}"
    lines = [head]
    labels = state.get("labels") or []
    channels = state.get("channels") or {}
    if channels:
        cells = []
        for i, (channel, sent) in enumerate(channels.items()):
            label = f"{labels[i]} " if i < len(labels) else ""
            mode = ("single", "doublet", "triplet")[sent["mode"]] if sent.get("mode") in (0, 1, 2) else "?"
            cells.append(f"{label}ch {channel}: {sent['current']:g} mA {sent['pulse_width']:g} µs {mode}")
        lines.append("    " + " | ".join(cells))
    if state.get("gate"):
        gate = " ".join(f"{what} {'✓' if met else '✗'}" for what, met in state["gate"].items())
        lines.append(f"    arming gate: {gate}" + ("" if state["gate"].get("consent", True) else " — A arms"))
    lines.append(f"    envelope: {state['envelope']}")
    limits = state.get("limits") or {}
    hits = ", ".join(f"{what} ×{count}" for what, count in limits.items())
    lines.append(f"    limit hits: {state.get('hits', 0)}" + (f" ({hits})" if hits else ""))
    return lines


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
