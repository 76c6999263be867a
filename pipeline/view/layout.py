"""The panels a session is shown in: the graph file's own `views:`, or a default layout made
from the block types the graph has.

The default layout follows the paper's figures: EMG raw / filtered / envelope / α with the
intent threshold and the grasp and release onsets; the stimulation per channel; the joint
angles against the desired ones, on the sample clock and overlaid trial by trial; the RMS error
per trial against its target; the trial and phase as text. A graph with none of those blocks
gets one panel per block. Block types are named here as text (the engine imports no block):
the layout knows them as a viewer would, by what they compute.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .facts import GraphFacts

#: names of the series of vector outputs whose elements mean something, by (type, port)
SERIES_NAMES = {("stim_intensity_law", "current"): ("FPL", "EDC"),
                ("stim_intensity_law", "pulse_width"): ("FPL", "EDC"),
                ("stim_intensity_law", "frequency"): ("FPL", "EDC"),
                ("trial_metrics", "rms"): None, ("trial_metrics", "max"): None}
#: names of the values of integer outputs shown as text, by (type, port)
VALUE_LABELS = {("trial_sequencer", "phase"): ("prepare", "reach", "grasp", "return")}
#: at most this many panels in the one-panel-per-block layout
MAX_GENERIC_PANELS = 24


@dataclass
class Panel:
    """One view of the layout: signals plotted together in one kind of plot."""

    title: str
    kind: str                                   # lines, points, events, text or trials
    signals: list                               # "block.port"
    group: str = "signals"                      # the tab it is shown in
    threshold: float | None = None              # a horizontal line
    window: float | None = None                 # seconds shown behind the cursor (None: all)
    markers: list = field(default_factory=list)     # event signals drawn on this plot
    trial_seconds: float | None = None          # trials: the trial length, s


@dataclass
class Layout:
    """Every panel, and what logging needs to know about the signals they show."""

    panels: list
    series: dict = field(default_factory=dict)    # "block.port" -> names of its elements
    labels: dict = field(default_factory=dict)    # "block.port" -> names of its integer values

    def signals(self) -> list[str]:
        """Every signal some panel shows, each once, in panel order."""
        out = []
        for panel in self.panels:
            for name in panel.signals + panel.markers:
                if name not in out:
                    out.append(name)
        return out


def layout_for(facts: GraphFacts) -> Layout:
    """The graph's declared views if it has any, else the default layout for its blocks;
    panels left with no signal the session has are dropped."""
    panels = declared_panels(facts) if facts.views else default_panels(facts)
    kept = []
    for panel in panels:
        panel.signals = [s for s in panel.signals if s in facts.signals]
        panel.markers = [s for s in panel.markers if s in facts.signals]
        if panel.signals:
            kept.append(panel)
    layout = Layout(kept)
    for name in layout.signals():
        signal = facts.signals[name]
        kind = facts.blocks.get(signal.block, {}).get("type", "")
        names = SERIES_NAMES.get((kind, signal.port))
        if names and len(names) == signal.width:
            layout.series[name] = list(names)
        labels = VALUE_LABELS.get((kind, signal.port))
        if labels:
            layout.labels[name] = list(labels)
    return layout


def declared_panels(facts: GraphFacts) -> list[Panel]:
    """One panel per entry of the graph's `views:`."""
    trial = _trial_seconds(facts)
    out = []
    for view in facts.views:
        signals = [_signal_name(facts, s.block, s.port) for s in view.signals]
        out.append(Panel(view.name, view.plot, [s for s in signals if s], group="views",
                         threshold=view.threshold, window=view.window,
                         trial_seconds=trial if view.plot == "trials" else None))
    return out


def default_panels(facts: GraphFacts) -> list[Panel]:
    """The paper's layout for the blocks the graph has (one panel per block if none)."""
    panels = _emg_panels(facts) + _stimulation_panels(facts) + _trial_panels(facts)
    return panels or _generic_panels(facts)


def _emg_panels(facts: GraphFacts) -> list[Panel]:
    raw = _outputs(facts, "emg_source", "out") or _outputs(facts, "emg_synthetic", "out")
    filtered = _outputs(facts, "comb_filter", "out") + _outputs(facts, "blanking_window", "out")
    envelope = _outputs(facts, "emg_envelope", "out")
    alpha = _outputs(facts, "emg_normalize", "out")
    thresholds = facts.of_type("intent_threshold")
    level = facts.param(thresholds[0], "level") if thresholds else None
    onsets = _outputs(facts, "intent_threshold", "grasp_onset") + _outputs(facts, "intent_threshold", "release_onset")
    panels = [Panel("EMG raw", "lines", raw, "EMG", window=5.0),
              Panel("EMG filtered", "lines", filtered, "EMG", window=5.0),
              Panel("EMG envelope", "lines", envelope, "EMG"),
              Panel("α and the intent threshold", "lines", alpha, "EMG", threshold=level, markers=onsets)]
    return [p for p in panels if p.signals]


def _stimulation_panels(facts: GraphFacts) -> list[Panel]:
    current = _outputs(facts, "stim_intensity_law", "current")
    alpha = _outputs(facts, "emg_normalize", "out")
    onsets = _outputs(facts, "intent_threshold", "grasp_onset")
    if not current:
        return []
    return [Panel("stimulation per channel [mA]", "lines", current, "stimulation", markers=onsets),
            Panel("α (stimulation)", "lines", alpha, "stimulation", markers=onsets)]


def _trial_panels(facts: GraphFacts) -> list[Panel]:
    sequencers = facts.of_type("trial_sequencer")
    if not sequencers:
        return []
    seq = sequencers[0]
    trial = _trial_seconds(facts)
    panels = []
    for label, desired, actual in tracked_joints(facts):
        panels.append(Panel(f"{label}: angle vs desired [rad]", "lines", [actual, desired], "trials"))
        panels.append(Panel(f"{label}: angle vs desired, per trial", "trials", [actual, desired],
                            "per trial", trial_seconds=trial))
    metrics = facts.of_type("trial_metrics")
    for block in metrics:
        panels.append(Panel("RMS error per trial [°]", "points", [f"{block}.rms"], "trials",
                            threshold=facts.param(block, "threshold")))
    panels.append(Panel("trial boundaries and grasp", "events",
                        [f"{seq}.reset"] + _outputs(facts, "intent_threshold", "grasp_onset"), "trials"))
    panels.append(Panel("trial and phase", "text", [f"{seq}.trial", f"{seq}.phase"], "trials"))
    return panels


def tracked_joints(facts: GraphFacts) -> list[tuple[str, str, str]]:
    """(label, desired, actual) for each tracking error `desired − actual` in the graph: a
    sum whose first input is a trial sequencer's desired angle and whose second is a joint's
    angle."""
    out = []
    for block in facts.of_type("sum"):
        desired, actual = facts.driver(block, "in1"), facts.driver(block, "in2")
        if desired is None or actual is None:
            continue
        if _type_of(facts, desired) == "trial_sequencer" and _type_of(facts, actual) == "joint":
            out.append((desired.rsplit(".", 1)[1], desired, actual))
    return out


def _generic_panels(facts: GraphFacts) -> list[Panel]:
    """One panel per block: its numeric outputs as lines, its boolean ones as events."""
    panels = []
    for block in facts.blocks:
        outputs = [s for s in facts.signals.values() if s.block == block]
        numbers = [s.name for s in outputs if s.dtype != "bool"]
        flags = [s.name for s in outputs if s.dtype == "bool"]
        if numbers:
            panels.append(Panel(block, "lines", numbers))
        if flags:
            panels.append(Panel(f"{block} (events)", "events", flags))
    return panels[:MAX_GENERIC_PANELS]


def _outputs(facts: GraphFacts, type_name: str, port: str) -> list[str]:
    return [f"{block}.{port}" for block in facts.of_type(type_name) if f"{block}.{port}" in facts.signals]


def _type_of(facts: GraphFacts, signal: str) -> str:
    return facts.blocks.get(signal.rsplit(".", 1)[0], {}).get("type", "")


def _trial_seconds(facts: GraphFacts) -> float | None:
    sequencers = facts.of_type("trial_sequencer")
    return float(facts.param(sequencers[0], "trial_length")) if sequencers else None


def _signal_name(facts: GraphFacts, block: str, port: str | None) -> str | None:
    """"block.port", or a block's only output when the view names the block alone."""
    if port is not None:
        return f"{block}.{port}"
    outputs = [s.name for s in facts.signals.values() if s.block == block]
    return outputs[0] if len(outputs) == 1 else None
