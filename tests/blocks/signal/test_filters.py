"""butter_lowpass/highpass/bandpass and sos_filter, bit for bit against scipy.signal.sosfilt."""
import numpy as np
import pytest
from scipy.signal import butter, sosfilt

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block, run_graph

FS = 1000.0
RNG = np.random.default_rng(3)
X = RNG.standard_normal((400, 3))


def refused(type_name, params) -> str:
    with pytest.raises(UserError) as info:
        load_model(block_graph(type_name, params, {"in": X[:, 0]}, rate=FS))
    return str(info.value)


@pytest.mark.parametrize("type_name, params, design", [
    ("butter_lowpass", {"cutoff": 40.0, "order": 4}, (4, 40.0, "lowpass")),
    ("butter_lowpass", {"cutoff": 3.0, "order": 1}, (1, 3.0, "lowpass")),
    ("butter_highpass", {"cutoff": 20.0, "order": 3}, (3, 20.0, "highpass")),
    ("butter_bandpass", {"low": 20.0, "high": 450.0, "order": 2}, (2, [20.0, 450.0], "bandpass")),
])
def test_butterworth_is_sosfilt_bit_for_bit(type_name, params, design):
    order, cutoff, btype = design
    sos = butter(order, cutoff, btype=btype, fs=FS, output="sos")
    y = run_block(type_name, params, {"in": X}, rate=FS)["out"]
    assert np.array_equal(y, sosfilt(sos, X, axis=0))


def test_butterworth_is_designed_at_the_blocks_own_rate():
    g = {"graph": "slow", "rate": FS,
         "blocks": {"x": {"type": "from_workspace", "data": X[:, 0]},
                    "down": {"type": "rate_transition", "rate": 250},
                    "lp": {"type": "butter_lowpass", "cutoff": 30.0, "order": 2}},
         "wires": ["x -> down -> lp"]}
    y = run_graph(g, 400)["lp.out"]
    assert np.array_equal(y, sosfilt(butter(2, 30.0, fs=250.0, output="sos"), X[::4, 0]))


def test_butterworth_refuses_a_cutoff_at_or_above_nyquist():
    message = refused("butter_lowpass", {"cutoff": 500.0})
    assert "parameter 'cutoff' of butter_lowpass: 500 Hz is at or above the Nyquist frequency 500 Hz" in message
    assert "0 < cutoff < 500 Hz" in message
    assert "Nyquist" in refused("butter_highpass", {"cutoff": 700.0})
    message = refused("butter_bandpass", {"low": 10.0, "high": 600.0})
    assert "parameter 'high' of butter_bandpass" in message and "Nyquist" in message


def test_bandpass_refuses_low_at_or_above_high():
    for low, high in ((100.0, 50.0), (80.0, 80.0)):
        message = refused("butter_bandpass", {"low": low, "high": high})
        assert "parameter 'high' of butter_bandpass: the band is empty" in message
        assert f"high > low = {low:g} Hz" in message


def test_sos_filter_is_sosfilt_bit_for_bit():
    sos = np.vstack([butter(2, 60.0, fs=FS, output="sos"), [[0.5, -0.2, 0.1, 1.0, -0.3, 0.05]]])
    y = run_block("sos_filter", {"sos": sos.tolist()}, {"in": X}, rate=FS)["out"]
    assert np.array_equal(y, sosfilt(sos, X, axis=0))


def test_sos_filter_refuses_unstable_sections_and_bad_rows():
    message = refused("sos_filter", {"sos": [[1, 0, 0, 1, -0.5, 0.06], [1, 0, 0, 1, -2.5, 1.0]]})
    assert "parameter 'sos' of sos_filter: section 1 is unstable: pole at z = 2" in message
    assert "|z| < 1" in message
    assert "each section must have a0 = 1" in refused("sos_filter", {"sos": [[1, 0, 0, 2, 0.1, 0.0]]})
    assert "rows of 6 coefficients" in refused("sos_filter", {"sos": [[1, 0, 0, 1, 0.1]]})
