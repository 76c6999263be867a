"""comb_filter (eq. 16) against scipy.signal.lfilter, and what it is for: a periodic artifact
cancels (≥ 40 dB), uncorrelated EMG keeps its power (±1 dB, the √2)."""
import numpy as np
import pytest
from scipy.signal import lfilter

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

FS = 2000.0
RNG = np.random.default_rng(16)
X = RNG.standard_normal((1500, 2))


def comb_reference(x, n):
    """eq. 16 as an FIR filter: b = [1, 0, …, 0, −1] / √2 (N_s − 1 zeros), zero initial state."""
    b = np.zeros(n + 1)
    b[0], b[n] = 1.0, -1.0
    return lfilter(b / np.sqrt(2.0), [1.0], x, axis=0)


def db(ratio):
    return 10 * np.log10(ratio)


@pytest.mark.parametrize("params, n", [({"period": 100}, 100), ({"stim_rate": 20.0}, 100),
                                       ({"stim_rate": 40.0}, 50), ({"period": 1}, 1)])
def test_matches_lfilter_of_eq16(params, n):
    y = run_block("comb_filter", params, {"in": X}, rate=FS)["out"]
    np.testing.assert_allclose(y, comb_reference(X, n), rtol=0, atol=1e-12)


def synthetic(stim_ma, samples, **params):
    """The synthetic subject's EMG for a constant stimulation command."""
    stim = np.tile(stim_ma, (samples, 1))
    base = {"seed": 4, "noise": 0.0, "mains_amplitude": 0.0, "coupling": [1.0, 0.6]}
    return run_block("emg_synthetic", {**base, **params}, {"stim": stim}, rate=FS, samples=samples)


def test_an_exactly_periodic_artifact_is_removed_by_at_least_40_db():
    # stimulation at a constant current: spike, tail and M-wave repeat every N_s = 100 samples
    artifact = synthetic([10.0, 6.0], 6000, activation=[{"rest": 3.0}])["out"]
    y = run_block("comb_filter", {"stim_rate": 20.0}, {"in": artifact}, rate=FS)["out"]
    steady = slice(200, None)        # after the first two periods (the filter's memory fills)
    reduction = db(np.mean(artifact[steady] ** 2) / np.mean(y[steady] ** 2))
    assert np.mean(artifact[steady] ** 2) > 0.01          # a real artifact: V², not noise
    assert reduction >= 40.0, f"artifact only {reduction:.1f} dB down"


def test_the_artifact_cancels_under_voluntary_emg_too():
    both = synthetic([10.0, 0.0], 6000, activation=[{"max": 3.0}])
    y_both = run_block("comb_filter", {"stim_rate": 20.0}, {"in": both["out"]}, rate=FS)["out"]
    y_clean = run_block("comb_filter", {"stim_rate": 20.0}, {"in": both["clean"]}, rate=FS)["out"]
    steady = slice(200, None)
    artifact = both["out"] - both["clean"]
    residual = y_both - y_clean
    assert db(np.mean(artifact[steady] ** 2) / np.mean(residual[steady] ** 2)) >= 40.0


def test_uncorrelated_emg_keeps_its_power_within_1_db():
    clean = synthetic([0.0, 0.0], 40000, activation=[{"max": 20.0}])["clean"]
    y = run_block("comb_filter", {"stim_rate": 20.0}, {"in": clean}, rate=FS)["out"]
    change = db(np.mean(y[100:] ** 2) / np.mean(clean[100:] ** 2))
    assert abs(change) <= 1.0, f"EMG power changed by {change:+.2f} dB"
    white = np.random.default_rng(1).standard_normal(40000)
    y = run_block("comb_filter", {"period": 100}, {"in": white}, rate=FS)["out"]
    assert abs(db(np.mean(y[100:] ** 2) / np.mean(white[100:] ** 2))) <= 1.0


def refused(params, rate=FS):
    with pytest.raises(UserError) as info:
        load_model(block_graph("comb_filter", params, {"in": X[:, 0]}, rate=rate))
    return str(info.value)


def test_a_non_integer_period_is_refused_at_validation():
    message = refused({"stim_rate": 60.0})
    assert "N_s = 2000 Hz / 60 Hz = 33.3333 is not a whole number of samples" in message
    assert "66.6667 Hz (N_s = 30)" not in message and "60.6061 Hz (N_s = 33)" in message
    assert "both period (100) and stim_rate (20 Hz) are given" in refused({"period": 100, "stim_rate": 20.0})
    assert "no stimulation period" in refused({})
