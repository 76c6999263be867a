"""Math blocks: gain, sum, product, abs, min_max, compare_to_constant, logical_operator."""
import functools
import operator

import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

RNG = np.random.default_rng(20240601)
X = RNG.standard_normal((64, 3))
V = RNG.standard_normal(64)
W = RNG.standard_normal((64, 3)) + 2.0


def out(type_name, params, inputs):
    return run_block(type_name, params, inputs)["out"]


def refused(type_name, params, inputs) -> str:
    with pytest.raises(UserError) as info:
        load_model(block_graph(type_name, params, inputs))
    return str(info.value)


# ------------------------------------------------------------------------------ gain
def test_gain_scalar_vector_and_broadcast():
    assert np.array_equal(out("gain", {"gain": -2.5}, {"in": X}), -2.5 * X)
    k = np.array([1.0, -3.0, 0.5])
    assert np.array_equal(out("gain", {"gain": k.tolist()}, {"in": X}), k * X)
    y = out("gain", {"gain": k.tolist()}, {"in": V})          # a scalar input takes the gain's width
    assert y.shape == (64, 3) and np.array_equal(y, k * V[:, None])


def test_gain_refuses_an_input_that_fits_neither_a_scalar_nor_the_gain():
    message = refused("gain", {"gain": [1.0, 2.0, 3.0]}, {"in": np.zeros((4, 2))})
    assert "width 2 does not fit a gain of 3 entries" in message


# ------------------------------------------------------------------------------- sum
def test_sum_signs_and_broadcast():
    y = out("sum", {"signs": "+-+"}, {"in1": X, "in2": V, "in3": W})
    assert np.array_equal(y, X - V[:, None] + W)
    assert np.array_equal(out("sum", {"signs": "--"}, {"in1": X, "in2": W}), -X - W)


def test_sum_refuses_other_characters():
    message = refused("sum", {"signs": "+*"}, {"in1": V, "in2": V})
    assert "parameter 'signs' of sum" in message and "not a list of signs" in message


# --------------------------------------------------------------------------- product
def test_product_multiplies_and_divides_left_to_right():
    y = out("product", {"inputs": "*/*"}, {"in1": X, "in2": W, "in3": V})
    assert np.array_equal(y, X / W * V[:, None])
    y = out("product", {"inputs": 3}, {"in1": X, "in2": W, "in3": V})
    assert np.array_equal(y, X * W * V[:, None])
    assert np.array_equal(out("product", {"inputs": "/*"}, {"in1": W, "in2": X}), 1.0 / W * X)


def test_product_of_one_input_collapses_its_elements():
    y = out("product", {"inputs": 1}, {"in1": W})
    assert np.array_equal(y, [functools.reduce(operator.mul, row, 1.0) for row in W])
    y = out("product", {"inputs": "/"}, {"in1": W})            # successive inverses 1/u0/u1/u2
    assert np.array_equal(y, [functools.reduce(operator.truediv, row, 1.0) for row in W])
    assert np.array_equal(out("product", {"inputs": "/"}, {"in1": W[:, 0]}), 1.0 / W[:, 0])


def test_product_divides_by_zero_as_ieee():
    y = out("product", {"inputs": "*/"}, {"in1": np.array([1.0, -1.0, 0.0]), "in2": np.zeros(3)})
    assert y[0] == np.inf and y[1] == -np.inf and np.isnan(y[2])


@pytest.mark.parametrize("bad", ["*+", "", 0, 2.0])
def test_product_refuses_what_is_neither_a_count_nor_operators(bad):
    message = refused("product", {"inputs": bad}, {"in1": V, "in2": V})
    assert "parameter 'inputs' of product" in message and "neither a number of inputs" in message


# ------------------------------------------------------------------------------- abs
def test_abs():
    assert np.array_equal(out("abs", {}, {"in": X}), np.abs(X))


# --------------------------------------------------------------------------- min_max
def test_min_max_of_one_vector_reduces_across_its_elements():
    assert np.array_equal(out("min_max", {"function": "min"}, {"in1": X}), X.min(axis=1))
    assert np.array_equal(out("min_max", {"function": "max"}, {"in1": X}), X.max(axis=1))


def test_min_max_of_several_inputs_is_element_wise():
    y = out("min_max", {"function": "max", "inputs": 3}, {"in1": X, "in2": V, "in3": W - 2.0})
    assert np.array_equal(y, np.maximum.reduce([X, np.broadcast_to(V[:, None], X.shape), W - 2.0]))
    y = out("min_max", {"function": "min", "inputs": 2}, {"in1": X, "in2": W - 2.0})
    assert np.array_equal(y, np.minimum(X, W - 2.0))


def test_min_max_propagates_nan_like_numpy():
    a = np.array([1.0, np.nan, 3.0, 2.0])
    b = np.array([np.nan, 0.0, 1.0, 5.0])
    y = out("min_max", {"function": "max", "inputs": 2}, {"in1": a, "in2": b})
    np.testing.assert_array_equal(y, np.maximum(a, b))
    y = out("min_max", {"function": "min"}, {"in1": np.c_[a, b]})
    np.testing.assert_array_equal(y, np.c_[a, b].min(axis=1))


# --------------------------------------------------------------- compare_to_constant
OPERATORS = {"==": operator.eq, "!=": operator.ne, "<": operator.lt, "<=": operator.le,
             ">": operator.gt, ">=": operator.ge}


@pytest.mark.parametrize("op", list(OPERATORS))
def test_compare_to_constant_each_operator(op):
    u = np.round(X * 2) / 2                          # values that hit the constant exactly
    y = out("compare_to_constant", {"operator": op, "constant": 0.5}, {"in": u})
    assert y.dtype == np.bool_ and np.array_equal(y, OPERATORS[op](u, 0.5))


def test_compare_to_constant_takes_ints_and_bools():
    k = np.arange(-5, 6)
    y = out("compare_to_constant", {"operator": ">=", "constant": 2.5}, {"in": k})
    assert np.array_equal(y, k >= 2.5)
    flags = k > 0
    assert np.array_equal(out("compare_to_constant", {"operator": "==", "constant": 1.0}, {"in": flags}),
                          flags)


# ------------------------------------------------------------------ logical_operator
A, B, C = X > 0, W > 2.2, np.broadcast_to((V > 0)[:, None], X.shape).copy()
LOGIC = {"AND": lambda *u: np.logical_and.reduce(u),
         "OR": lambda *u: np.logical_or.reduce(u),
         "NAND": lambda *u: ~np.logical_and.reduce(u),
         "NOR": lambda *u: ~np.logical_or.reduce(u),
         "XOR": lambda *u: np.sum(u, axis=0) % 2 == 1}


@pytest.mark.parametrize("op", list(LOGIC))
def test_logical_operator_on_three_inputs(op):
    y = out("logical_operator", {"operator": op, "inputs": 3}, {"in1": A, "in2": B, "in3": C[:, :1]})
    assert y.dtype == np.bool_ and np.array_equal(y, LOGIC[op](A, B, C))


@pytest.mark.parametrize("op", list(LOGIC))
def test_logical_operator_on_one_input_reduces_across_its_elements(op):
    y = out("logical_operator", {"operator": op, "inputs": 1}, {"in1": A})
    assert np.array_equal(y, LOGIC[op](*A.T))


def test_logical_operator_reads_nonzero_as_true_in_any_dtype():
    u = np.array([0.0, -0.0, 1e-300, -2.0, np.nan])
    y = out("logical_operator", {"operator": "NOT", "inputs": 1}, {"in1": u})
    assert y.tolist() == [True, True, False, False, False]
    k = np.array([0, 3, -1, 0])
    y = out("logical_operator", {"operator": "OR", "inputs": 2}, {"in1": k, "in2": np.zeros(4, np.int64)})
    assert y.tolist() == [False, True, True, False]


def test_logical_not_takes_exactly_one_input():
    message = refused("logical_operator", {"operator": "NOT"}, {"in1": A, "in2": B})
    assert "parameter 'inputs' of logical_operator: NOT takes one input, not 2" in message
    assert "inputs: 1 with operator NOT" in message
