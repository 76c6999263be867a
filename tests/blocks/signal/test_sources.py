"""Sources: step, ramp, pulse_generator, counter, constant, sine_wave, from_workspace."""
import math

import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block, run_graph

FS = 1000.0


def source(type_name, params, samples=500, block_rate=None):
    return run_block(type_name, params, samples=samples, rate=FS, block_rate=block_rate)["out"]


def refused(type_name, params, inputs=None, rate=FS) -> str:
    with pytest.raises(UserError) as info:
        load_model(block_graph(type_name, params, inputs, rate=rate))
    return str(info.value)


# ------------------------------------------------------------------------------ step
def test_step_switches_at_the_sample_whose_time_reaches_the_step_time():
    y = source("step", {"time": 0.3, "initial": -1.0, "final": 2.5})
    t = np.arange(500) / FS
    assert np.array_equal(y, np.where(t < 0.3, -1.0, 2.5))
    assert y[299] == -1.0 and y[300] == 2.5          # 300 / 1000 s is the step time itself


def test_step_at_time_zero_is_final_from_the_first_sample():
    assert np.all(source("step", {"time": 0.0}, samples=10) == 1.0)


def test_step_counts_time_on_its_own_rate():
    # a 100 Hz step inside a 1 kHz graph: its sample k is at k / 100 s
    y = source("step", {"time": 0.05}, samples=200, block_rate=100)
    assert len(y) == 20
    assert np.array_equal(y, np.where(np.arange(20) / 100 < 0.05, 0.0, 1.0))


# ------------------------------------------------------------------------------ ramp
def test_ramp_is_initial_then_rises_at_the_slope():
    y = source("ramp", {"slope": -2.0, "start": 0.1, "initial": 3.0})
    t = np.arange(500) / FS
    expect = np.where(t >= 0.1, 3.0 + -2.0 * (t - 0.1), 3.0)
    assert np.array_equal(y, expect)
    assert y[100] == 3.0 and y[101] < 3.0


# ------------------------------------------------------------------- pulse generator
def test_pulse_generator_against_integer_sample_counts():
    params = {"amplitude": 2.0, "period": 0.02, "pulse_width": 25.0, "phase_delay": 0.007}
    y = source("pulse_generator", params, samples=1000)
    k = np.arange(1000)
    period, delay, high = 20, 7, 0.25 * 20          # samples at 1 kHz
    expect = np.where((k >= delay) & ((k - delay) % period < high), 2.0, 0.0)
    assert np.array_equal(y, expect)


def test_pulse_generator_pattern_of_one_period():
    y = source("pulse_generator", {"period": 0.01, "pulse_width": 30.0, "phase_delay": 0.005},
               samples=25)
    assert y.tolist() == [0] * 5 + [1, 1, 1, 0, 0, 0, 0, 0, 0, 0] * 2
    # 50 % of an odd period: the pulse is high while the count is below 2.5, i.e. 3 samples
    y = source("pulse_generator", {"period": 0.005, "pulse_width": 50.0}, samples=10)
    assert y.tolist() == [1, 1, 1, 0, 0] * 2


def test_pulse_generator_edges_stay_on_their_samples_in_a_long_run():
    # 10 kHz, 0.1 s period: after 10⁶ samples the edges must still fall on multiples of 1000
    y = run_block("pulse_generator", {"period": 0.1, "pulse_width": 50.0}, samples=1_000_000,
                  rate=10_000.0, frame=4096)["out"]
    edges = np.flatnonzero(np.diff(y)) + 1
    assert np.array_equal(edges % 500, np.zeros_like(edges))
    assert len(edges) == 1_000_000 // 500 - 1


def test_pulse_generator_refuses_a_period_that_is_not_whole_samples():
    message = refused("pulse_generator", {"period": 0.0125}, rate=1000.0)
    assert "parameter 'period' of pulse_generator" in message
    assert "0.0125 s is 12.5 samples" in message and "1000 Hz" in message
    assert "not a whole number of samples" in message and "0.001 s" in message


def test_pulse_generator_refuses_a_delay_that_is_not_whole_samples():
    message = refused("pulse_generator", {"period": 0.01, "phase_delay": 0.0005}, rate=1000.0)
    assert "parameter 'phase_delay'" in message and "0.5 samples" in message


def test_pulse_generator_refuses_a_period_below_one_sample_and_a_wide_pulse():
    assert "0.0001 s is 0.1 samples" in refused("pulse_generator", {"period": 0.0001}, rate=1000.0)
    assert "parameter 'pulse_width'" in refused("pulse_generator", {"pulse_width": 120.0})


# --------------------------------------------------------------------------- counter
def test_counter_counts_to_its_limit_and_wraps():
    y = source("counter", {"upper_limit": 3}, samples=10)
    assert y.dtype == np.int64
    assert y.tolist() == [0, 1, 2, 3, 0, 1, 2, 3, 0, 1]
    y = source("counter", {"upper_limit": 99}, samples=1000)
    assert np.array_equal(y, np.arange(1000) % 100)


def test_counter_refuses_a_limit_below_one():
    assert "parameter 'upper_limit'" in refused("counter", {"upper_limit": 0})


# ------------------------------------------------------------- constant, sine_wave
def test_constant_vector_value_feeds_any_rate():
    g = {"graph": "c", "rate": 1000,
         "blocks": {"c": {"type": "constant", "value": [1.5, -2.0]},
                    "x": {"type": "from_workspace", "data": np.ones((8, 2)), "rate": 250},
                    "s": {"type": "sum", "signs": "+-"}},
         "wires": ["x -> s.in1", "c -> s.in2"]}
    y = run_graph(g, 32)["s.out"]
    assert np.array_equal(y, np.tile([1.0 - 1.5, 1.0 + 2.0], (8, 1)))


def test_sine_wave_against_the_closed_form():
    params = {"amplitude": 2.0, "frequency": 7.0, "phase": 0.3, "bias": -1.0}
    y = source("sine_wave", params, samples=2000)
    expect = [2.0 * math.sin(2 * math.pi * 7.0 * (k / FS) + 0.3) - 1.0 for k in range(2000)]
    np.testing.assert_allclose(y, expect, rtol=0, atol=1e-14)


# -------------------------------------------------------------------- from_workspace
def test_from_workspace_holds_or_zeros_after_the_end():
    data = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    g = block_graph("gain", {"gain": 1.0}, {"in": data})
    held = run_graph(g, 6)["src_in.out"]
    assert np.array_equal(held, np.vstack([data, [[5.0, 6.0]] * 3]))
    g["blocks"]["src_in"]["after_end"] = "zero"
    zeroed = run_graph(g, 6)["src_in.out"]
    assert np.array_equal(zeroed, np.vstack([data, np.zeros((3, 2))]))


def test_from_workspace_keeps_int_and_bool_values_exactly():
    big = np.array([2 ** 60 + 1, -(2 ** 62) - 3, 7], dtype=np.int64)
    y = run_block("data_type_conversion", {"dtype": "int64"}, {"in": big})["out"]
    assert y.dtype == np.int64 and np.array_equal(y, big)
    flags = np.array([True, False, True, True])
    y = run_block("logical_operator", {"operator": "NOT", "inputs": 1}, {"in1": flags})["out"]
    assert np.array_equal(y, ~flags)


def test_from_workspace_reads_a_flat_list_as_one_column():
    g = {"graph": "fw", "rate": 10, "blocks": {"x": {"type": "from_workspace", "data": [1, 2, 3]}},
         "wires": []}
    assert np.array_equal(run_graph(g, 3)["x.out"], [1.0, 2.0, 3.0])


def test_from_workspace_refuses_fractions_for_int64_and_non_binary_bools():
    g = {"graph": "fw", "rate": 10, "wires": [],
         "blocks": {"x": {"type": "from_workspace", "data": [1.5, 2.0], "dtype": "int64"}}}
    with pytest.raises(UserError, match="parameter 'data' of from_workspace: dtype int64 needs whole"):
        load_model(g)
    g["blocks"]["x"] = {"type": "from_workspace", "data": [0, 2], "dtype": "bool"}
    with pytest.raises(UserError, match="dtype bool needs 0 or 1"):
        load_model(g)
    g["blocks"]["x"] = {"type": "from_workspace", "data": [[1, 2], [3]]}
    with pytest.raises(UserError, match="parameter 'data' of from_workspace"):
        load_model(g)
