"""ilc_p and ilc_newton: one trial-boundary update against a direct numpy/scipy computation
(sosfiltfilt; the dense lifted Jacobian), convergence on the nominal elbow (P-type) and on the
Hammerstein FES plant (Newton), robustness to ±30% plant errors, and the refused designs."""
import numpy as np
import pytest
from scipy.linalg import solve_triangular, toeplitz
from scipy.signal import butter, cont2discrete, dlsim, lfilter, sosfiltfilt

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block, run_graph

from tests.reach.plants import (ELBOW, FES_GAIN, MUSCLE, elbow_p_graph, fes_newton_graph,
                                first_below_2_degrees, per_trial, slower_muscle)

BETA = (2.41e-8, -0.0294, 0.0023, -6.98e-6, 1.56e-8)


# ------------------------------------------------------------------ one update, exactly
def test_p_update_is_u_plus_l_e_shifted_then_q_then_limits():
    n, shift, gain = 200, 5, 0.7
    e = np.random.default_rng(1).standard_normal(3 * n)
    params = {"gain": gain, "shift": shift, "trial_length": 0.2, "q_cutoff": 30.0, "q_order": 3,
              "lower": -1.5, "upper": 2.0, "markov": [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]}
    u = run_block("ilc_p", params, {"error": e}, rate=1000.0)["out"]
    sos = butter(3, 30.0, fs=1000.0, output="sos")
    expect = np.zeros(n)
    for j in range(3):
        np.testing.assert_allclose(u[j * n:(j + 1) * n], expect, rtol=0, atol=1e-12)
        ej = e[j * n:(j + 1) * n]
        shifted = np.concatenate([ej[shift:], np.zeros(shift)])
        expect = np.clip(sosfiltfilt(sos, expect + gain * shifted, padtype=None), -1.5, 2.0)


def fes_markov(n, fs=20.0, b=MUSCLE["b"], a=MUSCLE["a"], d=1, m=0.02, bb=0.03, k=0.03, gain=FES_GAIN):
    """Markov parameters of muscle G(q⁻¹) then the held joint, independently: lfilter + dlsim."""
    pulse = np.zeros(n)
    pulse[0] = 1.0
    y = lfilter(np.concatenate([np.zeros(d), b]), np.concatenate([[1.0], a]), pulse)
    sys = cont2discrete((np.array([[0, 1], [-k / m, -bb / m]]), np.array([[0], [gain / m]]),
                         np.array([[1.0, 0.0]]), [[0.0]]), 1 / fs, method="zoh")
    return dlsim(sys, y)[1][:, 0]


def slope(u, th=50.0, sat=350.0):
    """f'(u) of eq. 12; below the threshold the secant to (u_th, f(u_th)); above, f'(u_sat)."""
    v = np.clip(u, th, sat)
    d = 3 * BETA[0] * np.abs(v - 150) * (v - 150) + BETA[2] + 2 * BETA[3] * v + 3 * BETA[4] * v ** 2
    f_th = BETA[0] * abs(th - 150) ** 3 + BETA[1] + BETA[2] * th + BETA[3] * th ** 2 + BETA[4] * th ** 3
    return np.where(u < th, f_th / np.maximum(th - u, 1e-300), d)


def test_newton_update_matches_the_dense_lifted_jacobian():
    n = 200                                           # 10 s at 20 Hz
    t = np.arange(n) / 20.0
    e = 0.8 * np.sin(np.pi * t / 10.0) ** 2 + 0.05 * np.sin(2 * np.pi * 0.4 * t)   # a smooth error
    e = np.tile(e, 3) * np.repeat([1.0, 0.3, -0.2], n)
    u = run_block("ilc_newton", {"model_gain": FES_GAIN}, {"error": e}, rate=20.0)["out"]
    h = fes_markov(n)
    r = int(np.argmax(np.abs(h) > 1e-12 * np.abs(h).max()))
    assert r == 2                                     # d = 1 in the muscle, one more in the joint
    expect = np.zeros(n)
    for j in range(3):
        np.testing.assert_allclose(u[j * n:(j + 1) * n], expect, rtol=1e-9, atol=1e-8)
        ej = e[j * n:(j + 1) * n]
        jac = toeplitz(h[r:], np.zeros(n - r)) * slope(expect[:n - r])[None, :]   # T(h)·diag(f')
        du = solve_triangular(jac, ej[r:], lower=True)
        expect = expect.copy()
        expect[:n - r] = np.clip(expect[:n - r] + du, 0.0, 350.0)


# ---------------------------------------------------------------------- convergence
def test_p_type_converges_monotonically_on_the_nominal_elbow():
    rms = per_trial(run_graph(elbow_p_graph(trials=10), 100_000, taps=["metrics.rms", "metrics.done"]))
    print("\nP-type ILC, nominal elbow (eq. 21): RMS per trial [°]:", " ".join(f"{v:.2f}" for v in rms))
    assert np.all(np.diff(rms) < 0), "the RMS error must fall at every trial"
    assert rms[-1] < 2.0 and np.argmax(rms < 2.0) + 1 <= 10


def test_newton_converges_within_four_trials_on_the_fes_plant():
    rms = per_trial(run_graph(fes_newton_graph(trials=6), 60_000, taps=["metrics.rms", "metrics.done"]))
    print("\nNewton ILC, Hammerstein FES elbow: RMS per trial [°]:", " ".join(f"{v:.2f}" for v in rms))
    assert np.any(rms[:4] < 2.0), f"not below 2° within 4 trials: {rms[:4]}"
    assert np.all(np.diff(rms[:3]) < 0)


ROBUST_P = [("inertia", ELBOW["inertia"]), ("damping", ELBOW["damping"]),
            ("stiffness", ELBOW["stiffness"]), ("gravity_gain", ELBOW["gravity_gain"]), ("b_p", 1.0)]
ROBUST_NEWTON = [("inertia", ELBOW["inertia"]), ("damping", ELBOW["damping"]),
                 ("stiffness", ELBOW["stiffness"]), ("gravity_gain", ELBOW["gravity_gain"]),
                 ("b_p", FES_GAIN), ("muscle b0", None), ("muscle time constant", None),
                 ("recruitment f", None), ("threshold", 50.0)]


def newton_case(name, base, scale):
    if name == "muscle b0":
        return {}, {"b": [MUSCLE["b"][0] * scale]}
    if name == "muscle time constant":
        return {}, slower_muscle(scale)
    if name == "recruitment f":
        return {}, {"beta": [b * scale for b in BETA]}
    if name == "threshold":
        return {}, {"threshold": base * scale}
    return {name: base * scale}, {}


def test_both_ilcs_converge_with_every_plant_parameter_off_by_30_percent():
    rows, failures = [], []
    for name, base in ROBUST_P:
        for scale in (0.7, 1.3):
            plant = {name: base * scale}
            rms = per_trial(run_graph(elbow_p_graph(plant, trials=15), 150_000,
                                      taps=["metrics.rms", "metrics.done"]))
            hit = first_below_2_degrees(rms)
            rows.append(("ilc_p", f"{name} ×{scale}", rms, hit))
            if hit is None or not np.all(np.diff(rms) < 1e-9):
                failures.append(rows[-1])
    for name, base in ROBUST_NEWTON:
        for scale in (0.7, 1.3):
            plant, muscle = newton_case(name, base, scale)
            rms = per_trial(run_graph(fes_newton_graph(plant, muscle, trials=10), 100_000,
                                      taps=["metrics.rms", "metrics.done"]))
            hit = first_below_2_degrees(rms)
            rows.append(("ilc_newton", f"{name} ×{scale}", rms, hit))
            if hit is None:
                failures.append(rows[-1])
    print("\nRobustness: the plant off by ±30% from what the ILC assumes (RMS error per trial, °)")
    print(f"{'ILC':<11} {'plant parameter':<30} {'trials to < 2°':>14}  RMS per trial")
    for ilc, case, rms, hit in rows:
        print(f"{ilc:<11} {case:<30} {str(hit) if hit else 'no':>14}  " + " ".join(f"{v:.2f}" for v in rms[:10]))
    assert not failures, f"did not converge below 2°: {[(f[0], f[1]) for f in failures]}"


# ---------------------------------------------------------------------- bad designs
def test_a_gain_that_cannot_converge_is_refused_with_its_values():
    # h_1 = CB of the nominal elbow at 1 kHz: Ts²/(2M) to first order = 2.5e-5
    g = elbow_p_graph(ilc={"gain": 1e5, "shift": 1, "q_cutoff": 0.0})
    with pytest.raises(UserError) as err:
        load_model(g)
    text = err.value.render()
    assert "cannot converge" in text and "|1 − L·h_δ|" in text and "ilc" in text and "100000" in text
    assert "0 < L <" in text


def test_a_shift_below_the_relative_degree_is_refused():
    with pytest.raises(UserError) as err:
        load_model(elbow_p_graph(ilc={"shift": 0}))
    assert "relative degree 1" in err.value.render()


@pytest.mark.parametrize("block, params, needle", [
    ("ilc_p", {"gain": 1.0, "trial_length": 0.0105}, "10.5 samples, not a whole number"),
    ("ilc_newton", {"trial_length": 10.01}, "not a whole number"),
    ("ilc_p", {"gain": 1.0, "lower": 1.0, "upper": 0.0}, "inverted"),
    ("ilc_newton", {"markov": np.zeros(10)}, "no response"),
    ("ilc_newton", {"markov": np.array([0.0, 1.0, 5.0])}, "grows"),
    ("ilc_newton", {"a": [-1.21, 0.117]}, "unstable: pole at z = 1.10402"),
])
def test_bad_ilc_parameters_are_named(block, params, needle):
    rate = 20.0 if block == "ilc_newton" else 1000.0
    g = block_graph(block, params, {"error": np.zeros(10)}, rate=rate)
    with pytest.raises(UserError) as err:
        load_model(g)
    text = err.value.render()
    assert needle in text and block in text and "dut" in text
