"""fes_muscle (eq. 4–14, 24) against scipy.signal.dlsim of the recruitment computed from eq. 12
directly; the published model's instability is reported with its pole; the shipped stable
default keeps the published magnitude response."""
import numpy as np
import pytest
from scipy.signal import dlsim, freqz

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

FS = 20.0
# dlsim warns about the leading zeros the delay puts in the numerator; they are intended
pytestmark = pytest.mark.filterwarnings("ignore:Badly conditioned filter coefficients")
BETA = (2.41e-8, -0.0294, 0.0023, -6.98e-6, 1.56e-8)    # Table 2


def f_eq12(u, threshold=50.0, saturation=350.0):
    """Eq. 12 with the |u − 150|³ term, 0 below the threshold, held above the saturation."""
    v = np.minimum(u, saturation)
    f = BETA[0] * np.abs(v - 150.0) ** 3 + BETA[1] + BETA[2] * v + BETA[3] * v ** 2 + BETA[4] * v ** 3
    return np.where(u < threshold, 0.0, f)


def g_dlsim(w, b, a, d):
    """q⁻ᵈ(b0 + b1 q⁻¹ + …)/(1 + a1 q⁻¹ + …) as polynomials in z of one length, via dlsim."""
    num = np.concatenate([np.zeros(d), b])
    den = np.concatenate([[1.0], a])
    n = max(len(num), len(den))
    num, den = np.pad(num, (0, n - len(num))), np.pad(den, (0, n - len(den)))
    _, y = dlsim((num, den, 1.0 / FS), w)
    return y[:, 0]


PULSES = np.concatenate([np.linspace(0, 350, 60), np.linspace(350, 0, 60),          # the TR ramp
                         np.random.default_rng(4).uniform(-20, 450, 80)])             # and beyond


@pytest.mark.parametrize("params", [
    {},
    {"b": [0.1, 0.05], "a": [-0.9, 0.2], "delay": 2, "threshold": 10.0},
    {"b": [0.3], "a": [-0.5], "delay": 0, "saturation": 300.0},
])
def test_matches_dlsim_of_the_recruitment(params):
    out = run_block("fes_muscle", params, {"in": PULSES}, rate=FS)
    b = params.get("b", [0.0905777])
    a = params.get("a", [-1.0117533, 0.0959906])
    w = f_eq12(PULSES, params.get("threshold", 50.0), params.get("saturation", 350.0))
    np.testing.assert_allclose(out["out"], g_dlsim(w, b, a, params.get("delay", 1)), rtol=0, atol=1e-12)


def test_no_torque_below_threshold_and_never_negative():
    u = np.linspace(0, 49.9, 40)
    out = run_block("fes_muscle", {}, {"in": u}, rate=FS)
    assert np.all(out["out"] == 0.0)
    out = run_block("fes_muscle", {}, {"in": PULSES}, rate=FS)
    assert out["out"].min() >= 0.0
    assert f_eq12(np.array([350.0]))[0] == pytest.approx(0.78, abs=0.01)     # digest: f(350) ≈ 0.78


def test_the_published_model_is_refused_with_its_pole():
    g = block_graph("fes_muscle", {"a": [-1.21, 0.117], "b": [0.1, 0.0]}, {"in": PULSES}, rate=FS)
    with pytest.raises(UserError) as err:
        load_model(g)
    text = err.value.render()
    assert "unstable" in text and "1.10402" in text and "dut" in text and "Table 2" in text


def test_allow_unstable_simulates_the_published_model():
    params = {"a": [-1.21, 0.117], "b": [0.1, 0.0], "allow_unstable": True}
    u = np.full(100, 200.0)
    out = run_block("fes_muscle", params, {"in": u}, rate=FS)["out"]
    np.testing.assert_allclose(out, g_dlsim(f_eq12(u), [0.1, 0.0], [-1.21, 0.117], 1), rtol=1e-12)
    assert abs(out[-1]) > 1e3                      # it diverges: why the default is not this one


def test_stable_default_keeps_the_published_magnitude_response():
    # the default reflects the unstable pole p → 1/p and scales b0 by 1/|p|
    p_unstable, p_stable = np.sort(np.abs(np.roots([1.0, -1.21, 0.117])))[::-1]
    a1, a2 = -(1 / p_unstable + p_stable), p_stable / p_unstable
    np.testing.assert_allclose([-1.0117533, 0.0959906, 0.0905777], [a1, a2, 0.1 / p_unstable], atol=1e-7)
    w, h_pub = freqz([0.0, 0.1, 0.0], [1.0, -1.21, 0.117], worN=512)
    _, h_new = freqz([0.0, 0.0905777], [1.0, -1.0117533, 0.0959906], worN=w)
    np.testing.assert_allclose(np.abs(h_new), np.abs(h_pub), rtol=2e-6)
    assert np.all(np.abs(np.roots([1.0, -1.0117533, 0.0959906])) < 1.0)


def test_force_length_velocity_factor():
    rng = np.random.default_rng(7)
    theta, omega = rng.uniform(-1, 1, 200), rng.uniform(-8, 8, 200)
    u = rng.uniform(0, 350, 200)
    params = {"flv": "hill", "optimal_angle": 0.3, "flv_width": 0.8, "v_max": 5.0, "curvature": 0.3,
              "eccentric": 1.6}
    out = run_block("fes_muscle", params, {"in": u, "angle": theta, "velocity": omega}, rate=FS)
    plain = g_dlsim(f_eq12(u), [0.0905777], [-1.0117533, 0.0959906], 1)
    v = -omega                                     # FES pulls towards −θ: it shortens when θ' < 0
    fl = np.exp(-((theta - 0.3) / 0.8) ** 2)
    vc = np.maximum(v, -5.0)
    fv = np.where(v >= 0, np.maximum((1 - v / 5.0) / (1 + v / (0.3 * 5.0)), 0.0),
                  1.6 - 0.6 * (1 + vc / 5.0) / (1 - vc / (0.3 * 5.0)))
    np.testing.assert_allclose(out["out"], plain * fl * fv, rtol=1e-12, atol=1e-15)
    assert fv[np.argmin(np.abs(v))] == pytest.approx(1.0, abs=0.05)


def test_reset_returns_the_muscle_to_rest():
    u = np.random.default_rng(3).uniform(100, 350, 120)
    reset = np.zeros(120, dtype=bool)
    reset[60] = True
    out = run_block("fes_muscle", {"external_reset": "level"}, {"in": u, "reset": reset}, rate=FS)["out"]
    fresh = g_dlsim(f_eq12(u[60:]), [0.0905777], [-1.0117533, 0.0959906], 1)
    np.testing.assert_allclose(out[60:], fresh, rtol=0, atol=1e-13)


@pytest.mark.parametrize("params, needle", [
    ({"threshold": 400.0}, "threshold"),
    ({"beta": [1.0, 2.0]}, "beta"),
    ({"beta": [0.0, 1.0, -0.001, 0.0, 0.0]}, "not increasing"),
    ({"beta": [0.0, -0.5, 0.001, 0.0, 0.0]}, "negative"),
    ({"a": [0.0, -1.0]}, "pole at z = "),
])
def test_bad_parameters_are_named(params, needle):
    with pytest.raises(UserError) as err:
        load_model(block_graph("fes_muscle", params, {"in": PULSES}, rate=FS))
    assert needle in err.value.render() and "fes_muscle" in err.value.render()
