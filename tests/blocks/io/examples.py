"""Examples of the I/O blocks for the frame-invariance property test (tests/blocks/
test_every_block.py). recorded_signal plays a small recording made here, in a temporary folder;
lsl_in and lsl_out run their simulated backends here (no network; their LSL backends are tested
with real streams inside a network namespace: tests/blocks/io/test_lsl_streams.py); the DAQ
blocks run on simulated devices whose lab graphs are in labs/ (no hardware needed)."""
import tempfile
from pathlib import Path

import numpy as np

N = 120


def _recording() -> str:
    from pipeline.validation import load_model
    from pipeline.recording.writer import Recorder
    from pipeline.runtime import Session
    path = Path(tempfile.mkdtemp(prefix="rehabflow-examples-")) / "noise.mcap"
    g = {"graph": "noise", "rate": 1000.0,
         "blocks": {"noise": {"type": "white_noise", "seed": 3, "width": 2},
                    "slow": {"type": "rate_transition", "rate": 250}},
         "wires": ["noise -> slow"]}
    model = load_model(g)
    Session(model).run(N + 8, listeners=[Recorder(path, model)], keep=False)
    return str(path)


RECORDING = _recording()
VIEW_FILE = str(Path(tempfile.mkdtemp(prefix="rehabflow-examples-")) / "view.rrd")
k = np.arange(N)
LABS = Path(__file__).resolve().parent / "labs"
SENSORS, LOOP = str(LABS / "sensors.yaml"), str(LABS / "loop.yaml")

EXAMPLES = {
    "console": [dict(params={"inputs": 1, "format": "{k}: {0:.3f}"},
                     inputs={"trigger": (k % 17 == 0).astype(float), "in1": np.sin(k / 7.0)},
                     rate=1000.0, samples=N)],
    "rerun_view": [dict(params={"inputs": 2, "file": VIEW_FILE, "names": ["sine", "flag"]},
                        inputs={"in1": np.sin(k / 7.0), "in2": (k % 17 == 0).astype(float)},
                        rate=1000.0, samples=N)],
    "recorded_signal": [dict(params={"recording": RECORDING, "signals": {"out": "noise.out"}},
                             rate=1000.0, samples=N),
                        dict(params={"recording": RECORDING, "signals": {"out": "slow.out"}},
                             rate=1000.0, block_rate=250.0, samples=N)],
    "glove_calibration": [dict(params={"flat": [212, 198, 220, 205, 209, 201, 215, 190],
                                       "fist": [96, 71, 101, 80, 93, 77, 104, 69]},
                               inputs={"in": 150.0 + 40.0 * np.sin(np.outer(k, np.arange(1, 9)) / 11.0)},
                               rate=100.0, samples=N)],
    "lsl_in": [dict(params={"backend": "simulated", "channels": 3, "select": [3, 1], "seed": 5,
                            "level": 2.0}, rate=1000.0, samples=N),
               dict(params={"backend": "simulated", "channels": 2, "seed": 1},
                    rate=1000.0, block_rate=250.0, samples=N)],
    "lsl_out": [dict(params={"backend": "simulated", "name": "alpha", "inputs": 2},
                     inputs={"in1": np.sin(k / 5.0), "in2": np.c_[k, -k].astype(float)},
                     rate=1000.0, samples=N)],
    "analog_in": [dict(params={"channels": ["ai0", "ai1"], "lab": SENSORS, "input_range": [-5, 5],
                               "scale": [2.0, -0.5], "offset": 1.0}, rate=1000.0, samples=N),
                  dict(params={"channels": "ai1", "lab": SENSORS, "calibration": [[0, 0], [10, 600]]},
                       rate=2000.0, block_rate=500.0, samples=N)],
    "counter_in": [dict(params={"channels": ["ctr0"], "lab": SENSORS, "pulses_per_rev": 500, "units": "deg",
                                "initial": 30.0}, rate=1000.0, samples=N),
                   dict(params={"channels": "ctr0", "lab": SENSORS, "decoding": "x1", "direction": -1.0},
                        rate=2000.0, block_rate=1000.0, samples=N)],
    # a sink alone: nothing reads the lab, so any frame is allowed; the loop through the lab is
    # tests/blocks/io/test_simulated_device.py's
    "analog_out": [dict(params={"channels": ["ao0"], "lab": LOOP, "latency": 4, "safe": 0.0,
                                "output_range": [-1, 1], "scale": 0.5},
                        inputs={"in": np.sin(k / 5.0) * 3.0}, rate=1000.0, samples=N)],
    # not live: no port is opened, the envelope is applied to every update and its hits are events
    "rehastim2": [dict(params={"channels": [1, 2], "frequency": 20, "pulse_width": [200, 250],
                               "envelope": {"max_current": 12, "max_pulse_width": 300, "frequency": [10, 50],
                                            "max_charge": 3, "max_step": 2, "max_on": 30}},
                       inputs={"current": np.c_[10 + 8 * np.sin(k / 6.0), 4 * np.cos(k / 9.0) + 4]},
                       rate=100.0, input_rates={"current": 20.0}, samples=N)],
}
