"""The matrix scan (paper section 3.1, Figure 9, eq. 15): the pads of an electrode array and the
amplitude that give a desired finger posture, found in few stimulation trials.

The paper picked the pad set (n = 2…12) and amplitude (2–15 mA) minimising the posture error
RMS of eq. 15 by trial and error, until the posture was within ±3°. Here a search proposes each
trial, the world (the simulated hand, or a stimulator and a data glove) carries it out, and
the scan stops at the tolerance. The modules, in the order a scan uses them:

- `envelope`: the profile's `scan:` settings (safety envelope, set sizes, tolerance, excluded
  pads), checked with file:line before anything is stimulated;
- `space`: the candidates (pad sets × amplitudes) and the check each passes before it is stimulated;
- `trials`: the interface between the scan and the world — `Trials`, `Candidate`, `Measurement`
  (and what a live implementation must provide);
- `trial_graph`: `Trials` as one run of a trial graph per trial (what the two below share);
- `simulated`: `Trials` on the hand model, through graphs/scan_trial.yaml;
- `live`: `Trials` live, through graphs/scan_trial_live.yaml: a Rehastim2 and a data glove;
- `search`: `MatrixScan`, the model-based search; `baselines`: random search and a greedy
  one-pad-at-a-time search, to compare it with;
- `session`: `run_search`, one search against one world to the tolerance, resumable;
- `state`: the state file a scan resumes from;
- `subject`: `scan`, a subject profile scanned and its result written (what the CLI runs).
"""
from .baselines import GreedySearch, RandomSearch
from .envelope import Envelope, read_envelope
from .live import LiveTrials
from .search import MatrixScan
from .session import Outcome, run_search
from .simulated import SimulatedTrials
from .space import SearchSpace
from .subject import ScanReport, describe_trial, scan
from .trials import REST, Candidate, Measurement, MeasurementLost, Trial, Trials

__all__ = ["REST", "Candidate", "Envelope", "GreedySearch", "LiveTrials", "MatrixScan", "Measurement", "MeasurementLost",
           "Outcome", "RandomSearch", "ScanReport", "SearchSpace", "SimulatedTrials", "Trial", "Trials",
           "describe_trial", "read_envelope", "run_search", "scan"]
