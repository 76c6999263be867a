"""blanking_window against a direct loop over the samples."""
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

FS = 2000.0
X = np.random.default_rng(5).standard_normal((900, 2))


def reference(x, n, w, offset, hold):
    y, held = np.zeros_like(x), np.zeros(x.shape[1])
    for k in range(len(x)):
        if (k - offset) % n >= w:
            held = x[k].copy()
            y[k] = x[k]
        else:
            y[k] = held if hold else 0.0
    return y


@pytest.mark.parametrize("mode", ["hold", "zero"])
@pytest.mark.parametrize("offset", [0, 3, 117])
def test_blanks_w_samples_after_each_pulse(mode, offset):
    params = {"stim_rate": 20.0, "window": 0.006, "offset": offset, "mode": mode}
    y = run_block("blanking_window", params, {"in": X}, rate=FS)["out"]
    assert np.array_equal(y, reference(X, 100, 12, offset, mode == "hold"))


def test_window_must_fit_in_the_period():
    def refused(params):
        with pytest.raises(UserError) as info:
            load_model(block_graph("blanking_window", params, {"in": X[:, 0]}, rate=FS))
        return str(info.value)
    assert "blanks the whole stimulation period of N_s = 100 samples" in refused({"stim_rate": 20.0, "window": 0.05})
    assert "less than one sample" in refused({"period": 100, "window": 0.0001})
