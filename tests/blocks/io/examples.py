"""Examples of the I/O blocks for the frame-invariance property test (tests/blocks/
test_every_block.py). recorded_signal plays a small recording made here, in a temporary folder."""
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
}
