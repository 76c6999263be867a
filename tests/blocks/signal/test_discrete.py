"""Discrete dynamics: unit_delay, discrete_integrator, discrete_transfer_fcn,
discrete_state_space, moving_average, moving_rms."""
import numpy as np
import pytest
from scipy.signal import dlsim, lfilter

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block, run_graph

FS = 1000.0
T = 1.0 / FS
RNG = np.random.default_rng(99)
X = RNG.standard_normal((300, 2))
V = RNG.standard_normal(300)


def out(type_name, params, inputs, **kwargs):
    return run_block(type_name, params, inputs, rate=FS, **kwargs)["out"]


def refused(type_name, params, inputs) -> str:
    with pytest.raises(UserError) as info:
        load_model(block_graph(type_name, params, inputs, rate=FS))
    return str(info.value)


def loop(block: dict) -> dict:
    """r = 1 → sum(+−) → block → back to the sum: needs a block without feedthrough."""
    return {"graph": "loop", "rate": FS,
            "blocks": {"r": {"type": "constant", "value": 1.0}, "e": {"type": "sum", "signs": "+-"},
                       "dut": block},
            "wires": ["r -> e.in1", "e -> dut -> e.in2"]}


# ------------------------------------------------------------------------ unit_delay
def test_unit_delay_shifts_by_one_sample_from_its_initial_value():
    y = out("unit_delay", {"initial": [5.0, -5.0]}, {"in": X})
    assert np.array_equal(y, np.vstack([[5.0, -5.0], X[:-1]]))
    assert np.array_equal(out("unit_delay", {}, {"in": V}), np.r_[0.0, V[:-1]])


def test_delay_shifts_by_n_samples():
    y = out("delay", {"length": 4, "initial": [5.0, -5.0]}, {"in": X})
    assert np.array_equal(y, np.vstack([[[5.0, -5.0]] * 4, X[:-4]]))


# --------------------------------------------------------------- discrete_integrator
@pytest.mark.parametrize("method", ["forward_euler", "backward_euler", "trapezoidal"])
def test_integrator_of_a_constant_against_the_closed_form(method):
    k = np.arange(300)
    y = out("discrete_integrator", {"gain": 2.0, "initial": 0.5, "method": method}, {"in": np.full(300, 3.0)})
    # y(0) = IC and each step adds K·T·c (forward: u(k−1), backward: u(k), trapezoid: their mean)
    np.testing.assert_allclose(y, 0.5 + 2.0 * T * 3.0 * k, rtol=1e-13, atol=1e-15)
    assert y[0] == 0.5


def test_integrator_methods_against_cumulative_sums():
    u, K, ic = V, 1.5, -0.25
    c = np.cumsum(u)
    fe = ic + K * T * np.r_[0.0, c[:-1]]                         # Σ_{i<k} u(i)
    be = ic + K * T * np.r_[0.0, c[1:] - u[0]]                    # Σ_{0<i≤k} u(i)
    tr = ic + K * T * np.r_[0.0, (c[1:] + c[:-1] - u[0]) / 2]     # Σ_{0<i≤k} (u(i) + u(i−1))/2
    for method, expect in (("forward_euler", fe), ("backward_euler", be), ("trapezoidal", tr)):
        y = out("discrete_integrator", {"gain": K, "initial": ic, "method": method}, {"in": u})
        np.testing.assert_allclose(y, expect, rtol=1e-12, atol=1e-14, err_msg=method)


def test_integrator_of_a_cosine_is_the_sine_with_the_trapezoid_error():
    w = 2 * np.pi * 5.0
    k = np.arange(1000)
    y = out("discrete_integrator", {"gain": w, "method": "trapezoidal"}, {"in": np.cos(w * k * T)})
    # trapezoidal rule: |error| ≤ (T²/12)·max|f''|·t·K, here f = cos(w t), K = w
    bound = T ** 2 / 12 * w ** 2 * w * k[-1] * T
    assert np.max(np.abs(y - np.sin(w * k * T))) < bound


def test_integrator_limits_clip_the_output_and_do_not_wind_up():
    u = np.r_[np.full(100, 10.0), np.full(100, -10.0)]
    params = {"upper": 0.5, "lower": -0.2, "initial": 0.9}      # the initial value is clipped too
    for method in ("forward_euler", "backward_euler", "trapezoidal"):
        y = out("discrete_integrator", {**params, "method": method}, {"in": u})
        assert y[0] == 0.5 and y.max() == 0.5 and y.min() == -0.2
        # the state follows the clipped output: it leaves the upper limit as soon as u turns
        assert y[101] < 0.5 and y[103] < y[102]
        assert np.all(y[-20:] == -0.2)


def test_integrator_limits_against_simulinks_step_equations():
    u, K, lo, hi = 50 * V, 1.0, -0.05, 0.08
    y = out("discrete_integrator", {"gain": K, "method": "trapezoidal", "lower": lo, "upper": hi},
            {"in": u})
    x, expect = 0.0, []
    for k, uk in enumerate(u):
        yk = x if k == 0 else min(max(x + K * T / 2 * uk, lo), hi)
        x = yk + K * T / 2 * uk
        expect.append(yk)
    assert np.array_equal(y, expect)


def test_forward_euler_breaks_a_feedback_loop_and_backward_euler_does_not():
    # x(k+1) = x(k) + T·(1 − x(k))  ⇒  x(k) = 1 − (1 − T)^k
    y = run_graph(loop({"type": "discrete_integrator", "method": "forward_euler"}), 500)["dut.out"]
    np.testing.assert_allclose(y, 1 - (1 - T) ** np.arange(500), rtol=1e-12)
    with pytest.raises(UserError, match="algebraic loop"):
        load_model(loop({"type": "discrete_integrator", "method": "backward_euler"}))


def test_integrator_refuses_lower_above_upper():
    message = refused("discrete_integrator", {"lower": 1.0, "upper": 0.0}, {"in": V})
    assert "parameter 'lower' of discrete_integrator" in message and "lower ≤ upper = 0" in message


# -------------------------------------------------------------- discrete_transfer_fcn
FILTERS = [([0.2, 0.3, 0.1], [1.3, -0.5, 0.2]),           # den[0] ≠ 1: normalised
           ([1.0, 2.0], [2.0, 0.3, -0.1, 0.05]),           # num shorter than den
           ([0.5, 0.25, 0.125, 0.1], [1.0]),               # FIR
           ([3.0], [2.0]),                                  # a gain
           ([0.0, 0.1, 0.05], [1.0, -0.9, 0.2])]            # strictly proper: no feedthrough


@pytest.mark.parametrize("num, den", FILTERS)
def test_transfer_fcn_is_lfilter_bit_for_bit(num, den):
    y = out("discrete_transfer_fcn", {"num": num, "den": den}, {"in": X})
    assert np.array_equal(y, lfilter(num, den, X, axis=0))


@pytest.mark.parametrize("num, den", [f for f in FILTERS if len(f[1]) > 1])
def test_transfer_fcn_is_lfilter_with_its_state_carried_frame_to_frame(num, den):
    # lfilter on frames of 7 with zi carried: the block's delays are lfilter's zi, exactly
    n = max(len(num), len(den)) - 1
    zi, parts = np.zeros(n), []
    for frame in np.array_split(V, range(7, 300, 7)):
        yf, zi = lfilter(num, den, frame, zi=zi)
        parts.append(yf)
    y = run_block("discrete_transfer_fcn", {"num": num, "den": den}, {"in": V}, frame=7)["out"]
    assert np.array_equal(y, np.concatenate(parts))


def test_transfer_fcn_without_feedthrough_breaks_a_loop():
    # y(k) = 0.5·e(k−1), e = 1 − y  ⇒  y(k) = (1 − (−0.5)^k) / 3
    y = run_graph(loop({"type": "discrete_transfer_fcn", "num": [0.0, 0.5], "den": [1.0]}), 50)["dut.out"]
    np.testing.assert_allclose(y, (1 - (-0.5) ** np.arange(50)) / 3, rtol=1e-14, atol=1e-16)
    with pytest.raises(UserError, match="algebraic loop"):
        load_model(loop({"type": "discrete_transfer_fcn", "num": [0.1, 0.5], "den": [1.0]}))


def test_transfer_fcn_refuses_a_zero_leading_denominator_and_unstable_poles():
    message = refused("discrete_transfer_fcn", {"num": [1.0], "den": [0.0, 1.0]}, {"in": V})
    assert "parameter 'den' of discrete_transfer_fcn" in message and "den[0] is 0" in message
    message = refused("discrete_transfer_fcn", {"num": [1.0], "den": [1.0, -1.5]}, {"in": V})
    assert "unstable: pole at z = 1.5 (|z| = 1.5)" in message
    assert "all poles inside the unit circle" in message
    # a complex pair at radius 1.1 (den = 1 − 2r·cos θ z⁻¹ + r² z⁻²)
    r, th = 1.1, 0.4
    message = refused("discrete_transfer_fcn", {"num": [1.0], "den": [1.0, -2 * r * np.cos(th), r * r]},
                      {"in": V})
    assert "unstable: pole at z = 1.01" in message and "|z| = 1.1)" in message
    assert "|z| = 1)" in refused("discrete_transfer_fcn", {"num": [1.0], "den": [1.0, -1.0]}, {"in": V})


# --------------------------------------------------------------- discrete_state_space
A = [[0.9, 0.2, 0.0], [-0.1, 0.7, 0.1], [0.0, 0.05, 0.5]]
B = [[1.0, 0.0], [0.0, 0.5], [0.2, 0.1]]
C = [[1.0, 0.0, -1.0], [0.3, 0.3, 0.3]]
D = [[0.0, 0.1], [0.0, 0.0]]


def test_state_space_against_dlsim():
    x0 = [0.5, -0.2, 1.0]
    y = out("discrete_state_space", {"a": A, "b": B, "c": C, "d": D, "x0": x0}, {"in": X})
    _, expect, _ = dlsim((np.array(A), np.array(B), np.array(C), np.array(D), T), X, x0=x0)
    np.testing.assert_allclose(y, expect, rtol=1e-12, atol=1e-12)


def test_state_space_siso_with_flat_columns_and_default_d():
    y = out("discrete_state_space", {"a": [[0.5, 0.1], [0.0, 0.3]], "b": [1.0, 2.0], "c": [[1.0, 1.0]]},
            {"in": V})
    _, expect, _ = dlsim(([[0.5, 0.1], [0.0, 0.3]], [[1.0], [2.0]], [[1.0, 1.0]], [[0.0]], T), V)
    np.testing.assert_allclose(y, expect[:, 0], rtol=1e-12, atol=1e-12)


def test_state_space_feedthrough_follows_d():
    block = {"type": "discrete_state_space", "a": [[0.5]], "b": [[1.0]], "c": [[0.25]]}
    y = run_graph(loop(block), 100)["dut.out"]
    # x(k+1) = 0.5·x + (1 − 0.25·x) = 0.25·x + 1 ⇒ x → 4/3, y → 1/3
    x, expect = 0.0, []
    for _ in range(100):
        expect.append(0.25 * x)
        x = 0.5 * x + (1.0 - 0.25 * x)
    np.testing.assert_allclose(y, expect, rtol=1e-14)
    with pytest.raises(UserError, match="algebraic loop"):
        load_model(loop({**block, "d": [[0.1]]}))


def test_state_space_refuses_shapes_that_do_not_fit():
    ok = {"a": A, "b": B, "c": C, "d": D}
    cases = [({"a": [[0.5, 0.1]]}, "parameter 'a'", "A is 1×2, not square"),
             ({"b": [[1.0, 0.0]]}, "parameter 'b'", "B is 1×2 but A has 3 states"),
             ({"c": [[1.0, 0.0]]}, "parameter 'c'", "C is 1×2 but A has 3 states"),
             ({"d": [[1.0]]}, "parameter 'd'", "D is 1×1 but C has 2 rows and B has 2 columns"),
             ({"x0": [1.0, 2.0]}, "parameter 'x0'", "2 initial states for 3 states")]
    for change, param, why in cases:
        message = refused("discrete_state_space", {**ok, **change}, {"in": X})
        assert f"{param} of discrete_state_space" in message and why in message, message
    message = refused("discrete_state_space", ok, {"in": X[:, :1]})
    assert "width 1 does not fit B with 2 column(s)" in message


def test_state_space_refuses_an_eigenvalue_outside_the_unit_circle():
    message = refused("discrete_state_space", {"a": [[1.2, 0.0], [0.0, 0.5]], "b": [1.0, 1.0], "c": [[1.0, 1.0]]},
                      {"in": V})
    assert "parameter 'a' of discrete_state_space: unstable: eigenvalue at z = 1.2 (|z| = 1.2)" in message
    assert "all eigenvalues inside the unit circle" in message


# ----------------------------------------------------------- moving_average, moving_rms
@pytest.mark.parametrize("window", [1, 5, 64])
def test_moving_average_is_a_convolution_with_zero_initial_conditions(window):
    y = out("moving_average", {"window": window}, {"in": X})
    expect = np.stack([np.convolve(X[:, j], np.ones(window))[:300] / window for j in range(2)], axis=1)
    np.testing.assert_allclose(y, expect, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("window", [1, 7, 50])
def test_moving_rms_against_numpy(window):
    y = out("moving_rms", {"window": window}, {"in": V})
    padded = np.r_[np.zeros(window - 1), V]
    expect = [np.sqrt(np.mean(padded[k:k + window] ** 2)) for k in range(300)]
    np.testing.assert_allclose(y, expect, rtol=1e-12, atol=1e-14)


def test_moving_windows_forget_large_values_exactly():
    # a running sum would keep rounding error from the 1e12s; the window sum is exact again
    u = np.r_[np.full(100, 1e12) + V[:100], np.ones(200)]
    assert np.all(out("moving_average", {"window": 49}, {"in": u})[149:] == 1.0)
    assert np.all(out("moving_rms", {"window": 49}, {"in": u})[149:] == 1.0)
