"""Examples of every control block, for the frame-invariance property test (tests/blocks/
test_every_block.py). Trial-domain blocks use short trials (50 ms at 1 kHz) so that several
trial boundaries, where the heavy updates happen, fall inside each run."""
import numpy as np

N = 400


def example(params=None, inputs=None, rate=1000.0, block_rate=None, input_rates=None, samples=N):
    return dict(params=params or {}, inputs=inputs or {}, rate=rate, block_rate=block_rate,
                input_rates=input_rates, samples=samples)


def noise(seed, n=N, scale=1.0):
    return scale * np.random.default_rng(seed).standard_normal(n)


def events(seed, n=N, p=0.02):
    return np.random.default_rng(seed).random(n) < p


EXAMPLES = {
    "antagonist_split": [
        example({}, {"in": noise(1)}),
        example({"positive_to": "pam", "mode": "signed"}, {"in": np.random.default_rng(2).standard_normal((N, 2))}),
    ],
    "ilc_p": [
        example({"gain": 50.0, "trial_length": 0.05}, {"error": noise(3, scale=0.1)}),
        example({"gain": 0.02, "shift": 7, "trial_length": 0.05, "q_cutoff": 40.0, "q_order": 3,
                 "lower": -0.5, "upper": 0.5}, {"error": noise(4)}),
    ],
    "ilc_newton": [
        example({"trial_length": 0.05, "model_gain": 0.05}, {"error": noise(5, scale=0.05)}),
        example({"trial_length": 2.0, "model_output": "torque", "step": 0.5, "threshold": 20.0},
                {"error": noise(6, n=200, scale=0.2)}, rate=20.0, samples=200),
    ],
    "trial_sequencer": [
        example({"trial_length": 0.1, "phase_times": [0.01, 0.04, 0.06, 0.09]}),
        example({"trial_length": 0.2, "phase_times": [0.02, 0.08, 0.1, 0.19], "goal": [50.0, 20.0, 90.0], "start": [10.0, 20.0, 5.0]}, block_rate=100.0),
    ],
    "trial_metrics": [
        example({"trial_length": 0.05, "inputs": 2, "max_trials": 6},
                {"in1": noise(7, scale=0.05), "in2": noise(8, scale=0.02)}),
        example({"trial_length": 0.03, "inputs": 1, "unit": "deg", "threshold": 1.5}, {"in1": noise(9)}),
    ],
    "trial_event": [
        example({"trial_length": 0.05}, {"in": events(10), "enable": noise(11) > 0}),
    ],
    "posture_rms": [
        example({}, {"in": 40.0 + 20.0 * np.random.default_rng(7).standard_normal((N, 8))}),
        example({"posture": "custom", "desired": [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0], "tolerance": 25.0},
                {"in": 45.0 + 10.0 * np.random.default_rng(8).standard_normal((N, 8))}),
    ],
}
