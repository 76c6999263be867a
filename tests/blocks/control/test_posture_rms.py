"""posture_rms: eq. 15 computed directly with numpy, the grasp and release presets for every
finger, custom postures, the ±3° flag, NaN never `within`, and a bad custom posture refused."""
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.testing import run_block
from pipeline.validation import load_model


def eq15(desired_mcp, desired_pip, angles):
    """RMS = sqrt((1/8)·Σ_k [(φ_dM − φ_kM)² + (φ_dP − φ_kP)²]) over the four fingers."""
    mcp, pip = angles[:, 0::2], angles[:, 1::2]
    return np.sqrt(((desired_mcp - mcp) ** 2 + (desired_pip - pip) ** 2).sum(axis=1) / 8.0)


ANGLES = 40.0 + 25.0 * np.random.default_rng(3).standard_normal((200, 8))


@pytest.mark.parametrize("posture, mcp, pip", [("grasp", 55.0, 65.0), ("release", 5.0, 8.0)])
def test_eq15_against_the_preset_postures(posture, mcp, pip):
    out = run_block("posture_rms", {"posture": posture}, {"in": ANGLES})
    assert np.allclose(out["rms"], eq15(mcp, pip, ANGLES), rtol=1e-13, atol=0)
    assert np.allclose(out["error"], np.tile([mcp, pip], 4) - ANGLES, rtol=0, atol=1e-12)
    assert np.array_equal(out["within"], eq15(mcp, pip, ANGLES) <= 3.0)


def test_a_posture_within_3_degrees_and_one_just_outside():
    grasp = np.tile([55.0, 65.0], 4)
    near = np.array([grasp + 2.9, grasp + 3.1, grasp, grasp + [3.0, -3.0] * 4])
    out = run_block("posture_rms", {}, {"in": near})
    assert out["within"].tolist() == [True, False, True, True]
    assert out["rms"][3] == pytest.approx(3.0, abs=1e-12)


def test_custom_postures_one_pair_for_every_finger_or_eight_angles():
    pair = run_block("posture_rms", {"posture": "custom", "desired": [30.0, 20.0], "tolerance": 10.0}, {"in": ANGLES})
    assert np.allclose(pair["rms"], eq15(30.0, 20.0, ANGLES), rtol=1e-13)
    eight = np.arange(8.0) * 10
    full = run_block("posture_rms", {"posture": "custom", "desired": eight.tolist()}, {"in": ANGLES})
    assert np.allclose(full["rms"], np.sqrt(((eight - ANGLES) ** 2).mean(axis=1)), rtol=1e-13)


def test_a_nan_angle_is_never_within():
    angles = np.tile([55.0, 65.0], (3, 4))
    angles[1, 3] = np.nan
    out = run_block("posture_rms", {}, {"in": angles})
    assert np.isnan(out["rms"][1]) and out["within"].tolist() == [True, False, True]


def test_a_custom_posture_of_the_wrong_length_is_refused():
    graph = {"graph": "p", "rate": 20, "blocks": {"glove": {"type": "constant", "value": [0.0] * 8},
                                                   "score": {"type": "posture_rms", "posture": "custom",
                                                             "desired": [1.0, 2.0, 3.0]}},
             "wires": ["glove -> score"]}
    with pytest.raises(UserError) as err:
        load_model(graph)
    text = err.value.render()
    assert "3 angles" in text and "block: score" in text and "[MCP, PIP] for every finger, or 8 angles" in text
