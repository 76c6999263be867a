"""The DAQ blocks' equations against independent numpy references, on simulated devices:
analog_in's ADC (range, 16-bit quantisation) and scaling, its two-point calibration,
counter_in's counts → angle, and analog_out's scaling, clipping (counted) and DAC."""
import math

import numpy as np

from pipeline.runtime import Session
from pipeline.testing import run_graph
from pipeline.validation import load_model

from .examples import LOOP, SENSORS

N = 400


def adc(volts, full_scale):
    """A 16-bit ADC of range ±full_scale: round to the LSB, clip to the codes."""
    lsb = 2 * full_scale / 65536
    return np.clip(np.round(volts / lsb), -32768, 32767) * lsb


def sensor_sine(t):
    """The sensors lab's ai0: 3 V · sin(2π · 7 Hz · t) + 0.5 V."""
    return 3.0 * np.sin(2 * np.pi * 7.0 * t) + 0.5


def one_block(spec, rate=1000.0):
    return {"graph": "daq", "rate": rate, "frame": 10, "blocks": {"dut": spec}, "wires": []}


def test_analog_in_is_scale_times_the_quantised_volts_plus_offset():
    y = run_graph(one_block({"type": "analog_in", "channels": ["ai0"], "lab": SENSORS, "input_range": [-4, 4],
                             "scale": 2.5, "offset": -1.0}), N)["dut.out"]
    expected = 2.5 * adc(sensor_sine(np.arange(N) / 1000.0), 5.0) - 1.0     # ±4 V → the ±5 V range
    lsb = 10.0 / 65536
    assert np.max(np.abs(y - expected)) <= 2.5 * lsb * (1 + 1e-9)   # at most a code (libm's last bit)
    assert np.mean(y == expected) > 0.99


def test_the_adc_range_is_the_smallest_that_holds_the_input_range_and_it_clips():
    # ai1 is white noise of standard deviation 2 V: on the ±1 V range most samples clip
    y = run_graph(one_block({"type": "analog_in", "channels": "ai1", "lab": SENSORS, "input_range": [-0.5, 1]}),
                  N)["dut.out"]
    lsb = 2.0 / 65536
    assert y.max() == 1.0 - lsb and y.min() == -1.0
    assert np.all(np.round(y / lsb) * lsb == y)                         # on the 16-bit grid
    assert np.mean((y == -1.0) | (y == 1.0 - lsb)) > 0.5


def test_a_two_point_calibration_is_the_line_through_both_points():
    spec = {"type": "analog_in", "channels": ["ai0"], "lab": SENSORS}
    calibrated = run_graph(one_block({**spec, "calibration": [[1.0, 100.0], [3.0, 500.0]]}), N)["dut.out"]
    explicit = run_graph(one_block({**spec, "scale": 200.0, "offset": -100.0}), N)["dut.out"]
    assert calibrated.tobytes() == explicit.tobytes()                 # (500 − 100)/(3 − 1), 100 − 200·1


def test_counter_in_turns_counts_into_the_angle_from_its_initial_value():
    lines, t = 500, np.arange(N) / 1000.0
    position = 370.0 * t + 100.0 * np.sin(2 * np.pi * 2.0 * t)          # the sensors lab's ctr0, in lines
    for decoding, d in (("x1", 1), ("x4", 4)):
        y = run_graph(one_block({"type": "counter_in", "channels": "ctr0", "lab": SENSORS, "pulses_per_rev": lines,
                                 "decoding": decoding, "units": "deg", "initial": 30.0}), N)["dut.out"]
        counts = np.floor(d * position) - np.floor(d * position[0])
        expected = 30.0 + counts * 360.0 / (d * lines)
        per_count = 360.0 / (d * lines)
        assert y[0] == 30.0                                              # zero counts at the start
        assert np.max(np.abs(y - expected)) <= per_count * (1 + 1e-9)    # a count at most (libm)
        assert np.mean(np.abs(y - expected) < 1e-9) > 0.99
    radians = run_graph(one_block({"type": "counter_in", "channels": "ctr0", "lab": SENSORS, "pulses_per_rev": lines,
                                   "direction": -1.0}), N)["dut.out"]
    degrees = run_graph(one_block({"type": "counter_in", "channels": "ctr0", "lab": SENSORS, "pulses_per_rev": lines,
                                   "units": "deg"}), N)["dut.out"]
    np.testing.assert_allclose(radians, -np.radians(degrees), rtol=1e-12, atol=1e-15)


def loop_graph(u, scale=0.5, offset=0.2, output_range=(-1.0, 1.0), latency=3):
    """analog_out drives the loop lab's ao0; analog_in reads it back unfiltered on ai1."""
    return {"graph": "loop", "rate": 1000.0, "frame": latency,
            "blocks": {"u": {"type": "from_workspace", "data": np.asarray(u)[:, None]},
                       "valve": {"type": "analog_out", "channels": "ao0", "lab": LOOP, "latency": latency,
                                 "scale": scale, "offset": offset, "output_range": list(output_range), "safe": 0.0},
                       "back": {"type": "analog_in", "channels": "ai1", "lab": LOOP, "input_range": [-1, 1]}},
            "wires": ["u -> valve"]}


def test_analog_out_scales_clips_counts_and_the_dac_and_latency_hold():
    u = 4.0 * np.sin(np.arange(N) / 9.0)
    model = load_model(loop_graph(u))
    session = Session(model)
    seen = session.run(N).signals["back.out"]
    volts = 0.5 * u + 0.2                                              # v = scale·u + offset
    dac = np.clip(np.round(np.clip(volts, -1.0, 1.0) / (20 / 65536)), -32768, 32767) * (20 / 65536)
    expected = np.concatenate([np.zeros(3), adc(dac, 1.0)[:-3]])        # the initial (safe) 0 V, then D = 3 later
    assert seen.tobytes() == expected.tobytes()
    status = model.blocks["valve"].inst.status()
    assert status["clipped"] == int(np.sum((volts < -1.0) | (volts > 1.0))) > 0
    assert status["samples"] == N and status["invalid"] == 0


def test_a_nan_input_writes_the_safe_value_and_is_counted():
    u = np.ones(60)
    u[[10, 11, 40]] = np.nan
    model = load_model(loop_graph(u, scale=1.0, offset=0.0, output_range=(-2.0, 2.0)))
    seen = Session(model).run(60).signals["back.out"]
    assert np.all(seen[[13, 14, 43]] == 0.0) and np.all(seen[[12, 15, 42]] > 0.9)
    assert model.blocks["valve"].inst.status()["invalid"] == 3
    assert math.isfinite(seen.sum())
