"""Trials live: graphs/scan_trial_live.yaml run once per trial, paced by the wall clock, the
candidate's current sent to a Rehastim2 (the `rehastim2` sink, within the profile's envelope)
and the posture measured by a data glove (or, on simulated hardware, the simulated hand).

    trials = LiveTrials("graphs/subjects/subject1.yaml", "grasp", set_args=["stimulator.port=/dev/ttyUSB0"])
    report = scan("graphs/subjects/subject1.yaml", "grasp", trials=trials)

Per trial, what the search asks is what reaches the subject, or the trial does not count:

- the stimulator's envelope is the profile's `stimulation.envelope` with its max_current lowered
  to the scan's; a scan whose currents the stimulator would clamp (scan.max_current above the
  channel's envelope) is refused before anything is opened, since its trials would score a
  current that was never delivered;
- the stimulator arms at once when its gate opens (arming "auto": the operator consented to the
  scan, and to each trial through `before_trial` when given);
- a glove that stops answering (its LSL stream lost, or not found for a trial) ends the run,
  which stops stimulation, and is a MeasurementLost; so is a trial whose stimulation stopped
  before its measurement was taken (a stop condition of the sink: electrode error, emergency
  switch, a silent device, …) or never armed. The scan keeps its trials and can resume.

The pads: the graph's electrode_array computes which pads the channel reaches, but no block
drives a relay matrix on the hardware side. Whoever connects the pads (the operator, asked by
`before_trial`; or a relay box of its own) must connect those of the trial.
"""
from __future__ import annotations

import dataclasses
import math

from ..errors import Loc, UserError, one_of
from ..block import RunContext
from ..runtime import Listener
from ..runtime.pacing import LiveOptions
from ..signals import SignalWatch
from .envelope import read_envelope
from .trial_graph import TrialBlocks, TrialGraph, read_trial_graph
from .trials import REST, Candidate, Measurement, MeasurementLost

LIVE_TRIAL_GRAPH = "graphs/scan_trial_live.yaml"
#: the glove inputs of the live trial graph (its `glove_input`), by the name `--glove` gives
GLOVES = {"lsl": "subsystems/glove_lsl.yaml", "simulated": "subsystems/glove_simulated.yaml"}
GLOVE_STREAM = "glove.sensors"            # the glove's own input (glove_lsl.yaml's lsl_in)
STIMULATOR = "stimulator"
CHANNEL_OF = {"grasp": 0, "release": 1}   # the array's place in the stimulator's channels (the mux)


class LiveTrials(TrialGraph):
    """The scan's world live (see the module docstring): one live run of the trial graph per
    trial. glove: "lsl" (the profile's glove) or "simulated" (the subject's simulated hand,
    moved by the pad currents: for rehearsals on an emulator); set_args: --set assignments
    (stimulator.port=PORT); before_trial(candidate): called before each trial is run (the
    operator connects its pads and consents; it may raise to stop the scan); warn(text): hears
    of overruns."""

    kind = "live"

    def __init__(self, profile, posture: str, *, graph=LIVE_TRIAL_GRAPH, glove: str = "lsl", seed: int = 0,
                 set_args=(), before_trial=None, warn=None):
        if glove not in GLOVES:
            raise UserError(f"unknown glove {glove!r}", loc=Loc("--glove"), allowed=one_of(GLOVES))
        flat = read_trial_graph(profile, posture, graph, [f"glove_input={GLOVES[glove]}", *set_args])
        spec = flat.blocks[STIMULATOR].params["envelope"].value
        channel = flat.blocks[STIMULATOR].params["channels"].value[CHANNEL_OF[posture]]
        labels = flat.blocks[STIMULATOR].params["labels"].value
        envelope = stimulator_envelope(spec, channel, read_envelope(profile).max_current)
        flat = flat.with_params(STIMULATOR, "the scan's envelope (scan.max_current)", envelope=envelope)
        blocks = TrialBlocks(array=f"{posture}_array", amplitude=f"{posture}_amplitude",
                             measured="measured.out", hand="glove.hand")
        super().__init__(flat, posture, blocks, seed)
        self.glove, self.before_trial, self.warn = glove, before_trial, warn
        label = f" ({labels[CHANNEL_OF[posture]]})" if isinstance(labels, list) else ""
        self.channel = f"channel {channel}{label}"      # the stimulator's channel of the array scanned
        self.options = dataclasses.replace(LiveOptions.from_graph(self.model.flat.live, 1.0), arming="auto")
        self.run_context = None

    def stimulate(self, candidate: Candidate) -> Measurement:
        self._ask(candidate)
        return super().stimulate(candidate)

    def measure_rest(self) -> Measurement:
        self._ask(REST)
        return super().measure_rest()

    def _ask(self, candidate: Candidate) -> None:
        if self.before_trial is not None:
            self.before_trial(candidate)

    def _run_graph(self, changes) -> dict:
        self.run_context = RunContext()
        stimulator = StimulatorEvents()
        try:
            with SignalWatch(self.run_context.estop):     # Ctrl-C stops stimulation at once
                result = self.session.run(self.samples, listeners=[stimulator], changes=changes,
                                          live=self.options, warn=self.warn, run=self.run_context)
        except UserError as exc:
            lost = [d for d in exc.diagnostics if d.block == GLOVE_STREAM]
            if lost:
                raise MeasurementLost(f"the glove: {lost[0].message}") from None
            raise
        finally:
            self.run_context = None
        why = stimulator.cut_short(self.stimulation)
        if why:
            raise MeasurementLost(why)
        return result.signals

    def safe(self) -> None:
        """Stimulation off now: a trial still running has its emergency stop tripped (between
        trials nothing is open: each run's end stopped its stimulator and closed the port)."""
        run = self.run_context
        if run is not None:
            run.estop.trip("the scan stopped")


class StimulatorEvents(Listener):
    """What the stimulator said during one trial: whether it armed, and when and why it stopped."""

    def __init__(self):
        self.armed = False
        self.stops = []            # (sample, reason)

    def event(self, event: dict) -> None:
        if event.get("block") != STIMULATOR:
            return
        if event["kind"] == "armed":
            self.armed = True
        elif event["kind"] == "stimulation_stopped":
            self.stops.append((event.get("sample", 0), event.get("reason", "")))

    def cut_short(self, stimulation_end: int) -> str:
        """Why the trial's stimulation was not what the trial measured ('' if it was)."""
        if not self.armed:
            return "the stimulator never armed during the trial"
        early = [(sample, reason) for sample, reason in self.stops if sample < stimulation_end]
        if early:
            sample, reason = early[0]
            return f"the stimulator stopped before the posture was measured (sample {sample}): {reason}"
        return ""


def stimulator_envelope(spec, channel: int, scan_max_current: float) -> dict:
    """The stimulator's envelope for a scan: the profile's, its max_current (and every channel's
    own) lowered to the scan's; UserError if the scanned channel's is below the scan's, whose
    currents the stimulator would then clamp."""
    if not isinstance(spec, dict):
        return spec                   # no envelope: the sink itself refuses to run live
    per_channel = spec.get("channels") or {}
    own = per_channel.get(channel) if isinstance(per_channel, dict) else None
    declared = (own or {}).get("max_current", spec.get("max_current", math.inf))
    if isinstance(declared, (int, float)) and declared < scan_max_current:
        raise UserError(f"scan.max_current = {scan_max_current:g} mA is above the stimulator's envelope on channel "
                        f"{channel} ({declared:g} mA): the stimulator would clamp the scan's highest currents, "
                        "and the scan would score currents it never delivered",
                        loc=Loc("scan.max_current"),
                        allowed=f"scan.max_current ≤ {declared:g} mA (or the envelope's max_current raised)")
    lowered = dict(spec)
    lowered["max_current"] = min(spec.get("max_current", scan_max_current), scan_max_current)
    if isinstance(per_channel, dict) and per_channel:
        lowered["channels"] = {c: _lowered(limits, scan_max_current) for c, limits in per_channel.items()}
    return lowered


def _lowered(limits, max_current: float):
    if not isinstance(limits, dict) or "max_current" not in limits:
        return limits
    return {**limits, "max_current": min(limits["max_current"], max_current)}
