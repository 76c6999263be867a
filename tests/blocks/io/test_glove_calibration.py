"""glove_calibration: the two-posture linear calibration computed by hand (the flat hand and the
fist read back as their angles, readings in between and beyond on the line through them), a NaN
passed on, and calibrations that cannot be right refused with the joint named."""
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.testing import run_block
from pipeline.validation import load_model

#: a CyberGlove's 8-bit readings over the 8 joints, flat and in a fist (bend sensors read lower bent)
FLAT = [212.0, 198.0, 220.0, 205.0, 209.0, 201.0, 215.0, 190.0]
FIST = [96.0, 71.0, 101.0, 80.0, 93.0, 77.0, 104.0, 69.0]


def by_hand(raw, flat=FLAT, fist=FIST, flat_angles=(0.0, 0.0), fist_angles=(90.0, 100.0)):
    """φ = φ_flat + (φ_fist − φ_flat)·(r − r_flat)/(r_fist − r_flat), joint by joint."""
    out = np.empty_like(raw)
    for q in range(8):
        a0, a1 = flat_angles[q % 2], fist_angles[q % 2]
        out[:, q] = a0 + (a1 - a0) * (raw[:, q] - flat[q]) / (fist[q] - flat[q])
    return out


def test_the_two_postures_read_back_as_their_angles_and_the_rest_lies_on_the_line():
    rng = np.random.default_rng(4)
    raw = np.vstack([FLAT, FIST, rng.uniform(40.0, 250.0, (50, 8))])
    out = run_block("glove_calibration", {"flat": FLAT, "fist": FIST}, {"in": raw})["angles"]
    assert np.allclose(out[0], 0.0, atol=1e-12)
    assert np.allclose(out[1], [90.0, 100.0] * 4, atol=1e-12)
    assert np.allclose(out, by_hand(raw), rtol=1e-12, atol=1e-12)


def test_goniometer_angles_of_the_two_postures_per_joint():
    flat_angles, fist_angles = [-5.0, 2.0], [80.0, 95.0, 85.0, 90.0, 82.0, 96.0, 78.0, 88.0]
    raw = np.array([FLAT, FIST, np.add(FLAT, FIST) / 2])
    out = run_block("glove_calibration", {"flat": FLAT, "fist": FIST, "flat_angles": flat_angles,
                                          "fist_angles": fist_angles}, {"in": raw})["angles"]
    assert np.allclose(out[0], [-5.0, 2.0] * 4, atol=1e-12)
    assert np.allclose(out[1], fist_angles, atol=1e-12)
    assert np.allclose(out[2], (np.tile(flat_angles, 4) + fist_angles) / 2, atol=1e-12)


def test_a_nan_reading_is_a_nan_angle_of_its_joint_only():
    raw = np.array([FLAT, FLAT])
    raw[1, 5] = np.nan
    out = run_block("glove_calibration", {"flat": FLAT, "fist": FIST}, {"in": raw})["angles"]
    assert np.isnan(out[1, 5]) and not np.isnan(np.delete(out[1], 5)).any()


def calibration_error(**params) -> str:
    graph = {"graph": "g", "rate": 100, "blocks": {"raw": {"type": "constant", "value": FLAT},
                                                    "glove": {"type": "glove_calibration", **params}},
             "wires": ["raw -> glove"]}
    with pytest.raises(UserError) as err:
        load_model(graph)
    return err.value.render()


def test_a_sensor_that_reads_the_same_in_both_postures_is_named():
    fist = list(FIST)
    fist[3] = FLAT[3]
    text = calibration_error(flat=FLAT, fist=fist)
    assert "the middle PIP sensor reads 205 flat and in a fist: it does not measure that joint" in text
    assert "block: glove" in text


def test_readings_of_the_wrong_count_are_refused():
    text = calibration_error(flat=FLAT[:6], fist=FIST)
    assert "6 readings" in text and "8 raw readings, one per sensor (index MCP" in text
