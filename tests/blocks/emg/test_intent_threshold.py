"""intent_threshold: the paper's rule (α > 0.3 grasp, α < 0.3 release) and, with hysteresis and
a dwell time, no chatter on a noisy α; the release edge moved down by α's noise (ν·level, z of
them); the first state lasting the dwell too."""
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.testing import block_graph, run_block
from pipeline.validation import load_model

FS = 2000.0


def noisy_alpha(n=8000, seed=3):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    return np.clip(0.3 - 0.25 * np.cos(2 * np.pi * 0.5 * t) + 0.04 * rng.standard_normal(n), 0, 1)


def reference(alpha, on, off, dwell, first=0):
    """The block's documented rule, as events rather than a per-sample state machine: from
    release, the first sample at least `dwell` samples after the last transition where α > on
    starts a grasp; from grasp, the first such sample where α < off starts a release (NaN never
    compares true: it changes nothing). `first`: the earliest sample of the first transition."""
    n = len(alpha)
    state, rise, fall = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
    grasp, earliest = False, first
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


def slow_noisy_ramps(n=40000, seed=5):
    """α up and down a 5 s ramp twice (0 → 0.6 → 0), with noise proportional to α (sd 0.2·α,
    smoothed over ~25 ms as an envelope's is): what a slow contraction gives."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    mean = 0.6 * np.clip(np.minimum(t % 10, 10 - t % 10) / 4, 0, 1)
    kernel = np.ones(50) / 50
    wobble = np.convolve(rng.standard_normal(n + 49), kernel, "valid") * np.sqrt(50)
    return np.clip(mean * (1 + 0.2 * wobble), 0, 1)


def test_the_noise_band_moves_the_release_edge_down_by_z_noise_sds():
    alpha = slow_noisy_ramps()
    params = {"level": 0.3, "hysteresis": 0.04, "dwell": 0.2, "noise": 0.2, "noise_band": 3.5}
    out = run_block("intent_threshold", params, {"in": alpha}, rate=FS)
    # on = 0.3 + 0.04/2; off = 0.3 − max(0.02, 3.5 · 0.2 · 0.3) = 0.09; the first state lasts 400 too
    state, rise, fall = reference(alpha, 0.32, 0.09, 400, first=400)
    assert np.array_equal(out["state"], state)
    assert np.array_equal(out["grasp_onset"], rise) and np.array_equal(out["release_onset"], fall)
    assert rise.sum() == fall.sum() == 2                       # one grasp and one release per ramp
    # the grasp edge is where it was: the same grasps as without the band, until the first release
    plain = run_block("intent_threshold", {**params, "noise": 0.0}, {"in": alpha}, rate=FS)
    assert np.flatnonzero(plain["grasp_onset"])[0] == np.flatnonzero(rise)[0]
    assert plain["grasp_onset"].sum() > 2                       # without the band it chatters


def test_a_noise_band_narrower_than_the_hysteresis_changes_nothing():
    alpha = noisy_alpha()
    params = {"level": 0.3, "hysteresis": 0.1, "dwell": 0.2}
    out = run_block("intent_threshold", {**params, "noise": 0.04, "noise_band": 3.5}, {"in": alpha}, rate=FS)
    state, _, _ = reference(alpha, 0.35, 0.25, 400, first=400)     # 3.5 · 0.04 · 0.3 = 0.042 < 0.05
    assert np.array_equal(out["state"], state)


def test_the_first_state_lasts_the_dwell_too():
    alpha = np.full(1000, 0.9)                  # a start-up transient: α high from the first sample
    out = run_block("intent_threshold", {"dwell": 0.1}, {"in": alpha}, rate=FS)
    assert np.flatnonzero(out["grasp_onset"]).tolist() == [200]
    out = run_block("intent_threshold", {"dwell": 0.0}, {"in": alpha}, rate=FS)
    assert np.flatnonzero(out["grasp_onset"]).tolist() == [0]


def test_a_release_edge_at_or_below_zero_is_refused():
    graph = block_graph("intent_threshold", {"level": 0.3, "noise": 0.3, "noise_band": 3.5},
                        {"in": np.zeros(10)}, rate=FS)
    with pytest.raises(UserError) as info:
        load_model(graph)
    text = info.value.render()
    assert "the release edge level·(1 − noise_band·noise) = -0.015" in text and "noise < 0.285714" in text
