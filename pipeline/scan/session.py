"""Running a search against the world until the posture is within the tolerance.

    outcome = run_search(search, trials, space, tolerance=3.0, max_trials=60)

Each trial: the search proposes a candidate, the space checks it against the envelope (nothing
outside it is ever stimulated), the world stimulates it and measures the posture, and the trial
joins the history (and the state file, when one is given). The scan stops at the first trial
whose posture error (eq. 15) is within the tolerance, as the paper did, or after max_trials, or
when the search has nothing left to try. However it stops — done, an error, a lost glove,
Ctrl-C — the world's safe() switches stimulation off.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from .space import SearchSpace
from .state import load_state, save_state
from .trials import Trial, Trials


@dataclass
class Outcome:
    """How a scan ended: its trials, the best one, whether it is within the tolerance."""

    trials: list
    tolerance: float
    reason: str                   # "within", "max_trials" or "exhausted"
    resumed: int = 0              # trials read from the state file
    seconds: list = field(default_factory=list)     # wall time of each trial run now

    @property
    def best(self) -> Trial | None:
        stimulated = [t for t in self.trials if not t.candidate.is_rest]
        return min(stimulated, key=lambda t: t.measurement.rms) if stimulated else None

    @property
    def within(self) -> bool:
        return self.reason == "within"

    @property
    def count(self) -> int:
        return len(self.trials)


def run_search(search, trials: Trials, space: SearchSpace, *, tolerance: float, max_trials: int,
               state: Path | None = None, scan: dict | None = None, on_trial=None,
               stop_at_tolerance: bool = True) -> Outcome:
    """Run `search` (anything with propose(history) -> Candidate | None) against `trials`.

    state: a state file to resume from (if it exists) and to write after every trial; scan: the
    description it must match (pipeline.scan.state.describe_scan). on_trial(trial) is called
    after each trial run now. stop_at_tolerance=False runs all max_trials (for comparisons)."""
    history, resumed = [], 0
    if state is not None and Path(state).exists():
        history, world = load_state(state, scan)
        trials.restore(world)
        resumed = len(history)
        for trial in history:                  # a state file from another array stops here
            space.check(trial.candidate)
    outcome = Outcome(history, tolerance, "max_trials", resumed)
    try:
        while True:
            done = _reason_to_stop(history, tolerance, max_trials, stop_at_tolerance)
            if done:
                outcome.reason = done
                break
            start = time.perf_counter()
            candidate = search.propose(history)
            if candidate is None:
                outcome.reason = "exhausted"
                break
            space.check(candidate)
            trial = Trial(len(history) + 1, candidate, trials.trial(candidate))
            history.append(trial)
            outcome.seconds.append(time.perf_counter() - start)
            if state is not None:
                save_state(state, scan, history, trials.snapshot())
            if on_trial is not None:
                on_trial(trial)
    finally:
        trials.safe()
    return outcome


def _reason_to_stop(history, tolerance, max_trials, stop_at_tolerance) -> str | None:
    if stop_at_tolerance and history and not history[-1].candidate.is_rest \
            and history[-1].measurement.rms <= tolerance:
        return "within"
    if len(history) >= max_trials:
        return "max_trials"
    return None
