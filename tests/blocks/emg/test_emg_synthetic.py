"""emg_synthetic: each ingredient of the synthetic subject against its closed form, and
determinism from the seed."""

import numpy as np
import pytest
from scipy.signal import welch

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

FS = 2000.0
QUIET = {"noise": 0.0, "mains_amplitude": 0.0}          # switch off what a test does not look at


def run(params, samples, stim=(0.0, 0.0), drive=None):
    stim = np.tile(np.asarray(stim, dtype=float), (samples, 1)) if np.ndim(stim) == 1 else stim
    inputs = {"stim": stim}
    if drive is not None:
        inputs["drive"] = drive
    return run_block("emg_synthetic", params, inputs, rate=FS, samples=samples)


def test_same_seed_same_bytes_other_seed_other_bytes():
    params = {"seed": 11, "activation": [{"ramp": 0.5, "to": 1.0}]}
    a = run(params, 3000, stim=(8.0, 0.0))["out"]
    b = run(params, 3000, stim=(8.0, 0.0))["out"]
    c = run({**params, "seed": 12}, 3000, stim=(8.0, 0.0))["out"]
    assert a.tobytes() == b.tobytes() and not np.array_equal(a, c)


def test_scripted_activation_is_piecewise_linear():
    script = [{"rest": 0.1}, {"ramp": 0.2, "to": 0.8}, {"hold": 0.1}, {"max": 0.05},
              {"hold": 0.05, "level": 0.4}, {"ramp": 0.1, "to": 0.0}]
    a = run({"activation": script, **QUIET}, 1400)["activation"]
    expected = np.concatenate([np.zeros(200), np.linspace(0.0, 0.8, 400, endpoint=False), np.full(200, 0.8),
                               np.ones(100), np.full(100, 0.4), np.linspace(0.4, 0.0, 200, endpoint=False),
                               np.zeros(200)])          # held at the last level after the end
    np.testing.assert_allclose(a, expected, rtol=0, atol=1e-15)
    again = run({"activation": [{"ramp": 0.1, "to": 1.0}], "repeat": True}, 600)["activation"]
    np.testing.assert_allclose(again, np.tile(np.arange(200) / 200, 3), rtol=0, atol=1e-15)


def test_activation_from_the_drive_input_is_clipped():
    drive = np.linspace(-0.5, 1.5, 400)
    drive[7] = np.nan
    a = run({"activation": "input", **QUIET}, 400, drive=drive)["activation"]
    expected = np.clip(np.nan_to_num(drive, nan=0.0), 0.0, 1.0)
    assert np.array_equal(a, expected)


def test_voluntary_emg_is_band_limited_noise_scaled_by_activation():
    out = run({"seed": 2, "activation": [{"max": 10.0}], "emg_amplitude": 0.5, **QUIET}, 20000)
    clean = out["clean"]
    assert np.array_equal(out["out"], clean)             # no stimulation, no noise: only EMG
    assert abs(np.sqrt(np.mean(clean[2000:] ** 2)) / 0.5 - 1) < 0.05
    f, p = welch(clean, FS, nperseg=1024)
    assert p[(f >= 15) & (f <= 550)].sum() / p.sum() > 0.97        # 20–450 Hz, 4th-order skirts
    mid = p[np.argmin(np.abs(f - 150))]
    assert p[np.argmin(np.abs(f - 4))] < mid / 100 and p[np.argmin(np.abs(f - 900))] < mid / 100
    half = run({"seed": 2, "activation": [{"hold": 10.0, "level": 0.5}], **QUIET}, 20000)["clean"]
    np.testing.assert_allclose(half, 0.5 * clean, rtol=1e-12, atol=1e-15)   # amplitude ∝ activation


def artifact_reference(current, coupling, n, samples, offset, spike, tail0, tau):
    """Spike + exponential tail after every pulse, summed over pulses (closed form)."""
    k = np.arange(samples)
    out = np.zeros(samples)
    i_eff = float(np.dot(coupling, current))
    for p in range(offset, samples, n):
        after = k >= p
        out[after] += tail0 * i_eff * np.exp(-(k[after] - p) / (tau * FS))
        out[p] += spike * i_eff
    return out


@pytest.mark.parametrize("current", [(10.0, 0.0), (0.0, 5.0), (3.0, 12.0)])
def test_artifacts_are_time_locked_to_the_pulses_and_scaled_by_current(current):
    params = {"activation": [{"rest": 1.0}], "mwave_amplitude": 0.0, "coupling": [1.0, 0.6],
              "pulse_offset": 13, "artifact_spike": 0.2, "artifact_tail": 0.04, "tail_tau": 0.003, **QUIET}
    out = run(params, 1000, stim=current)["out"]
    expected = artifact_reference(current, [1.0, 0.6], 100, 1000, 13, 0.2, 0.04, 0.003)
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-15)
    assert np.all(out[:13] == 0)                                          # nothing before the first pulse


def test_no_pulse_without_current_and_the_artifact_follows_the_command():
    stim = np.zeros((600, 2))
    stim[200:400, 0] = 10.0                                     # two pulses at 10 mA, then off
    params = {"activation": [{"rest": 1.0}], "mwave_amplitude": 0.0, **QUIET}
    out = run(params, 600, stim=stim)["out"]
    spikes = np.flatnonzero(np.abs(out) > 1.0)
    assert spikes.tolist() == [200, 300]


def test_m_wave_follows_each_pulse_after_its_latency_and_grows_with_current():
    params = {"activation": [{"rest": 1.0}], "artifact_spike": 0.0, "artifact_tail": 0.0,
              "mwave_amplitude": 0.4, "mwave_latency": 0.004, "mwave_duration": 0.01,
              "mwave_threshold": 4.0, "mwave_saturation": 20.0, **QUIET}
    peaks = []
    for current in (3.0, 6.0, 10.0, 15.0, 25.0):
        out = run(params, 300, stim=(current, 0.0))["out"]
        recruited = min(max((current - 4.0) / 16.0, 0.0), 1.0)
        t = np.arange(100) / FS - 0.004
        shape = np.where((t >= 0) & (t < 0.01), np.sin(2 * np.pi * t / 0.01), 0.0)
        shape /= np.max(np.abs(shape))
        np.testing.assert_allclose(out, np.tile(0.4 * recruited * shape, 3), rtol=1e-12, atol=1e-15)
        peaks.append(np.max(np.abs(out)))
    assert peaks[0] == 0.0 and all(a < b for a, b in zip(peaks[:4], peaks[1:4])) and peaks[3] < peaks[4]
    assert np.flatnonzero(out)[0] == 9               # 4 ms latency at 2 kHz: sample 8 is sin(0) = 0


def test_mains_and_sensor_noise():
    mains = run({"activation": [{"rest": 1.0}], "noise": 0.0, "mains_amplitude": 0.03}, 4000)["out"]
    k = np.arange(4000)
    np.testing.assert_allclose(mains, 0.03 * np.sin(2 * np.pi * 50.0 * k / FS), rtol=0, atol=1e-14)
    noise = run({"seed": 9, "activation": [{"rest": 10.0}], "noise": 0.01, "mains_amplitude": 0.0}, 20000)
    assert abs(np.std(noise["out"]) / 0.01 - 1) < 0.03 and abs(np.mean(noise["out"])) < 3e-4
    assert np.all(noise["clean"] == 0)


def refused(params, stim_width=2):
    with pytest.raises(UserError) as info:
        load_model(block_graph("emg_synthetic", params, {"stim": np.zeros((10, stim_width))}, rate=FS))
    return str(info.value)


def test_bad_parameters_are_refused():
    assert "segment 2" in refused({"activation": [{"rest": 1}, {"ramp": 1}]})
    assert "is not one of rest/max/hold/ramp" in refused({"activation": [{"relax": 1}]})
    assert "level 1.5 is not in [0, 1]" in refused({"activation": [{"ramp": 1, "to": 1.5}]})
    assert "Nyquist" in refused({"band": [20.0, 1200.0]})
    assert "not a whole number" in refused({"stim_rate": 30.0})
    assert "outlasts the stimulation period" in refused({"mwave_duration": 0.05})
    assert "does not fit a coupling of 3 entries" in refused({"coupling": [1.0, 1.0, 1.0]})
