"""Examples of every EMG block, for the frame-invariance property test (tests/blocks/
test_every_block.py): EXAMPLES = {type: [example, ...]}, each example a dict of params, inputs
(port → samples × width, or 1-D), rate (base, Hz), block_rate, input_rates and samples.
Inputs come from seeded generators, so every run sees the same numbers; the file backend's
examples replay small recordings of each format, written once per test process."""
import atexit
import shutil
import tempfile
from pathlib import Path

import edfio
import numpy as np

from tests.blocks.emg.emg_file_writers import PluxChannel, XdfStream, write_opensignals, write_xdf

FS = 2000.0
#: a synthetic subject's EMG on a simulated DAQ's ai0 (emg_source's daq backend)
EMG_LAB = str(Path(__file__).resolve().parents[3] / "graphs" / "lab" / "emg_subject.yaml")
N = 500


def noise(seed, width=None, n=N, scale=1.0):
    rng = np.random.default_rng(seed)
    return scale * (rng.standard_normal(n) if width is None else rng.standard_normal((n, width)))


def example(params=None, inputs=None, rate=FS, block_rate=None, input_rates=None, samples=N):
    return dict(params=params or {}, inputs=inputs or {}, rate=rate, block_rate=block_rate,
                input_rates=input_rates, samples=samples)


def stim_command(seed, n=N, period=100):
    """A [FPL, EDC] current in mA that changes every stimulation period, sometimes 0."""
    rng = np.random.default_rng(seed)
    levels = rng.uniform(-4.0, 15.0, size=(n // period + 1, 2)).clip(0.0, None)
    return np.repeat(levels, period, axis=0)[:n]


def alpha_ramps(seed, n=N):
    """α sweeping through the threshold with noise, and a NaN."""
    t = np.arange(n) / n
    a = 0.5 + 0.45 * np.sin(2 * np.pi * 2 * t) + 0.05 * noise(seed, n=n)
    a[n // 3] = np.nan
    return a.clip(0.0, 1.0)


def recordings() -> dict:
    """An EDF, an XDF and an OpenSignals file of 300 samples at FS, in a temporary folder that
    is removed when the process exits: {suffix: path}."""
    folder = Path(tempfile.mkdtemp(prefix="rehabflow-emg-examples-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    rng = np.random.default_rng(16)
    counts = rng.integers(-32768, 32768, (2, 300)).astype(np.int16)
    edfio.Edf([edfio.EdfSignal.from_digital(c, FS, label=name, physical_dimension="uV",
                                            physical_range=(-5000, 5000), digital_range=(-32768, 32767))
               for c, name in zip(counts, ("EMG FPL", "EMG EDC"))], data_record_duration=0.05
              ).write(folder / "emg.edf")
    amplifier = (rng.standard_normal((300, 2)) * 100).astype(np.float32)
    write_xdf(folder / "emg.xdf", [
        XdfStream("Amp", "EMG", FS, amplifier, channels=[("FPL", "microvolts"), ("EDC", "mV")]),
        XdfStream("Events", "Markers", 0, [["grasp"]], channel_format="string")])
    write_opensignals(folder / "emg.h5", {"00:07:80:3B:46:61": [
        PluxChannel(1, rng.integers(0, 2 ** 16, 300), "PORT1_CHN1")]}, rate=int(FS))
    return {suffix: str(folder / f"emg{suffix}") for suffix in (".edf", ".xdf", ".h5")}


RECORDINGS = recordings()


EXAMPLES = {
    "emg_source": [
        example({"backend": "synthetic", "gain": 2.0, "full_scale": 1.0, "bits": 8},
                {"in": noise(1, scale=0.4)}),
        example({"backend": "synthetic", "bits": 0}, {"in": noise(2, 2)}, block_rate=1000.0),
        example({"backend": "file", "file": RECORDINGS[".edf"], "channel": "EMG EDC", "after_end": "repeat"}),
        example({"backend": "file", "file": RECORDINGS[".xdf"], "stream": "EMG", "channel": [2, 1],
                 "start": 0.01, "after_end": "hold"}),
        example({"backend": "file", "file": RECORDINGS[".h5"], "gain": 2.0, "after_end": "zero"}),
        example({"backend": "daq", "channel": "ai0", "device": "emg_example", "lab": EMG_LAB,
                 "full_scale": 1.0, "gain": 2.0}),
    ],
    "emg_synthetic": [
        example({"seed": 5, "activation": [{"rest": 0.05}, {"ramp": 0.05, "to": 1.0}, {"max": 0.1},
                                           {"hold": 0.02, "level": 0.4}]},
                {"stim": stim_command(3)}),
        example({"seed": 6, "activation": "input", "coupling": [1.0, 0.5], "pulse_offset": 37,
                 "stim_rate": 40.0},
                {"stim": stim_command(4, period=50), "drive": np.abs(noise(5)).clip(0, 1)}),
    ],
    "comb_filter": [
        example({"period": 7}, {"in": noise(6, 2)}),
        example({"stim_rate": 20.0}, {"in": noise(7)}),
    ],
    "blanking_window": [
        example({"stim_rate": 20.0, "window": 0.01, "offset": 3}, {"in": noise(8)}),
        example({"period": 40, "window": 0.005, "mode": "zero"}, {"in": noise(9, 2)}),
    ],
    "emg_envelope": [
        example({"cutoff": 8.0, "order": 2}, {"in": np.where(np.arange(N) % 97 == 5, np.nan, noise(10))}),
        example({"method": "rms", "window": 0.02}, {"in": noise(11, 2)}),
    ],
    "emg_normalize": [
        example({"rest": 0.1, "max": 0.6}, {"in": np.abs(noise(12, scale=0.5))}),
        example({"rest": [0.0, 0.2], "max": [1.0, 0.5]}, {"in": np.abs(noise(13, 2))}),
    ],
    "intent_threshold": [
        example({"dwell": 0.01}, {"in": alpha_ramps(14)}),
        example({"level": 0.5, "hysteresis": 0.0, "dwell": 0.0}, {"in": alpha_ramps(15)}),
        example({"noise": 0.2, "noise_band": 3.5, "dwell": 0.01}, {"in": alpha_ramps(16)}),
    ],
}
