"""Logging a layout's signals to a rerun recording stream, a batch of samples at a time.

Every call sends whole columns (`send_columns`: one call per signal and batch, never one per
sample): a vector signal is one entity with one series per element (multi-series); an event
signal (a flag such as a grasp onset or a trial's reset) becomes markers where it turns on; a
text signal (the trial, the phase) a line of text where its value changes; a `trials` panel's
signals are cut at the trial boundaries and each trial logged to its own entity on the
`trial_time` timeline, so that the trials lie over each other. `points` panels show a held
signal (the RMS of the last trial) as one point where it changes.

The logger keeps, per signal, the last sample it saw, so that an onset or a change across two
batches is found; batches of one signal must come in sample order.
"""
from __future__ import annotations

import numpy as np

from .entities import (TIMELINE, TRIAL_TIMELINE, entity, event_entity, text_entity,
                       threshold_entity, trial_entity)
from .facts import GraphFacts
from .layout import Layout


class FrameLogger:
    """Sends a layout's signals to one rerun RecordingStream (call from one thread only)."""

    def __init__(self, stream, layout: Layout, facts: GraphFacts):
        import pyarrow as pa
        import rerun as rr      # here: rerun costs ~0.5 s to import, and only viewing needs it
        self.rr, self.pa = rr, pa
        self.stream = stream
        self.layout = layout
        self.facts = facts
        self.roles = _roles(layout)           # signal -> {"lines", "points", "events", "text", "trials"}
        self.marker_level = _marker_levels(layout)
        self.trial_seconds = next((p.trial_seconds for p in layout.panels if p.trial_seconds), None)
        self.thresholds = [(threshold_entity(p.title), p.threshold) for p in layout.panels
                           if p.threshold is not None and p.kind in ("lines", "points")]
        self._last: dict = {}                 # signal -> its last row seen (for onsets and changes)
        self._scalars_descriptor = rr.Scalars.descriptor_scalars()
        self._offsets: dict = {}              # (rows, width) -> a Scalars column's offsets
        self._first_time: float | None = None

    # -- static styles, once --
    def begin(self) -> None:
        rr, log = self.rr, self.stream.log
        for name, roles in self.roles.items():
            signal = self.facts.signals[name]
            names = self.layout.series.get(name) or _series_names(signal)
            if "lines" in roles:
                log(entity(name), rr.SeriesLines(names=names), static=True)
            elif "points" in roles:
                log(entity(name), rr.SeriesPoints(names=names, marker_sizes=[4.0] * len(names)), static=True)
            if "events" in roles:
                log(event_entity(name), rr.SeriesPoints(names=[name], markers=["diamond"], marker_sizes=[6.0]),
                    static=True)
        for path, _ in self.thresholds:
            log(path, rr.SeriesLines(names=["threshold"], colors=[[200, 60, 60]], widths=[1.0]), static=True)

    # -- data --
    def frames(self, frames: dict) -> None:
        """Log a batch as a session hands it out: {"block.port": (index of the first row at the
        signal's rate, rows)}, every signal of the layout or any subset."""
        start, end = None, None
        clocks: dict = {}          # (first, rows, rate) -> (times, their time column): made once
        for name, (first, rows) in frames.items():
            signal = self.facts.signals.get(name)
            if signal is None or name not in self.roles or not len(rows):
                continue
            key = (first, len(rows), signal.rate)
            if key not in clocks:
                times = (first + np.arange(len(rows))) / signal.rate
                clocks[key] = (times, self.rr.TimeColumn(TIMELINE, duration=_ns(times)))
            times, column = clocks[key]
            self.scalars(name, times, rows, column)
            self.changes(name, first, rows)
            start = times[0] if start is None else min(start, times[0])
            end = times[-1] if end is None else max(end, times[-1])
        if start is not None:
            self.threshold_lines(start, end)

    def scalars(self, name: str, times: np.ndarray, rows: np.ndarray, column=None) -> None:
        """The signal's values at these sample-clock times (its lines, points or trials);
        column: those times as a rerun TimeColumn, if made already (signals alike share one)."""
        roles = self.roles.get(name, ())
        rows = np.asarray(rows).reshape(len(rows), -1)
        if "lines" in roles:
            self._send(entity(name), times, rows, column)
        if "trials" in roles and self.trial_seconds:
            self._send_trials(name, times, rows)

    def changes(self, name: str, first: int, rows: np.ndarray) -> None:
        """The signal's consecutive rows from row index `first` (at its rate), for what is found
        from one sample to the next: onsets, changes of value, held points."""
        roles = self.roles.get(name, ())
        if not ({"events", "text", "points"} & set(roles)) or not len(rows):
            return
        rows = np.asarray(rows).reshape(len(rows), -1)
        previous = self._last.get(name)
        before = np.vstack([previous, rows[:-1]]) if previous is not None else np.vstack([rows[:1] * 0, rows[:-1]])
        self._last[name] = rows[-1:].copy()
        times = (first + np.arange(len(rows))) / self.facts.signals[name].rate
        if "events" in roles:
            on = np.any(rows != 0, axis=1) & ~np.any(before != 0, axis=1)
            if on.any():
                level = np.full((int(on.sum()), 1), self.marker_level.get(name, 1.0))
                self._send(event_entity(name), times[on], level)
        changed = np.any(rows != before, axis=1)
        if previous is None:
            changed[0] = True
        if not changed.any():
            return
        if "points" in roles:
            self._send(entity(name), times[changed], rows[changed])
        if "text" in roles:
            labels = self.layout.labels.get(name)
            texts = [f"{name.rsplit('.', 1)[1]}: {_text(row, labels)}" for row in rows[changed]]
            self.stream.send_columns(text_entity(name), indexes=[self.rr.TimeColumn(TIMELINE, duration=times[changed])],
                                     columns=self.rr.TextLog.columns(text=texts))

    def warn(self, frames: dict, text: str) -> None:
        """A warning line at the start of a batch (entity /text/viewer)."""
        name, (first, _) = next(iter(frames.items()))
        signal = self.facts.signals.get(name)
        at = np.array([first / signal.rate if signal is not None else 0.0])
        self.stream.send_columns("/text/viewer", indexes=[self.rr.TimeColumn(TIMELINE, duration=at)],
                                 columns=self.rr.TextLog.columns(text=[text], level=["WARN"]))

    def threshold_lines(self, start: float, end: float) -> None:
        """Each panel's threshold as a line over [start, end] s of sample clock."""
        for path, value in self.thresholds:
            self._send(path, np.array([start, end]), np.full((2, 1), value))

    # -- sending --
    def _send(self, path: str, times, rows, column=None) -> None:
        if column is None:
            column = self.rr.TimeColumn(TIMELINE, duration=_ns(times))
        self.stream.send_columns(path, indexes=[column], columns=[self._scalars(rows)])

    def _scalars(self, rows):
        """rows (n, width) as a Scalars column of n rows of `width` series each: the column
        made directly, with offsets made once per shape (what rr.Scalars.columns does in
        general costs 0.1 ms a call more, ~40% of a small send), and the values handed over
        as an arrow array of the same memory (given a numpy array, rerun copies it: 13% of
        the viewer's thread in a simulation)."""
        rr = self.rr
        rows = np.ascontiguousarray(rows, np.float64).reshape(len(rows), -1)
        shape = rows.shape
        offsets = self._offsets.get(shape)
        if offsets is None:
            offsets = self._offsets[shape] = np.arange(0, shape[0] * shape[1] + 1, shape[1], dtype=np.int32)
        values = self.pa.array(rows.reshape(-1))
        return rr.ComponentColumn(self._scalars_descriptor, rr.components.ScalarBatch(values), offsets=offsets)

    def _send_trials(self, name: str, times: np.ndarray, rows: np.ndarray) -> None:
        """Cut at trial boundaries: trial n (from 1) covers [(n − 1)·T, n·T) s."""
        rr = self.rr
        trial = np.floor(times / self.trial_seconds + 1e-9).astype(np.int64) + 1
        cuts = np.flatnonzero(np.diff(trial)) + 1
        for part in np.split(np.arange(len(times)), cuts):
            n = int(trial[part[0]])
            since = times[part] - (n - 1) * self.trial_seconds
            self.stream.send_columns(
                trial_entity(name, n),
                indexes=[rr.TimeColumn(TIMELINE, duration=_ns(times[part])),
                         rr.TimeColumn(TRIAL_TIMELINE, duration=_ns(since))],
                columns=[self._scalars(rows[part])])


def _ns(seconds) -> np.ndarray:
    """Seconds as a timedelta64[ns] column (what rerun stores; converting floats costs it more)."""
    return np.round(np.asarray(seconds, np.float64) * 1e9).astype(np.int64).view("timedelta64[ns]")


def _roles(layout: Layout) -> dict:
    """What each signal is logged as, from the panels that show it."""
    roles: dict = {}
    for panel in layout.panels:
        for name in panel.signals:
            role = "lines" if panel.kind == "lines" else panel.kind
            roles.setdefault(name, set()).add(role)
        for name in panel.markers:
            roles.setdefault(name, set()).add("events")
    return {name: sorted(r) for name, r in roles.items()}


def _marker_levels(layout: Layout) -> dict:
    """Where an event's markers sit: on the threshold of the panel that shows them, else at 1."""
    levels: dict = {}
    for panel in layout.panels:
        for name in panel.markers:
            if panel.threshold is not None:
                levels.setdefault(name, panel.threshold)
    return levels


def _series_names(signal) -> list[str]:
    if signal.width == 1:
        return [signal.name]
    return [f"{signal.name}[{j}]" for j in range(signal.width)]


def _text(row, labels) -> str:
    if row.size == 1:
        value = row[0]
        if labels is not None and float(value).is_integer() and 0 <= int(value) < len(labels):
            return labels[int(value)]
        return f"{value:g}" if isinstance(value, (float, np.floating)) else str(value)
    return "[" + ", ".join(f"{v:g}" for v in row) + "]"
