"""Examples of every stimulation block, for the frame-invariance property test (tests/blocks/
test_every_block.py): EXAMPLES = {type: [example, ...]}, see tests/blocks/emg/examples.py."""
import numpy as np

FS = 2000.0
N = 2000          # 1 s: 20 ticks of the 20 Hz law


def alpha(seed, n=N):
    """α at 2 kHz sweeping through 0 … 1, with a NaN on one of the law's ticks."""
    rng = np.random.default_rng(seed)
    a = (0.5 + 0.5 * np.sin(2 * np.pi * np.arange(n) / n) + 0.05 * rng.standard_normal(n)).clip(0, 1)
    a[700] = np.nan
    return a



def levels(seed, lo, hi, n, width=1, hold=3):
    """Piecewise-constant random levels, changing every `hold` samples."""
    rng = np.random.default_rng(seed)
    return np.repeat(rng.uniform(lo, hi, size=(n // hold + 1, width)), hold, axis=0)[:n]


def choices(seed, count, n, width=1, hold=4):
    """A select input: random set indices 0 … count (0: none), changing every `hold` samples."""
    rng = np.random.default_rng(seed)
    return np.repeat(rng.integers(0, count + 1, size=(n // hold + 1, width)), hold, axis=0)[:n]


EXAMPLES = {
    "stim_intensity_law": [
        dict(params={"k1": 14.0, "k2": 43.0}, inputs={"alpha": alpha(1)}, rate=FS, block_rate=20.0,
             input_rates=None, samples=N),
        dict(params={"k1": 17.0, "k2": 47.0, "min_current": [3.0, 2.0], "max_current": [10.0, 12.0],
                     "pulse_width": [300.0, 350.0], "frequency": 40.0},
             inputs={"alpha": alpha(2)}, rate=FS, block_rate=40.0, input_rates=None, samples=N),
    ],
    "electrode_array": [
        dict(params={"sets": ["A1", "A4", "B2", "B3", "B4", "C2"]}, inputs={"current": levels(3, -1.0, 15.0, 200)},
             rate=20.0, block_rate=None, input_rates=None, samples=200),
        dict(params={"rows": "EFGH", "columns": 4, "channels": 2, "routing": "select", "switch_time": 0.12,
                     "sets": [["E1", "E2", "F1"], ["E2", "E3"], ["G1", "G2", "H4"]],
                     "conductance": list(np.linspace(0.8, 1.2, 16))},
             inputs={"current": levels(4, 0.0, 12.0, 400, width=2), "select": choices(5, 3, 400, width=2)},
             rate=20.0, block_rate=None, input_rates=None, samples=400),
    ],
}
