"""Examples of every plant block, for the frame-invariance property test (tests/blocks/
test_every_block.py): EXAMPLES = {type: [example, ...]} (params, inputs as samples × width or
1-D, rate, block_rate, input_rates, samples). Inputs come from seeded generators."""
import numpy as np

N = 400


def example(params=None, inputs=None, rate=1000.0, block_rate=None, input_rates=None, samples=N):
    return dict(params=params or {}, inputs=inputs or {}, rate=rate, block_rate=block_rate,
                input_rates=input_rates, samples=samples)


def steps(seed, lo, hi, n=N, hold=37, width=None):
    """Piecewise-constant random levels (a command that changes every `hold` samples)."""
    rng = np.random.default_rng(seed)
    shape = (n // hold + 1,) if width is None else (n // hold + 1, width)
    return np.repeat(rng.uniform(lo, hi, size=shape), hold, axis=0)[:n]


def resets(n=N, every=150):
    r = np.zeros(n, dtype=bool)
    r[::every] = True
    return r


EXAMPLES = {
    "pam": [
        example({}, {"command": steps(1, -50.0, 700.0)}),
        example({"preset": "shoulder_flexion", "external_reset": "level", "start": "deflated"},
                {"command": steps(2, 0.0, 600.0), "reset": resets()}),
        example({"muscle": "joint", "valve_time_constant": 0.02}, {"command": steps(17, -10.0, 650.0)}),
    ],
    "pam_torque": [
        example({"radius": 2e-4}, {"pressure": steps(3, 0.0, 600.0), "angle": steps(4, -0.2, 1.2),
                                   "velocity": steps(5, -1.0, 1.0)}),
        example({"preset": "custom", "coefficients": [150.0, 1.0, 6.0, 0.03, 1.0, 0.006, 0.5, 0.0007],
                 "mount": "offset", "offset": 20.0},
                {"pressure": steps(6, 0.0, 500.0), "angle": steps(7, 0.0, 1.0), "velocity": steps(8, -2, 2)}),
    ],
    "fes_muscle": [
        example({}, {"in": steps(9, 0.0, 400.0, n=100, hold=3)}, rate=20.0, samples=100),
        example({"flv": "hill", "external_reset": "level", "delay": 0, "b": [0.05, 0.03]},
                {"in": steps(10, 0.0, 350.0, n=20, hold=2), "angle": steps(11, -1, 1, n=1000),
                 "velocity": steps(12, -3, 3, n=1000), "reset": resets(n=1000, every=300)},
                block_rate=20.0, input_rates={"in": 20.0}, samples=1000),
    ],
    "joint": [
        example({}, {"tau_p": steps(13, 0.0, 0.05), "tau_fes": steps(14, 0.0, 0.02)}),
        example({"preset": "rupert5", "inertia": 0.03, "gravity": "sin", "gravity_gain": 0.02,
                 "external_reset": "level"},
                {"tau_p": steps(15, 0.0, 0.05, width=5), "tau_fes": steps(16, 0.0, 0.05, width=5),
                 "reset": resets()}),
    ],
    "hand_model": [
        example({}, {"flexor": steps(18, 0.0, 2.5, n=200, hold=7, width=16),
                     "extensor": steps(19, 0.0, 1.5, n=200, hold=11, width=16)}, rate=20.0, samples=200),
        example({"seed": 5, "noise": 0.0, "time_constant": 0.0, "noise_seed": 3, "initial_fatigue": 0.1,
                 "flexor_rows": "AB", "flexor_columns": 3, "extensor_rows": ["X", "Y"], "extensor_columns": 2,
                 "grasp": {"pads": ["A1", "B2", "B3"], "current": 6}, "release": {"pads": ["X1", "Y2"], "current": 4}},
                {"flexor": steps(20, 0.0, 3.0, hold=5, width=6), "extensor": steps(21, 0.0, 3.0, hold=9, width=4)}),
    ],
}
