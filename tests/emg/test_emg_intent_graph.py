"""graphs/emg_intent.yaml, the closed EMG → α → stimulation loop, scored against the synthetic
subject's ground truth for each of the paper's subjects: α follows the activation with FES on,
intent onsets come within 100 ms without chatter, the loop really feeds back what the law
commands, and it is frame-size invariant. Runtime NaNs never reach the stimulation commands."""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.validation import load_model
from pipeline.runtime import Session
from pipeline.testing import frame_invariance, run_graph

ROOT = Path(__file__).resolve().parents[2]
GRAPH = ROOT / "graphs" / "emg_intent.yaml"
SUBJECTS = {s: ROOT / "graphs" / "subjects" / f"subject{s}.yaml" for s in (1, 2, 3)}
FS = 2000.0
DWELL = 400                      # samples: the chain's 0.2 s minimum dwell

# the paper (section 5, section 6): k1, k2; grasp and release currents and pads of the matrix scan
PAPER = {1: (14, 43, 10, 13, "A1 A4 B2 B3 B4 C2", "E3 E4 F2 F3 F4 G1 G2 G3 H2"),
         2: (13, 43, 9, 13, "A2 A4 B2 B3 B4 C1 C3", "E3 F1 F2 F3 F4 G1 G2 G3 H2"),
         3: (17, 47, 12, 14, "A4 B2 B3 B4 C1 C2 C3", "E2 E3 F1 F2 F3 F4 G2 G3 H2")}


@pytest.mark.parametrize("subject", [1, 2, 3])
def test_profiles_carry_the_papers_numbers(subject):
    k1, k2, grasp, release, grasp_pads, release_pads = PAPER[subject]
    profile = yaml.safe_load(SUBJECTS[subject].read_text())
    assert (profile["k1"], profile["k2"]) == (k1, k2)
    assert profile["grasp"] == {"current": grasp, "pads": grasp_pads.split()}
    assert profile["release"] == {"current": release, "pads": release_pads.split()}
    # the law peaks near the matrix-scan currents: k1·(1 − 0.3) and k2·0.3 (within 0.5 mA)
    assert abs(k1 * 0.7 - grasp) <= 0.5 and abs(k2 * 0.3 - release) <= 0.5
    assert profile["emg_max"] > 3 * profile["emg_rest"] > 0
    law = load_model(GRAPH, profile=str(SUBJECTS[subject])).blocks["chain.law"].inst.p
    assert (law.k1, law.k2) == (k1, k2)


def profile_as_sets(path) -> list[str]:
    """--set NAME=VALUE for every numeric value of a profile (what --profile would give)."""
    data = yaml.safe_load(Path(path).read_text())
    numeric = lambda v: isinstance(v, (int, float)) or (isinstance(v, list) and all(isinstance(x, (int, float)) for x in v))
    return [f"{k}={json.dumps(v)}" for k, v in data.items() if numeric(v)]


@pytest.mark.parametrize("subject", [1, 2, 3])
def test_frame_invariant_for_each_subject(subject):
    sets = profile_as_sets(SUBJECTS[subject])
    # the same signals as --profile (checked on one run), then every frame length
    a = run_graph(GRAPH, 3000, set_args=sets)
    b = Session(load_model(GRAPH, profile=str(SUBJECTS[subject]))).run(3000).signals
    assert all(a[name].tobytes() == b[name].tobytes() for name in b)
    ok, why = frame_invariance(GRAPH, 12000, set_args=sets)     # 6 s: a grasp and a release
    assert ok, why


_runs = {}


def closed_loop(subject):
    if subject not in _runs:
        model = load_model(GRAPH, profile=str(SUBJECTS[subject]))
        _runs[subject] = Session(model).run(int(model.duration * FS)).signals
    return _runs[subject]


def crossings(x, level, up):
    above = x > level
    return np.flatnonzero((above[1:] & ~above[:-1]) if up else (~above[1:] & above[:-1])) + 1


@pytest.mark.parametrize("subject", [1, 2, 3])
def test_the_loop_feeds_back_what_the_law_commands(subject):
    s = closed_loop(subject)
    current = s["chain.law.current"]                    # 20 Hz, one row per pulse
    applied = s["chain.emg_in.hold.out"][::100]                # what the subject is stimulated with
    assert np.array_equal(applied[1:], current[:-1]) and np.all(applied[0] == 0)
    # FES is on: both arrays stimulate, in the paper's 2–15 mA range
    for channel in (0, 1):
        on = current[:, channel][current[:, channel] > 0]
        assert len(on) > 20 and on.min() >= 2.0 and on.max() <= 15.0
    # and the raw EMG is dominated by the artifacts: the pulse samples stand far out
    raw = s["chain.emg_in.daq.out"]
    pulses = raw[::100][current.max(axis=1)[np.r_[0, np.arange(len(current) - 1)]] > 5]
    assert np.median(np.abs(pulses)) > 10 * np.median(np.abs(raw))


@pytest.mark.parametrize("subject", [1, 2, 3])
def test_alpha_follows_the_ground_truth_activation_with_fes_on(subject):
    s = closed_loop(subject)
    r = np.corrcoef(s["chain.emg_in.subject.activation"], s["chain.normalize.out"])[0, 1]
    print(f"subject {subject}: r(α, activation) = {r:.4f}")
    assert r >= 0.9


@pytest.mark.parametrize("subject", [1, 2, 3])
def test_intent_onsets_within_100_ms_and_no_chatter(subject):
    s = closed_loop(subject)
    truth = s["chain.emg_in.subject.activation"]
    for event, up in (("grasp_onset", True), ("release_onset", False)):
        expected = crossings(truth, 0.3, up)
        detected = np.flatnonzero(s[f"chain.threshold.{event}"])
        assert len(detected) == len(expected) == 3, f"{event}: {detected / FS} vs {expected / FS} s"
        latency_ms = (detected - expected) / FS * 1000
        print(f"subject {subject} {event} latency ms: {latency_ms}")
        assert np.all(np.abs(latency_ms) <= 100.0)
    events = np.flatnonzero(s["chain.threshold.grasp_onset"] | s["chain.threshold.release_onset"])
    assert np.all(np.diff(events) >= DWELL)
    state = s["chain.threshold.state"].astype(int)
    assert np.count_nonzero(np.diff(state)) == 6                # 3 grasps, 3 releases, nothing else


def test_runtime_nan_samples_are_counted_and_never_reach_the_commands():
    rng = np.random.default_rng(8)
    n = 8000
    emg = 0.3 * rng.standard_normal(n) * np.where((np.arange(n) // 2000) % 2 == 1, 1.0, 0.05)
    emg[[150, 3100, 5000]] = np.nan                     # single lost samples, one on a law tick
    emg[6000:6300] = np.nan                             # a 150 ms dropout
    g = {"graph": "nan", "rate": FS,
         "blocks": {"emg": {"type": "from_workspace", "data": emg},
                    "comb": {"type": "comb_filter", "stim_rate": 20.0},
                    "env": {"type": "emg_envelope", "cutoff": 8.0},
                    "alpha": {"type": "emg_normalize", "rest": 0.01, "max": 0.25},
                    "intent": {"type": "intent_threshold"},
                    "law": {"type": "stim_intensity_law", "rate": 20, "k1": 14, "k2": 43}},
         "wires": ["emg -> comb -> env.in", "env.out -> alpha -> law.alpha", "alpha -> intent"]}
    s = run_graph(g, n)
    # the comb repeats a lost sample N_s = 100 samples later: those are the invalid envelope samples
    bad = np.isnan(emg) | np.isnan(np.r_[np.zeros(100), emg[:-100]])
    assert np.array_equal(s["env.nan_count"], np.cumsum(bad))
    assert np.all(np.isfinite(s["env.out"][~bad]))         # the filter recovered after the dropout
    assert np.all(np.isfinite(s["law.current"]))
    ticks = bad[::100]
    assert np.array_equal(s["law.invalid"], ticks) and s["law.nan_count"][-1] == ticks.sum() > 0
    assert np.all(s["law.current"][ticks] == 0.0)
    assert np.any(s["law.current"][~ticks] > 0)            # and it stimulates where α is valid


@pytest.mark.parametrize("subject", [1, 2, 3])
def test_the_noise_band_keeps_the_grasps_and_delays_only_the_releases(subject):
    """The subject's α noise (emg_noise) moves the release edge down, not the grasp edge: the
    same grasp onsets as with the fixed band alone (emg_noise 0, the chain before the band),
    releases later (the 100 ms bound is asserted above)."""
    s = closed_loop(subject)
    model = load_model(GRAPH, profile=str(SUBJECTS[subject]), set_args=["emg_noise=0"])
    plain = Session(model).run(int(model.duration * FS)).signals
    grasp, release = "chain.threshold.grasp_onset", "chain.threshold.release_onset"
    assert np.array_equal(s[grasp], plain[grasp])
    truth = crossings(s["chain.emg_in.subject.activation"], 0.3, False)
    before, after = (np.flatnonzero(run[release]) for run in (plain, s))
    print(f"subject {subject} release latency ms: {(before - truth) / FS * 1000} without the noise band, "
          f"{(after - truth) / FS * 1000} with it")
    assert len(before) == len(after) == 3 and np.all(after >= before)
