"""emg_normalize: eq. 17, clipped to [0, 1]; EMG_Max ≤ EMG_0 refused."""
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, run_block

ENV = np.abs(np.random.default_rng(17).standard_normal((400, 2))) * 0.3


def test_is_eq17_clipped():
    rest, top = 0.02, 0.4
    alpha = run_block("emg_normalize", {"rest": rest, "max": top}, {"in": ENV[:, 0]})["out"]
    expected = np.clip((ENV[:, 0] - rest) / (top - rest), 0.0, 1.0)
    assert np.array_equal(alpha, expected)
    assert alpha.min() == 0.0 and alpha.max() == 1.0 and 0 < np.mean((alpha > 0) & (alpha < 1))


def test_per_channel_calibration():
    rest, top = np.array([0.01, 0.05]), np.array([0.3, 0.6])
    alpha = run_block("emg_normalize", {"rest": rest.tolist(), "max": top.tolist()}, {"in": ENV})["out"]
    assert np.array_equal(alpha, np.clip((ENV - rest) / (top - rest), 0.0, 1.0))


def test_nan_stays_nan():
    x = ENV[:, 0].copy()
    x[5] = np.nan
    alpha = run_block("emg_normalize", {"rest": 0.0, "max": 1.0}, {"in": x})["out"]
    assert np.isnan(alpha[5]) and np.isfinite(np.delete(alpha, 5)).all()


@pytest.mark.parametrize("rest, top", [(0.4, 0.4), (0.5, 0.2), ([0.1, 0.3], [0.5, 0.3])])
def test_max_not_above_rest_is_refused(rest, top):
    with pytest.raises(UserError) as info:
        load_model(block_graph("emg_normalize", {"rest": rest, "max": top}, {"in": ENV}))
    assert "is not above EMG_0" in str(info.value) and "α would be undefined" in str(info.value)
