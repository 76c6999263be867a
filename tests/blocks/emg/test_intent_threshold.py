"""intent_threshold: the paper's rule (α > 0.3 grasp, α < 0.3 release) and, with hysteresis and
a dwell time, no chatter on a noisy α."""
import numpy as np

from pipeline.testing import run_block

FS = 2000.0


def noisy_alpha(n=8000, seed=3):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    return np.clip(0.3 - 0.25 * np.cos(2 * np.pi * 0.5 * t) + 0.04 * rng.standard_normal(n), 0, 1)


def reference(alpha, on, off, dwell):
    """The block's documented rule, as events rather than a per-sample state machine: from
    release, the first sample at least `dwell` samples after the last transition where α > on
    starts a grasp; from grasp, the first such sample where α < off starts a release (NaN never
    compares true: it changes nothing)."""
    n = len(alpha)
    state, rise, fall = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
    grasp, earliest = False, 0
    while earliest < n:
        window = alpha[earliest:]
        hits = np.flatnonzero(window < off if grasp else window > on)
        if not hits.size:
            break
        t = earliest + int(hits[0])
        (fall if grasp else rise)[t] = True
        grasp = not grasp
        state[t:] = grasp
        earliest = t + dwell
    return state, rise, fall


def test_without_hysteresis_it_is_the_papers_rule():
    alpha = np.array([0.0, 0.31, 0.3, 0.29, 0.3, 0.5, 0.3, 0.1, np.nan, 0.9, np.nan, 0.2])
    out = run_block("intent_threshold", {"hysteresis": 0.0, "dwell": 0.0}, {"in": alpha}, rate=FS)
    # α > 0.3 → grasp, α < 0.3 → release, α = 0.3 (or NaN) keeps the state
    expected = [False, True, True, False, False, True, True, False, False, True, True, False]
    assert out["state"].tolist() == expected
    assert np.flatnonzero(out["grasp_onset"]).tolist() == [1, 5, 9]
    assert np.flatnonzero(out["release_onset"]).tolist() == [3, 7, 11]


def test_hysteresis_and_dwell_follow_the_rule_and_do_not_chatter():
    alpha = noisy_alpha()
    params = {"level": 0.3, "hysteresis": 0.1, "dwell": 0.2}
    out = run_block("intent_threshold", params, {"in": alpha}, rate=FS)
    state, rise, fall = reference(alpha, 0.35, 0.25, 400)
    assert np.array_equal(out["state"], state)
    assert np.array_equal(out["grasp_onset"], rise) and np.array_equal(out["release_onset"], fall)
    events = np.flatnonzero(rise | fall)
    assert len(events) == 4                     # two periods of the 0.5 Hz sweep: 2 grasps, 2 releases
    assert np.all(np.diff(events) >= 400)
    # without them, the same α chatters
    raw = run_block("intent_threshold", {"hysteresis": 0.0, "dwell": 0.0}, {"in": alpha}, rate=FS)
    assert raw["grasp_onset"].sum() > 20
