"""The matrix scan on the simulated subjects: within ±3° in at most 40 trials, close to the best
solution of the model (every candidate of a 16-pad array; a long global search on a 32-pad one),
deterministic for a seed, resumable after an interruption, and refusing bad input before any
stimulation."""
import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.errors import UserError
from pipeline.scan import (Candidate, MatrixScan, MeasurementLost, SearchSpace, SimulatedTrials, Trials,
                           read_envelope, run_search, scan)
from pipeline.scan.subject import state_path_of

from .model_best import HandModel, exhaustive, global_search

ROOT = Path(__file__).resolve().parents[2]
SUBJECTS = {i: ROOT / "graphs" / "subjects" / f"subject{i}.yaml" for i in (1, 2, 3)}
TRIAL_GRAPH = ROOT / "graphs" / "scan_trial.yaml"
WIDE = ["hand.grasp_array.rows=ABCDEFGH", "hand.model.flexor_rows=ABCDEFGH"]   # a 32-pad flexor array


class Counting(Trials):
    """A world that counts what it is asked to do (and can lose its glove, or be interrupted)."""

    def __init__(self, inner, fail_at=None, failure=MeasurementLost("the glove stopped answering")):
        self.inner, self.fail_at, self.failure = inner, fail_at, failure
        self.labels, self.positions = inner.labels, inner.positions
        self.calls, self.safe_calls = 0, 0

    def stimulate(self, candidate):
        return self._count(lambda: self.inner.stimulate(candidate))

    def measure_rest(self):
        return self._count(self.inner.measure_rest)

    def _count(self, run):
        self.calls += 1
        if self.calls == self.fail_at:
            raise self.failure
        return run()

    def safe(self):
        self.safe_calls += 1

    def snapshot(self):
        return self.inner.snapshot()

    def restore(self, snapshot):
        self.inner.restore(snapshot)


def run_scan(subject, posture, seed=0, set_args=(), max_trials=60):
    trials = SimulatedTrials(SUBJECTS[subject], posture, graph=TRIAL_GRAPH, seed=seed, set_args=set_args)
    envelope = read_envelope(SUBJECTS[subject])
    space = SearchSpace.of(trials.labels, trials.positions, envelope)
    outcome = run_search(MatrixScan(space, seed), trials, space, tolerance=envelope.tolerance, max_trials=max_trials)
    return outcome, trials, space


@pytest.mark.parametrize("posture", ["grasp", "release"])
@pytest.mark.parametrize("subject", [1, 2, 3])
def test_within_3_degrees_in_few_trials_and_close_to_the_models_best(subject, posture):
    outcome, trials, space = run_scan(subject, posture)
    best = outcome.best
    assert outcome.within and best.measurement.rms <= 3.0
    assert outcome.count <= 40
    # the model's best, from every one of the ~900,000 candidates (no noise, a rested hand)
    model = HandModel(trials)
    optimum, pads, current, every = exhaustive(model, space)
    chosen = model.rms(space.indices(best.candidate), best.candidate.current)
    rank = int((every < chosen).sum())
    print(f"\nsubject{subject} {posture}: {outcome.count} trials -> {best.candidate.describe()}, measured "
          f"{best.measurement.rms:.2f}°, on the rested noise-free hand {chosen:.2f}°; the model's best "
          f"{' '.join(space.labels[p] for p in pads)} at {current:g} mA, {optimum:.2f}°; the scan's choice "
          f"is better than all but {rank} of {every.size} candidates")
    assert optimum < 0.01                       # the paper's target, by the preset's construction
    assert chosen <= 4.0 and rank < 0.005 * every.size      # among the best 0.5 %


def test_a_32_pad_array_against_a_long_global_search():
    outcome, trials, space = run_scan(1, "grasp", set_args=WIDE)
    assert len(space.labels) == 32 and space.set_count() > 4e8
    assert outcome.within and outcome.count <= 60
    model = HandModel(trials)
    optimum, pads, current = global_search(model, space)
    chosen = model.rms(space.indices(outcome.best.candidate), outcome.best.candidate.current)
    print(f"\n32 pads: {outcome.count} trials -> {outcome.best.candidate.describe()}, {chosen:.2f}° on the "
          f"noise-free hand; the global search's best {' '.join(space.labels[p] for p in pads)} at "
          f"{current:g} mA, {optimum:.2f}°")
    assert optimum < 1.0 and chosen <= 4.0


def test_deterministic_for_a_seed():
    first, _, _ = run_scan(2, "release", seed=3)
    again, _, _ = run_scan(2, "release", seed=3)
    other, _, _ = run_scan(2, "release", seed=4)

    def as_bytes(outcome):
        return [(t.candidate, t.measurement.angles.tobytes()) for t in outcome.trials]
    assert as_bytes(first) == as_bytes(again)
    assert as_bytes(first) != as_bytes(other)


def copy_profile(folder, subject=1, edit=None):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"subject{subject}.yaml"
    text = SUBJECTS[subject].read_text()
    path.write_text(edit(text) if edit else text)
    return path


def test_resumes_after_the_glove_stops_answering(tmp_path):
    profile = copy_profile(tmp_path)
    reference = scan(copy_profile(tmp_path / "reference"), "grasp", graph=TRIAL_GRAPH, write=False)
    world = Counting(SimulatedTrials(profile, "grasp", graph=TRIAL_GRAPH), fail_at=6)
    with pytest.raises(UserError) as err:
        scan(profile, "grasp", graph=TRIAL_GRAPH, trials=world)
    state = state_path_of(profile, "grasp")
    text = err.value.render()
    assert "the glove stopped answering" in text and "stimulation is off" in text and str(state) in text
    assert world.safe_calls == 1
    kept = json.loads(state.read_text())
    assert len(kept["trials"]) == 5 and profile.read_text() == SUBJECTS[1].read_text()
    resumed = scan(profile, "grasp", graph=TRIAL_GRAPH)
    assert resumed.outcome.resumed == 5 and not state.exists()
    assert [t.candidate for t in resumed.outcome.trials] == [t.candidate for t in reference.outcome.trials]
    assert resumed.outcome.best.measurement.rms == reference.outcome.best.measurement.rms
    assert "scan_grasp_pads: [" + ", ".join(reference.outcome.best.candidate.pads) + "]" in profile.read_text()


def test_an_interrupted_scan_keeps_its_trials_and_switches_stimulation_off(tmp_path):
    profile = copy_profile(tmp_path)
    world = Counting(SimulatedTrials(profile, "grasp", graph=TRIAL_GRAPH), fail_at=3, failure=KeyboardInterrupt())
    with pytest.raises(KeyboardInterrupt):
        scan(profile, "grasp", graph=TRIAL_GRAPH, trials=world)
    assert world.safe_calls == 1 and len(json.loads(state_path_of(profile, "grasp").read_text())["trials"]) == 2


def test_the_cli_writes_the_profile_in_place_keeping_its_comments(tmp_path, capsys):
    profile = copy_profile(tmp_path, 3)
    assert main(["scan", "--subject", str(profile), "--posture", "release", "--trial-graph", str(TRIAL_GRAPH)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("trial 1: at rest (no stimulation) -> ")
    assert "within ±3°" in out and f"written to {profile}" in out
    before, after = SUBJECTS[3].read_text().splitlines(), profile.read_text().splitlines()
    changed = [(a, b) for a, b in zip(before, after) if a != b]
    assert len(before) == len(after) and [b.split(":")[0] for _, b in changed] == \
        ["scan_release_pads", "scan_release_current"][:len(changed)]
    dry = copy_profile(tmp_path / "dry", 3)
    assert main(["scan", "--subject", str(dry), "--posture", "grasp", "--trial-graph", str(TRIAL_GRAPH), "--dry-run"]) == 0
    assert dry.read_text() == SUBJECTS[3].read_text() and "not written (dry run)" in capsys.readouterr().out


def edit_envelope(old, new):
    return lambda text: text.replace(old, new)


@pytest.mark.parametrize("old, new, message, allowed", [
    ("  currents: [2, 15]  ", "  currents: [1, 20]  ", "scan.currents [1, 20] mA is outside the safety envelope",
     "[lowest, highest] mA within [2, 15]"),
    ("  max_current: 15  ", "  max_current: 25  ", "scan.max_current = 25 is outside the safety envelope",
     "a current in [2, 15] mA"),
    ("  pads: [2, 12]  ", "  pads: [1, 14]  ", "scan.pads [1, 14] is outside the paper's n = 2-12", "within [2, 12]"),
    ("  exclude: []  ", "  exclude: [C4, Z9]", "scan.exclude: pad 'Z9' is not on the array", "pads of the array: A1"),
])
def test_bad_envelopes_are_refused_at_the_profiles_line_before_any_stimulation(tmp_path, old, new, message, allowed):
    profile = copy_profile(tmp_path, 1, edit_envelope(old, new))
    line = next(i + 1 for i, text in enumerate(profile.read_text().splitlines()) if text.startswith(new.rstrip()))
    world = Counting(SimulatedTrials(SUBJECTS[1], "grasp", graph=TRIAL_GRAPH))
    with pytest.raises(UserError) as err:
        scan(profile, "grasp", graph=TRIAL_GRAPH, trials=world)
    text = err.value.render()
    assert message in text and allowed in text and f"{profile}:{line}:" in text, text
    assert world.calls == 0


def test_a_candidate_outside_the_envelope_or_the_array_is_never_stimulated():
    trials = SimulatedTrials(SUBJECTS[1], "grasp", graph=TRIAL_GRAPH)
    space = SearchSpace.of(trials.labels, trials.positions, read_envelope(SUBJECTS[1]))
    for candidate, message in ((Candidate(("A1", "A2"), 20.0), "20 mA is outside the safety envelope"),
                               (Candidate(("A1", "E9"), 5.0), "pad 'E9' is not on the array"),
                               (Candidate(("A1",), 5.0), "a set of 1 pads is outside the scan's sizes")):
        world = Counting(trials)

        class Proposes:
            """A search that proposes one candidate, always."""

            def propose(self, history, candidate=candidate):
                return candidate
        with pytest.raises(UserError) as err:
            run_search(Proposes(), world, space, tolerance=3.0, max_trials=5)
        assert message in err.value.render() and "nothing was stimulated" in err.value.render()
        assert world.calls == 0 and world.safe_calls == 1


def test_colliding_labels_in_the_trial_graph_are_refused_before_any_stimulation():
    with pytest.raises(UserError) as err:
        SimulatedTrials(SUBJECTS[1], "grasp", graph=TRIAL_GRAPH, set_args=["hand.grasp_array.rows=[A, B, A]"])
    text = err.value.render()
    assert "the pad labels collide: 'A1' is row 1 (A) column 1 and row 3 (A) column 1" in text
    assert "block: hand.grasp_array" in text


def test_a_state_file_of_another_scan_is_refused(tmp_path):
    profile = copy_profile(tmp_path)
    state = state_path_of(profile, "grasp")
    world = Counting(SimulatedTrials(profile, "grasp", graph=TRIAL_GRAPH), fail_at=3)
    with pytest.raises(UserError):
        scan(profile, "grasp", graph=TRIAL_GRAPH, trials=world)
    with pytest.raises(UserError) as err:
        scan(profile, "grasp", graph=TRIAL_GRAPH, seed=5, trials=Counting(world.inner))
    assert f"{state} is the state of another scan (seed: 0 there, 5 now)" in err.value.render()
    assert scan(profile, "grasp", graph=TRIAL_GRAPH, seed=5, restart=True).outcome.resumed == 0


def test_the_same_pads_in_another_order_are_the_same_candidate():
    trials = SimulatedTrials(SUBJECTS[1], "grasp", graph=TRIAL_GRAPH)
    space = SearchSpace.of(trials.labels, trials.positions, read_envelope(SUBJECTS[1]))
    assert space.candidate([5, 0, 3], 10.0) == Candidate(("A1", "A4", "B2"), 10.0)
    assert np.allclose(space.pad_currents(space.candidate([5, 0, 3], 9.0))[[0, 3, 5]], 3.0)
