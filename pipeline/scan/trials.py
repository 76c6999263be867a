"""What the scan needs from the world: one stimulation trial and the finger posture it gives.

`Trials` is the one interface between the search and the stimulator and glove (or the hand
model): the search proposes a `Candidate` (pads and amplitude), the world stimulates it and
returns a `Measurement` (the posture and its error, eq. 15). The search never knows whether a
simulated hand or a patient is at the other end.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Candidate:
    """Pads (labels, in the array's order) stimulated together at `current` mA; no pads and
    0 mA is the measurement of the hand at rest."""

    pads: tuple
    current: float

    @property
    def is_rest(self) -> bool:
        return not self.pads

    def describe(self) -> str:
        if self.is_rest:
            return "at rest (no stimulation)"
        return f"{' '.join(self.pads)} at {self.current:g} mA"


REST = Candidate((), 0.0)


@dataclass(frozen=True)
class Measurement:
    """The finger posture a trial produced: MCP/PIP angles of index, middle, ring and little
    finger (°, posture_rms's order), the error desired − measured per joint, and its RMS (eq. 15)."""

    angles: np.ndarray
    error: np.ndarray
    rms: float

    @property
    def desired(self) -> np.ndarray:
        return self.angles + self.error


@dataclass(frozen=True)
class Trial:
    """One trial of a scan: what was stimulated and what was measured (number from 1)."""

    number: int
    candidate: Candidate
    measurement: Measurement


class MeasurementLost(Exception):
    """The posture could not be measured (the glove stopped answering): the scan stops
    stimulating, keeps what it has, and can resume."""


class Trials(ABC):
    """The stimulator, its electrode array and the posture measurement, one trial at a time.

    The simulated implementation is `pipeline.scan.simulated.SimulatedTrials` (the hand model,
    through graphs/scan_trial.yaml); the live one is `pipeline.scan.live.LiveTrials` (the
    `rehastim2` sink and a data glove over LSL, through graphs/scan_trial_live.yaml). Each
    provides, with nothing else changing in the search:

    - `labels` and `positions`: the pads of the array being scanned, as its electrode_array
      block declares them (labels row by row; grid positions in pad pitches);
    - `stimulate(candidate)`: connect the channel to exactly the candidate's pads (the relay
      matrix; live, no block drives it: LiveTrials asks the operator), stimulate at the candidate's amplitude for the stimulation time with the sink's
      limits set to the scan's envelope (the sink refuses anything above max_current itself),
      average the glove's MCP/PIP angles over the measurement window, score them with
      posture_rms (eq. 15), then keep the channel off for the rest time before returning;
    - `measure_rest()`: the same measurement with the channel off;
    - `MeasurementLost` when the glove stops answering (a timeout): stimulation must already be
      off when it is raised;
    - `safe()`: stimulation off at once, whatever state the trial is in; called however the scan
      ends (its target reached, an error, Ctrl-C); it must not raise;
    - `snapshot()` and `restore()`: what the world must carry over an interruption besides the
      scan's log (the simulated hand's fatigue; live: nothing, the patient keeps his own).
    """

    labels: tuple
    positions: np.ndarray
    #: what carries the trials out ("simulated", "live"): a state file resumes only a scan of the
    #: same kind, so that trials on the simulated hand never stand for a patient's
    kind: str = "simulated"

    @abstractmethod
    def stimulate(self, candidate: Candidate) -> Measurement:
        """Stimulate the candidate's pads at its amplitude for one trial; the posture it gave."""

    @abstractmethod
    def measure_rest(self) -> Measurement:
        """The posture without stimulation."""

    def trial(self, candidate: Candidate) -> Measurement:
        return self.measure_rest() if candidate.is_rest else self.stimulate(candidate)

    def safe(self) -> None:
        """Stimulation off now (the simulation has nothing to switch off)."""

    def snapshot(self) -> dict:
        return {}

    def restore(self, snapshot: dict) -> None:
        """Continue from a snapshot() taken when the scan was interrupted."""
