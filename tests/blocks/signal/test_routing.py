"""Routing and types: mux, demux, selector, data_type_conversion, rate_transition."""
import math
from fractions import Fraction

import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block, run_graph

RNG = np.random.default_rng(17)
X = RNG.standard_normal((40, 3))
V = RNG.standard_normal(40)
K = RNG.integers(-1000, 1000, size=(40, 2))


def refused(type_name, params, inputs) -> str:
    with pytest.raises(UserError) as info:
        load_model(block_graph(type_name, params, inputs))
    return str(info.value)


# -------------------------------------------------------------------------- mux/demux
def test_mux_concatenates_in_port_order():
    y = run_block("mux", {"inputs": 3}, {"in1": V, "in2": X, "in3": V * 2})["out"]
    assert y.shape == (40, 5) and np.array_equal(y, np.column_stack([V, X, V * 2]))
    y = run_block("mux", {"inputs": 2}, {"in1": K, "in2": K[:, :1]})["out"]
    assert y.dtype == np.int64 and np.array_equal(y, np.column_stack([K, K[:, 0]]))


def test_demux_by_count_and_by_widths():
    wide = np.column_stack([X, X * 10, V])                      # width 7
    outs = run_block("demux", {"outputs": [3, 1, 3]}, {"in": wide})
    assert np.array_equal(outs["out1"], X)
    assert np.array_equal(outs["out2"], X[:, 0] * 10)
    assert np.array_equal(outs["out3"], np.column_stack([X[:, 1:] * 10, V]))
    outs = run_block("demux", {"outputs": 3}, {"in": X})
    for j in range(3):
        assert np.array_equal(outs[f"out{j + 1}"], X[:, j])
    outs = run_block("demux", {"outputs": 2}, {"in": np.column_stack([K, K])})
    assert outs["out1"].dtype == np.int64 and np.array_equal(outs["out2"], K)


def test_mux_then_demux_is_the_identity():
    g = {"graph": "md", "rate": 100,
         "blocks": {"a": {"type": "from_workspace", "data": X}, "b": {"type": "from_workspace", "data": V},
                    "m": {"type": "mux"}, "d": {"type": "demux", "outputs": [3, 1]}},
         "wires": ["a -> m.in1", "b -> m.in2", "m -> d"]}
    s = run_graph(g, 40)
    assert np.array_equal(s["d.out1"], X) and np.array_equal(s["d.out2"], V)


def test_demux_refuses_widths_that_do_not_add_up():
    message = refused("demux", {"outputs": [2, 2]}, {"in": X})
    assert "parameter 'outputs' of demux: the widths 2 + 2 = 4 do not add up to the input width 3" in message
    message = refused("demux", {"outputs": 2}, {"in": X})
    assert "an input of width 3 does not split into 2 equal parts" in message



def test_demux_splits_into_many_outputs():
    x = np.arange(48.0).reshape(4, 12)
    outs = run_block("demux", {"outputs": 12}, {"in": x})
    for i in range(12):
        assert np.array_equal(outs[f"out{i + 1}"], x[:, i])


# --------------------------------------------------------------------------- selector
def test_selector_picks_one_based_indices_in_any_order():
    y = run_block("selector", {"indices": [3, 1, 1]}, {"in": X})["out"]
    assert np.array_equal(y, X[:, [2, 0, 0]])
    y = run_block("selector", {"indices": 2}, {"in": K})["out"]
    assert y.dtype == np.int64 and np.array_equal(y, K[:, 1])


def test_selector_refuses_an_index_beyond_the_input():
    message = refused("selector", {"indices": [1, 4]}, {"in": X})
    assert "parameter 'indices' of selector: index 4 is beyond the input's 3 element(s)" in message
    assert "indices 1 … 3 (one-based)" in message
    assert "parameter 'indices'" in refused("selector", {"indices": [0]}, {"in": X})


# --------------------------------------------------------------- data_type_conversion
def exact_round(x: float, rounding: str) -> int:
    """Rounding done in exact rational arithmetic (an independent reference)."""
    q = Fraction(x)
    if rounding == "floor":
        return math.floor(q)
    if rounding == "nearest":                   # Simulink's Nearest: ties toward +∞
        return math.floor(q + Fraction(1, 2))
    return math.trunc(q)


@pytest.mark.parametrize("rounding", ["floor", "nearest", "zero"])
def test_float_to_int_rounding_modes(rounding):
    u = np.r_[X.ravel() * 7, [2.5, -2.5, 0.5, -0.5, 0.49999999999999994, -0.49999999999999994,
                              1e15 + 0.5, -3.0, 0.0, -0.0]]
    y = run_block("data_type_conversion", {"dtype": "int64", "rounding": rounding}, {"in": u})["out"]
    assert y.dtype == np.int64
    assert y.tolist() == [exact_round(x, rounding) for x in u]


def test_float_to_int_nan_is_zero_and_out_of_range_saturates():
    u = np.array([np.nan, np.inf, -np.inf, 1e19, -1e19, 9.2e18])
    y = run_block("data_type_conversion", {"dtype": "int64"}, {"in": u})["out"]
    assert y.tolist() == [0, 2 ** 63 - 1, -2 ** 63, 2 ** 63 - 1, -2 ** 63, 9200000000000000000]


def test_conversions_to_bool_and_float():
    u = np.array([0.0, -0.0, 1e-300, -4.0, np.nan])
    y = run_block("data_type_conversion", {"dtype": "bool"}, {"in": u})["out"]
    assert y.dtype == np.bool_ and y.tolist() == [False, False, True, True, True]
    y = run_block("data_type_conversion", {"dtype": "bool"}, {"in": K})["out"]
    assert np.array_equal(y, K != 0)
    big = np.array([2 ** 53 + 1, -7, 0], dtype=np.int64)
    y = run_block("data_type_conversion", {"dtype": "float64"}, {"in": big})["out"]
    assert np.array_equal(y, big.astype(np.float64))
    flags = V > 0
    y = run_block("data_type_conversion", {"dtype": "float64"}, {"in": flags})["out"]
    assert np.array_equal(y, flags.astype(np.float64))
    y = run_block("data_type_conversion", {"dtype": "int64"}, {"in": flags})["out"]
    assert y.dtype == np.int64 and np.array_equal(y, flags.astype(np.int64))


# -------------------------------------------------------------------- rate_transition
def test_rate_transition_samples_going_slower_and_holds_going_faster():
    u = np.arange(40.0)
    slow = run_block("rate_transition", {}, {"in": u}, rate=1000.0, block_rate=250.0)["out"]
    assert np.array_equal(slow, u[::4])
    g = {"graph": "up", "rate": 1000,
         "blocks": {"x": {"type": "from_workspace", "data": u[:10], "rate": 250},
                    "up": {"type": "rate_transition", "rate": 1000}},
         "wires": ["x -> up"]}
    assert np.array_equal(run_graph(g, 40)["up.out"], np.repeat(u[:10], 4))


def test_rate_transition_needs_its_rate():
    with pytest.raises(UserError, match="rate_transition needs rate:"):
        load_model(block_graph("rate_transition", {}, {"in": V}))
