"""joint (eq. 1, 2, 21, 25) against scipy.signal.dlsim of the ZOH model (cont2discrete) and
against scipy.integrate.solve_ivp of the continuous equation, torques held over each sample."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete, dlsim

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

FS = 1000.0
N = 3000
RNG = np.random.default_rng(21)
TAU_P = np.repeat(RNG.uniform(0.0, 0.06, N // 50), 50)
TAU_F = np.repeat(RNG.uniform(0.0, 0.03, N // 30), 30)


def dlsim_joint(m, b, k, g, tau, bp=1.0, bf=1.0, x0=(0.0, 0.0)):
    """M θ'' + B θ' + (K + g) θ = bp·τ_p − bf·τ_FES, ZOH at FS, via cont2discrete and dlsim."""
    a = np.array([[0.0, 1.0], [-(k + g) / m, -b / m]])
    bb = np.array([[0.0, 0.0], [bp / m, -bf / m]])
    c, d = np.eye(2), np.zeros((2, 2))
    sys = cont2discrete((a, bb, c, d), 1.0 / FS, method="zoh")
    _, y, _ = dlsim(sys, tau, x0=np.asarray(x0))
    return y


def ivp_joint(m, b, k, g, tau_net, sin=False, x0=(0.0, 0.0)):
    """The continuous equation integrated sample by sample with the torque held (rtol 1e-12)."""
    x = np.asarray(x0, dtype=float)
    out = np.zeros((len(tau_net), 2))
    for i, tau in enumerate(tau_net):
        out[i] = x
        grav = (lambda th: g * np.sin(th)) if sin else (lambda th: g * th)
        sol = solve_ivp(lambda t, s: [s[1], (tau - b * s[1] - k * s[0] - grav(s[0])) / m],
                        (0.0, 1.0 / FS), x, method="DOP853", rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
    return out


def test_elbow_default_matches_dlsim_and_solve_ivp():
    out = run_block("joint", {}, {"tau_p": TAU_P, "tau_fes": TAU_F}, rate=FS)
    ref = dlsim_joint(0.02, 0.03, 0.01, 0.02, np.stack([TAU_P, TAU_F], axis=1))
    np.testing.assert_allclose(out["angle"], ref[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["velocity"], ref[:, 1], rtol=0, atol=1e-11)
    ivp = ivp_joint(0.02, 0.03, 0.01, 0.02, TAU_P - TAU_F)
    np.testing.assert_allclose(out["angle"], ivp[:, 0], rtol=0, atol=1e-9)


def test_signs_of_eq1_pam_positive_fes_negative():
    z = np.zeros(500)
    up = run_block("joint", {}, {"tau_p": np.full(500, 0.01), "tau_fes": z}, rate=FS)["angle"]
    down = run_block("joint", {}, {"tau_p": z, "tau_fes": np.full(500, 0.01)}, rate=FS)["angle"]
    assert up[-1] > 0 and down[-1] < 0 and up[-1] == pytest.approx(-down[-1], rel=1e-12)


def test_eq25_row_is_reachable():
    # eq. 25 prints [[0, 1], [−0.48, −1.5]]: (K + g)/M = 0.48 with M = 0.02, B = 0.03
    out = run_block("joint", {"stiffness": 0.0096, "gravity_gain": 0.0, "b_p": 0.5},
                    {"tau_p": TAU_P, "tau_fes": TAU_F}, rate=FS)
    a = np.array([[0.0, 1.0], [-0.48, -1.5]])
    sys = cont2discrete((a, np.array([[0.0], [0.5 / 0.02]]), np.array([[1.0, 0.0]]), [[0.0]]), 1 / FS)
    bf = cont2discrete((a, np.array([[0.0], [-1.0 / 0.02]]), np.array([[1.0, 0.0]]), [[0.0]]), 1 / FS)
    ref = dlsim(sys, TAU_P)[1][:, 0] + dlsim(bf, TAU_F)[1][:, 0]
    np.testing.assert_allclose(out["angle"], ref, rtol=0, atol=1e-12)


def test_sin_gravity_matches_solve_ivp():
    x0 = (0.3, -0.2)
    params = {"inertia": 0.03, "damping": 0.01, "stiffness": 0.005, "gravity": "sin", "gravity_gain": 0.02,
              "initial": x0[0], "initial_velocity": x0[1]}
    out = run_block("joint", params, {"tau_p": TAU_P, "tau_fes": TAU_F}, rate=FS)
    ivp = ivp_joint(0.03, 0.01, 0.005, 0.02, TAU_P - TAU_F, sin=True, x0=x0)
    np.testing.assert_allclose(out["angle"], ivp[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out["velocity"], ivp[:, 1], rtol=0, atol=1e-8)


def test_rupert5_has_the_b_and_k_of_eq2():
    m, g = [0.05, 0.02, 0.02, 0.01, 0.01], [0.03, 0.0, 0.02, 0.0, 0.005]
    tau = RNG.uniform(0, 0.04, (N, 5))
    out = run_block("joint", {"preset": "rupert5", "inertia": m, "gravity_gain": g},
                    {"tau_p": tau, "tau_fes": np.zeros((N, 5))}, rate=FS)
    b_eq2, k_eq2 = [0.01, 0.015, 0.03, 0.02, 0.02], [0.005, 0.02, 0.01, 0.005, 0.01]
    for j in range(5):
        ref = dlsim_joint(m[j], b_eq2[j], k_eq2[j], g[j], np.stack([tau[:, j], np.zeros(N)], axis=1))
        np.testing.assert_allclose(out["angle"][:, j], ref[:, 0], rtol=0, atol=1e-11)


def test_reset_returns_to_the_initial_state():
    reset = np.zeros(N, dtype=bool)
    reset[[0, 1000, 2000]] = True
    out = run_block("joint", {"external_reset": "level", "initial": 0.1},
                    {"tau_p": TAU_P, "tau_fes": TAU_F, "reset": reset}, rate=FS)["angle"]
    for start in (1000, 2000):
        seg = slice(start, start + 1000)
        ref = dlsim_joint(0.02, 0.03, 0.01, 0.02, np.stack([TAU_P[seg], TAU_F[seg]], axis=1), x0=(0.1, 0.0))
        np.testing.assert_allclose(out[seg], ref[:, 0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("params, needle", [
    ({"inertia": -0.02}, "-0.02 kg·m² is out of range"),
    ({"stiffness": -0.01}, "-0.01 N·m/rad is out of range"),
    ({"damping": [0.1, 0.2], "inertia": [1.0, 2.0, 3.0]}, "degrees of freedom"),
    ({"preset": "rupert5", "damping": 0.5}, "preset rupert5 sets damping"),
])
def test_bad_parameters_are_named(params, needle):
    g = block_graph("joint", params, {"tau_p": TAU_P, "tau_fes": TAU_F}, rate=FS)
    with pytest.raises(UserError) as err:
        load_model(g)
    text = err.value.render()
    assert needle in text and "joint" in text and "dut" in text
