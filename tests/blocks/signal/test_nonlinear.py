"""Discontinuities and routing by value: saturation, dead_zone, relay, switch."""
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

RNG = np.random.default_rng(7)
X = RNG.standard_normal((80, 3))
V = RNG.standard_normal(80)


def out(type_name, params, inputs):
    return run_block(type_name, params, inputs)["out"]


def refused(type_name, params, inputs) -> str:
    with pytest.raises(UserError) as info:
        load_model(block_graph(type_name, params, inputs))
    return str(info.value)


# ------------------------------------------------------------------------ saturation
def test_saturation_is_numpy_clip_and_exact_at_the_limits():
    u = np.concatenate([V, [-0.5, 0.5, -0.5000000000000001, 0.5000000000000001]])
    y = out("saturation", {"lower": -0.5, "upper": 0.5}, {"in": u})
    assert np.array_equal(y, np.clip(u, -0.5, 0.5))
    assert y[-4:].tolist() == [-0.5, 0.5, -0.5, 0.5]


def test_saturation_vector_limits_per_element():
    lower, upper = [-1.0, 0.0, -0.2], [1.0, 0.1, -0.2]
    y = out("saturation", {"lower": lower, "upper": upper}, {"in": X})
    assert np.array_equal(y, np.clip(X, lower, upper))
    y = out("saturation", {"lower": lower, "upper": 2.0}, {"in": V})   # scalar input, vector limits
    assert y.shape == (80, 3) and np.array_equal(y, np.clip(V[:, None], lower, 2.0))


def test_saturation_refuses_lower_above_upper():
    message = refused("saturation", {"lower": 1.0, "upper": 0.5}, {"in": V})
    assert "parameter 'lower' of saturation: lower limit 1 is above the upper limit 0.5" in message
    message = refused("saturation", {"lower": [0.0, 2.0], "upper": [1.0, 1.0]}, {"in": X[:, :2]})
    assert "(element 1)" in message
    assert "2 upper limits but 3 lower" in refused("saturation", {"lower": [0, 0, 0], "upper": [1, 1]},
                                                  {"in": X})


# ------------------------------------------------------------------------- dead_zone
def test_dead_zone_against_its_definition():
    u = np.concatenate([X.ravel(), [-0.3, 0.6, -0.30000000000000004, 0.6000000000000001]])
    y = out("dead_zone", {"start": -0.3, "end": 0.6}, {"in": u})
    expect = np.where(u > 0.6, u - 0.6, np.where(u < -0.3, u + 0.3, 0.0))
    assert np.array_equal(y, expect)
    assert y[-4] == 0.0 and y[-3] == 0.0 and y[-2] < 0.0 and y[-1] > 0.0


def test_dead_zone_refuses_start_above_end():
    message = refused("dead_zone", {"start": 1.0, "end": -1.0}, {"in": V})
    assert "parameter 'start' of dead_zone" in message and "start ≤ end" in message


# ----------------------------------------------------------------------------- relay
def relay_reference(u, on_point, off_point, on_value, off_value):
    on, out_ = False, []
    for x in u:
        if x >= on_point:
            on = True
        elif x <= off_point:
            on = False
        out_.append(on_value if on else off_value)
    return np.array(out_)


def test_relay_hysteresis_sequence():
    u = np.array([0.0, 0.49, 0.5, 0.2, -0.49, -0.5, 0.0, 0.7, -0.6, 0.3])
    y = out("relay", {"on_point": 0.5, "off_point": -0.5, "on_value": 3.0, "off_value": -1.0}, {"in": u})
    #            starts off, between the points: stays off; ≥ 0.5: on; on until ≤ −0.5
    assert y.tolist() == [-1, -1, 3, 3, 3, -1, -1, 3, -1, -1]


def test_relay_on_random_input_and_each_element_has_its_own_state():
    params = {"on_point": 0.3, "off_point": -0.2, "on_value": 1.0, "off_value": 0.0}
    y = out("relay", params, {"in": X})
    for j in range(3):
        assert np.array_equal(y[:, j], relay_reference(X[:, j], 0.3, -0.2, 1.0, 0.0))


def test_relay_with_equal_points_is_a_threshold():
    u = np.array([-1.0, 0.0, 1.0, 0.0, -1e-9])
    y = out("relay", {"on_point": 0.0, "off_point": 0.0}, {"in": u})
    assert y.tolist() == [0, 1, 1, 1, 0]           # u ≥ 0 → on (checked before off)


def test_relay_refuses_on_point_below_off_point():
    message = refused("relay", {"on_point": -1.0, "off_point": 1.0}, {"in": V})
    assert "parameter 'on_point' of relay" in message and "on_point ≥ off_point = 1" in message


# ---------------------------------------------------------------------------- switch
@pytest.mark.parametrize("criteria, passes", [(">=", lambda c: c >= 0.25), (">", lambda c: c > 0.25),
                                              ("!=0", lambda c: c != 0)])
def test_switch_criteria(criteria, passes):
    control = np.round(V * 4) / 4                  # hits the threshold and zero exactly
    y = out("switch", {"criteria": criteria, "threshold": 0.25}, {"in1": X, "in2": control, "in3": -X})
    assert np.array_equal(y, np.where(passes(control)[:, None], X, -X))


def test_switch_element_wise_control_and_scalar_data():
    control = X > 0
    y = out("switch", {"criteria": "!=0"}, {"in1": V, "in2": control, "in3": np.zeros(80)})
    assert np.array_equal(y, np.where(control, V[:, None], 0.0))


def test_switch_routes_ints_and_bools_untouched():
    k = np.arange(80, dtype=np.int64) * (2 ** 55)
    y = out("switch", {}, {"in1": k, "in2": V, "in3": -k})
    assert y.dtype == np.int64 and np.array_equal(y, np.where(V >= 0, k, -k))
    y = out("switch", {"criteria": ">"}, {"in1": V > 0, "in2": V, "in3": V < 0})
    assert y.dtype == np.bool_ and np.array_equal(y, np.where(V > 0, V > 0, V < 0))


def test_switch_refuses_data_inputs_of_different_dtypes():
    message = refused("switch", {}, {"in1": V, "in2": V, "in3": np.arange(80)})
    assert "data inputs differ in dtype: in1 is float64, in3 is int64" in message
