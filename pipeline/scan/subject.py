"""The matrix scan of a subject profile, as `rehabflow scan` runs it: the envelope from the
profile, the simulated hand (or any other `Trials`), the matrix scan, the state file, and the
chosen pads and amplitude written into the profile in place (`scan_<posture>_pads`,
`scan_<posture>_current`), keeping its comments.

    from pipeline.scan import scan
    report = scan("graphs/subjects/subject1.yaml", "grasp", seed=0)
    print(report.render())
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..calibration import read_keys, write_keys
from ..errors import Loc, UserError
from .envelope import read_envelope
from .search import MatrixScan
from .session import Outcome, run_search
from .simulated import DEFAULT_TRIAL_GRAPH, SimulatedTrials
from .space import SearchSpace
from .state import describe_scan, load_state
from .trials import MeasurementLost, Trial, Trials

MAX_TRIALS = 60


def check_profile(profile) -> Path:
    """The subject profile's path, or a UserError if there is no such file."""
    profile = Path(profile)
    if not profile.is_file():
        raise UserError(f"subject profile not found: {profile}", loc=Loc("--subject"),
                        allowed="a subject profile (YAML), e.g. graphs/subjects/subject1.yaml")
    return profile


def state_path_of(profile: Path, posture: str, kind: str = "simulated") -> Path:
    """Where a scan keeps its state by default: beside the profile (a live scan's apart)."""
    live = "live-" if kind == "live" else ""
    return profile.with_name(f"{profile.stem}.{posture}.{live}scan-state.json")


def result_keys(posture: str) -> tuple:
    return (f"scan_{posture}_pads", f"scan_{posture}_current")


@dataclass
class ScanReport:
    """A finished (or stopped) scan of a subject: its outcome and what was written."""

    profile: Path
    posture: str
    outcome: Outcome
    state: Path
    previous: dict = field(default_factory=dict)
    written: bool = False

    def render(self) -> str:
        outcome, best = self.outcome, self.outcome.best
        rest = sum(t.candidate.is_rest for t in outcome.trials)
        lines = []
        if outcome.resumed:
            lines.append(f"(resumed after {outcome.resumed} trials from {self.state})")
        counted = f"{outcome.count} trials ({rest} at rest, {outcome.count - rest} stimulating)"
        if best is None:
            lines.append(f"{self.posture}: no stimulation trial yet after {counted}")
        elif outcome.within:
            lines.append(f"{self.posture}: {best.candidate.describe()}, posture error {best.measurement.rms:.2f}° "
                         f"(within ±{outcome.tolerance:g}°) after {counted}")
        else:
            why = "the search had nothing left to try" if outcome.reason == "exhausted" else "the trial limit"
            lines.append(f"{self.posture}: not within ±{outcome.tolerance:g}° after {counted} ({why}); "
                         f"best {best.candidate.describe()}, {best.measurement.rms:.2f}°")
            lines.append(f"the state is kept in {self.state}: run again with a larger --max-trials to "
                         "continue, or --restart")
        for key, value in self.previous.items():
            lines.append(f"  {key}: {self._value(key)} (was {value})" if value is not None
                         else f"  {key}: {self._value(key)} (new key)")
        if outcome.within:
            lines.append(f"written to {self.profile}" if self.written else "not written (dry run)")
        elif best is not None:
            lines.append(f"{self.profile} is unchanged")
        return "\n".join(lines)

    def _value(self, key: str) -> str:
        best = self.outcome.best.candidate
        return f"[{', '.join(best.pads)}]" if key.endswith("_pads") else f"{best.current:g}"


def describe_trial(trial: Trial) -> str:
    """One line per trial: what was stimulated, the error (eq. 15), the MCP and PIP angles."""
    measured = trial.measurement
    mcp = " ".join(f"{a:.0f}" for a in measured.angles[0::2])
    pip = " ".join(f"{a:.0f}" for a in measured.angles[1::2])
    return (f"trial {trial.number}: {trial.candidate.describe()} -> {measured.rms:.2f}° "
            f"(MCP {mcp}, PIP {pip})")


def scan(profile, posture: str, *, seed: int = 0, max_trials: int = MAX_TRIALS, graph=DEFAULT_TRIAL_GRAPH,
         state=None, restart: bool = False, write: bool = True, trials: Trials | None = None,
         on_trial=None, set_args=()) -> ScanReport:
    """Scan `posture` ("grasp" or "release") for the subject `profile`, and write the result.

    trials: the world to stimulate (default: the simulated hand of graphs/scan_trial.yaml with
    the profile, noise from `seed`; live: pipeline.scan.live.LiveTrials); state: the state file
    (default: beside the profile, a live scan's apart), resumed
    when it exists unless restart; write=False: a dry run. The result is written only when it is
    within the profile's tolerance; the state file goes once it is."""
    profile = check_profile(profile)
    if max_trials < 1:
        raise UserError(f"--max-trials must be at least 1, got {max_trials}", loc=Loc("--max-trials"))
    envelope = read_envelope(profile)
    world = trials if trials is not None else SimulatedTrials(profile, posture, graph=graph, seed=seed,
                                                              set_args=set_args)
    space = SearchSpace.of(world.labels, world.positions, envelope)
    search = MatrixScan(space, seed)
    state = Path(state) if state is not None else state_path_of(profile, posture, world.kind)
    if restart and state.exists():
        state.unlink()
    description = describe_scan(profile, posture, seed, search.name, envelope.as_dict(), space.labels, world.kind)
    try:
        outcome = run_search(search, world, space, tolerance=envelope.tolerance, max_trials=max_trials,
                             state=state, scan=description, on_trial=on_trial)
    except MeasurementLost as exc:
        kept = len(load_state(state, description)[0]) if state.exists() else 0
        raise UserError(f"the posture could not be measured ({exc}): stimulation is off; the {kept} trials "
                        f"so far are kept in {state}", loc=Loc(str(state)),
                        hint="run the same command again to resume") from None
    report = ScanReport(profile, posture, outcome, state)
    if outcome.within:
        best = outcome.best.candidate
        pads_key, current_key = result_keys(posture)
        values = {pads_key: f"[{', '.join(best.pads)}]", current_key: f"{best.current:g}"}
        report.previous = read_keys(profile, values)
        if write:
            write_keys(profile, values)
            report.written = True
        state.unlink()
    return report
