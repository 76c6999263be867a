"""pam (eq. 3, Table 1) against scipy.integrate.solve_ivp of the valve and muscle equations, and
pam_torque (eq. 23) against the equation evaluated directly."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

FS = 1000.0
N = 1500
TABLE1 = {   # typed from the paper's Table 1: F0, F1, K0, K1, B0i, B1i, B0d, B1d
    "shoulder_flexion": (269.5, 1.71, 8.65, 0.0505, 1.31, 0.008, 0.68, 0.0009),
    "humeral_rotation": (130.3, 0.98, 6.11, 0.0295, 0.88, 0.005, 0.48, 0.0006),
    "elbow_extension": (160.7, 1.23, 6.56, 0.0341, 0.98, 0.006, 0.53, 0.0007),
    "forearm_pronation": (120.3, 0.86, 5.48, 0.0265, 0.76, 0.004, 0.42, 0.0005),
    "wrist_extension": (115.1, 0.81, 5.73, 0.0243, 0.73, 0.004, 0.39, 0.0005),
}
COMMAND = np.repeat(np.random.default_rng(3).uniform(-100.0, 750.0, N // 100), 100)


def ivp_pam(row, command, mass=10.0, tau_v=0.04, lim=(0.0, 600.0), g=9.81, x0=None):
    """τ_v P' = P_c − P and M(x'' + g) + B(P) x' + K(P) x = F(P) (x in mm), the command clipped
    and held per sample, the damping of the mode the sample starts in (inflating if P_c > P)."""
    f0, f1, k0, k1, b0i, b1i, b0d, b1d = row
    p, x, v, inflating = lim[0], ((f0 + f1 * lim[0] - mass * g) / (k0 + k1 * lim[0]) if x0 is None else x0), 0.0, False
    out = np.zeros((len(command), 3))
    for i, c in enumerate(command):
        out[i] = p, x, v
        pc = min(max(c, lim[0]), lim[1])
        inflating = True if pc > p else (False if pc < p else inflating)
        b0, b1 = (b0i, b1i) if inflating else (b0d, b1d)

        def rhs(t, s):
            pp, xx, vv = s
            force = f0 + f1 * pp - (k0 + k1 * pp) * xx - (b0 + b1 * pp) * vv
            return [(pc - pp) / tau_v, vv, 1000.0 * (force - mass * g) / mass]
        sol = solve_ivp(rhs, (0.0, 1.0 / FS), [p, x, v], method="DOP853", rtol=1e-12, atol=1e-12)
        p, x, v = sol.y[:, -1]
    return out


@pytest.mark.parametrize("preset", ["elbow_extension", "shoulder_flexion"])
def test_pam_matches_solve_ivp(preset):
    out = run_block("pam", {"preset": preset}, {"command": COMMAND}, rate=FS)
    ref = ivp_pam(TABLE1[preset], COMMAND)
    np.testing.assert_allclose(out["pressure"], ref[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out["contraction"], ref[:, 1], rtol=0, atol=1e-7)   # mm
    np.testing.assert_allclose(out["velocity"], ref[:, 2], rtol=0, atol=1e-5)      # mm/s
    row = TABLE1[preset]
    p, x, v = ref[:, 0], ref[:, 1], ref[:, 2]
    assert np.all((p >= 0) & (p <= 600))                                           # the limits hold
    # force = F − K x − B x' with the damping of each sample's mode; at rest it carries the load M g
    assert out["force"][0] == pytest.approx(10.0 * 9.81, rel=1e-12)
    pull_defl = row[0] + row[1] * p - (row[2] + row[3] * p) * x - (row[6] + row[7] * p) * v
    pull_infl = row[0] + row[1] * p - (row[2] + row[3] * p) * x - (row[4] + row[5] * p) * v
    assert np.all(np.isclose(out["force"], pull_defl, atol=1e-4) | np.isclose(out["force"], pull_infl, atol=1e-4))


def test_valve_only_when_the_joint_sets_the_contraction():
    bench = run_block("pam", {}, {"command": COMMAND}, rate=FS)
    valve = run_block("pam", {"muscle": "joint"}, {"command": COMMAND}, rate=FS)
    assert set(valve) == {"pressure"} and np.array_equal(valve["pressure"], bench["pressure"])


def test_every_table1_preset_and_custom_rows():
    u = np.full(300, 400.0)
    for preset, row in TABLE1.items():
        a = run_block("pam", {"preset": preset}, {"command": u}, rate=FS)["contraction"]
        b = run_block("pam", {"preset": "custom", "coefficients": list(row)}, {"command": u}, rate=FS)["contraction"]
        assert np.array_equal(a, b)


def test_inflation_and_deflation_damping_differ():
    up_down = np.concatenate([np.full(500, 500.0), np.full(500, 0.0)])
    base = run_block("pam", {"preset": "custom", "coefficients": list(TABLE1["elbow_extension"])},
                     {"command": up_down}, rate=FS)["contraction"]
    row = list(TABLE1["elbow_extension"])
    row[6], row[7] = row[4], row[5]            # deflate with the inflation damping instead
    same = run_block("pam", {"preset": "custom", "coefficients": row}, {"command": up_down}, rate=FS)["contraction"]
    assert np.array_equal(base[:500], same[:500]) and not np.allclose(base[500:], same[500:], atol=1e-3)


def pam_torque_ref(row, p, th, om, r, x0):
    """Eq. 23 directly, the mode from the sign of each pressure change."""
    xp, vp = x0 + 1000 * r * th, 1000 * r * om
    mode = np.zeros(len(p), dtype=bool)
    for i in range(1, len(p)):
        mode[i] = True if p[i] > p[i - 1] else (False if p[i] < p[i - 1] else mode[i - 1])
    b = np.where(mode, row[4] + row[5] * p, row[6] + row[7] * p)
    pull = np.maximum(row[0] + row[1] * p - (row[2] + row[3] * p) * xp - b * vp, 0.0)
    return pull * r, pull


def test_pam_torque_is_eq23():
    rng = np.random.default_rng(5)
    p = np.repeat(rng.uniform(0, 600, 40), 10)
    th, om = rng.uniform(-0.5, 1.2, 400), rng.uniform(-2, 2, 400)
    out = run_block("pam_torque", {"radius": 2e-4}, {"pressure": p, "angle": th, "velocity": om}, rate=FS)
    row = TABLE1["elbow_extension"]
    tau, pull = pam_torque_ref(row, p, th, om, 2e-4, row[0] / row[2])
    np.testing.assert_allclose(out["torque"], tau, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(out["tension"], pull, rtol=1e-12, atol=1e-12)
    out = run_block("pam_torque", {"radius": 0.01, "mount": "offset", "offset": 5.0, "preset": "wrist_extension"},
                    {"pressure": p, "angle": th, "velocity": om}, rate=FS)
    np.testing.assert_allclose(out["torque"], pam_torque_ref(TABLE1["wrist_extension"], p, th, om, 0.01, 5.0)[0],
                               rtol=1e-12, atol=1e-18)


def test_slack_mount_gives_no_torque_at_rest_without_pressure():
    z = np.zeros(10)
    out = run_block("pam_torque", {}, {"pressure": z, "angle": z, "velocity": z}, rate=FS)
    assert np.all(np.abs(out["torque"]) < 1e-12)


@pytest.mark.parametrize("block, params, needle", [
    ("pam", {"pressure_limits": [600.0, 0.0]}, "[600, 0] kPa is inverted"),
    ("pam", {"mass": -1.0}, "-1 kg is out of range"),
    ("pam", {"preset": "custom", "coefficients": [100, 1, -5, 0.0, 1, 0, 1, 0]}, "stiffness K(P)"),
    ("pam", {"coefficients": [100, 1, 5, 0.0, 1, 0, 1, 0]}, "given together with preset"),
    ("pam_torque", {"radius": -0.02}, "-0.02 m is out of range"),
])
def test_bad_parameters_are_named(block, params, needle):
    inputs = {"command": COMMAND} if block == "pam" else {"pressure": COMMAND, "angle": COMMAND, "velocity": COMMAND}
    with pytest.raises(UserError) as err:
        load_model(block_graph(block, params, inputs, rate=FS))
    text = err.value.render()
    assert needle in text and block in text and "dut" in text
