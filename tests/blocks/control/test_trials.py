"""antagonist_split (eq. 20), trial_sequencer (Figure 13, minimum jerk), trial_metrics and
trial_event against direct numpy computations."""
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

E = np.random.default_rng(20).standard_normal(300)


@pytest.mark.parametrize("params, fes, pam", [
    ({}, np.maximum(E, 0), np.maximum(-E, 0)),                               # digest: each only pulls
    ({"positive_to": "pam"}, np.maximum(-E, 0), np.maximum(E, 0)),          # eq. 1's angle
    ({"mode": "signed"}, E, -E),                                             # eq. 20: [−1; +1]·e
    ({"mode": "signed", "positive_to": "pam"}, -E, E),
])
def test_split(params, fes, pam):
    out = run_block("antagonist_split", params, {"in": E})
    assert np.array_equal(out["fes"], fes) and np.array_equal(out["pam"], pam)


def min_jerk(t, t0, t1):
    s = np.clip((t - t0) / (t1 - t0), 0, 1)
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def test_sequencer_phases_trajectories_reset_and_trial():
    fs, n = 1000.0, 10_000
    out = run_block("trial_sequencer", {}, {}, samples=3 * n, rate=fs)
    t = (np.arange(3 * n) % n) / fs
    shape = min_jerk(t, 1.0, 4.0) - min_jerk(t, 6.5, 9.5)
    np.testing.assert_allclose(out["shoulder"], np.radians(60.0) * shape, rtol=0, atol=1e-14)
    np.testing.assert_allclose(out["elbow"], np.radians(45.0) * shape, rtol=0, atol=1e-14)
    assert np.all(out["humeral"] == np.radians(30.0))                        # held at 30°
    expect_phase = np.searchsorted([1.0, 4.0, 6.5], t, side="right")
    assert np.array_equal(out["phase"], expect_phase)
    assert np.array_equal(out["grasp"], expect_phase == 2) and np.array_equal(out["hand_open"], expect_phase == 1)
    assert np.array_equal(np.flatnonzero(out["reset"]), [0, n, 2 * n])
    assert np.array_equal(out["trial"], np.arange(3 * n) // n + 1)
    np.testing.assert_allclose(out["time"], t, rtol=0, atol=1e-12)
    # minimum jerk: at rest (zero velocity) where each movement starts and ends
    assert out["elbow"][1000] == 0.0 and out["elbow"][4000] == pytest.approx(np.radians(45.0), abs=1e-15)


@pytest.mark.parametrize("params, needle", [
    ({"trial_length": 10.0005}, "10.0005 s at 1000 Hz is 10000.5 samples, not a whole number"),
    ({"phase_times": [1.0, 4.0, 3.0, 9.0]}, "are not increasing"),
    ({"phase_times": [1.0, 4.0, 6.0, 11.0]}, "are not increasing within the 10 s trial"),
    ({"goal": [60.0, 45.0]}, "expected 3 angles"),
])
def test_sequencer_refuses(params, needle):
    with pytest.raises(UserError) as err:
        load_model(block_graph("trial_sequencer", params, {}))
    assert needle in err.value.render() and "trial_sequencer" in err.value.render()


def test_metrics_per_trial_rms_max_and_stop():
    n, trials = 100, 5
    rng = np.random.default_rng(9)
    scale = np.repeat([0.2, 0.05, 0.03, 0.01, 0.02], n)                     # rad
    e1, e2 = rng.standard_normal(n * trials) * scale, rng.standard_normal(n * trials) * scale / 2
    out = run_block("trial_metrics", {"trial_length": 0.1, "max_trials": 0}, {"in1": e1, "in2": e2})
    done = np.flatnonzero(out["done"])
    assert list(done) == [n * (j + 1) - 1 for j in range(trials)]
    for j, k in enumerate(done):
        seg = slice(j * n, (j + 1) * n)
        for i, e in enumerate((e1, e2)):
            deg = np.degrees(e[seg])
            assert out["rms"][k, i] == pytest.approx(np.sqrt(np.mean(deg ** 2)), rel=1e-12)
            assert out["max"][k, i] == pytest.approx(np.max(np.abs(deg)), rel=1e-12)
        assert out["trial"][k] == j + 1
        ok = np.all(out["rms"][k] < 2.0)
        assert out["converged"][k] == ok and out["end"][k] == ok
    assert out["converged"].sum() == np.sum(np.all(out["rms"][done] < 2.0, axis=1))
    # held between trial ends, zero before the first
    assert np.all(out["rms"][:n - 1] == 0.0) and np.array_equal(out["rms"][n + 5], out["rms"][n - 1])
    assert not out["done"][: n - 1].any() and not out["end"][out["done"] == 0].any()


def test_metrics_exhausted_after_max_trials():
    e = np.full(400, 0.1)                                                   # 5.7°: never converges
    out = run_block("trial_metrics", {"trial_length": 0.1, "inputs": 1, "max_trials": 3}, {"in1": e})
    assert list(np.flatnonzero(out["exhausted"])) == [299] and list(np.flatnonzero(out["end"])) == [299]
    assert not out["converged"].any()


def test_event_whether_and_when():
    n = 100
    ev = np.zeros(4 * n, dtype=bool)
    en = np.zeros(4 * n, dtype=bool)
    en[np.arange(4 * n) % n >= 40] = True                                   # a window from t = 40 ms
    ev[[10, 55, 70, 130, 260, 390]] = True                                  # 10 and 130: outside it
    out = run_block("trial_event", {"trial_length": 0.1}, {"in": ev, "enable": en})
    ends = [n - 1, 2 * n - 1, 3 * n - 1, 4 * n - 1]
    assert list(out["fired"][ends]) == [True, False, True, True]
    np.testing.assert_allclose(out["time"][ends], [0.055, np.nan, 0.060, 0.090], equal_nan=True)
    assert list(np.flatnonzero(out["fired_done"])) == [ends[0], ends[2], ends[3]]
    assert list(np.flatnonzero(out["missed_done"])) == [ends[1]]
