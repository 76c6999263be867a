"""rehabflow calibrate --noise: α's noise in maximum contraction, ν = sd(EMG_f) / (EMG_Max − EMG_0)
over the maximum phase, written into the profile as emg_noise (intent_threshold sizes its release
band by it); checked against the envelope computed with scipy on the same samples."""
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.calibration import calibrate
from pipeline.cli import main
from tests.emg.test_calibration import FS, GRAPH, envelope_reference

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def recordings(tmp_path):
    """A rest and a maximum phase whose amplitude wanders by ±20 % at 1.5 Hz, as a real
    contraction's does: (rest, maximum) samples and their files."""
    rng = np.random.default_rng(50)
    t = np.arange(12000) / FS
    rest = 0.01 * rng.standard_normal(8000)
    top = 0.3 * (1 + 0.2 * np.sin(2 * np.pi * 1.5 * t)) * rng.standard_normal(t.size)
    np.savez(tmp_path / "rest.npz", signal=rest, fs=FS)
    np.savez(tmp_path / "max.npz", signal=top, fs=FS)
    return rest, top, tmp_path / "rest.npz", tmp_path / "max.npz"


def expected_noise(rest, top, settle):
    skip = int(settle * FS)
    at_rest, at_max = envelope_reference(rest)[skip:], envelope_reference(top)[skip:]
    return at_max.std() / (at_max.mean() - at_rest.mean())


def test_the_noise_is_the_sd_of_alpha_in_maximum_contraction(tmp_path, recordings):
    rest, top, rest_file, max_file = recordings
    profile = tmp_path / "subject.yaml"
    shutil.copy(ROOT / "graphs" / "subjects" / "subject1.yaml", profile)
    before = profile.read_text().splitlines()
    result = calibrate(GRAPH, profile, rest=rest_file, maximum=max_file, settle=0.5, noise=True)
    nu = expected_noise(rest, top, 0.5)
    np.testing.assert_allclose(result.emg_noise, nu, rtol=1e-12)
    assert 0.1 < nu < 0.3
    after = profile.read_text().splitlines()
    data = yaml.safe_load(profile.read_text())
    assert data["emg_noise"] == pytest.approx(nu, rel=1e-5)
    changed = [a for a, b in zip(after, before) if a != b]
    assert len(after) == len(before) and [line.split(":")[0] for line in changed] == ["emg_rest", "emg_max", "emg_noise"]
    assert "# ν, α's noise in maximum contraction" in changed[2]          # its comment kept
    lines = result.render().splitlines()
    assert lines[5].startswith("  emg_max: ") and lines[6].startswith(f"  emg_noise: {nu:.6g} (was 0.105094)")
    assert lines[7] == f"written to {profile}"


def test_without_noise_the_profile_keeps_its_emg_noise(tmp_path, recordings):
    _, _, rest_file, max_file = recordings
    profile = tmp_path / "subject.yaml"
    shutil.copy(ROOT / "graphs" / "subjects" / "subject1.yaml", profile)
    result = calibrate(GRAPH, profile, rest=rest_file, maximum=max_file, settle=0.5)
    assert yaml.safe_load(profile.read_text())["emg_noise"] == 0.105094
    assert "emg_noise" not in result.render()


def test_a_profile_without_emg_noise_gets_it_appended(tmp_path, recordings):
    rest, top, rest_file, max_file = recordings
    profile = tmp_path / "subject.yaml"
    text = "".join(line for line in (ROOT / "graphs" / "subjects" / "subject2.yaml").read_text()
                   .splitlines(keepends=True) if not line.startswith("emg_noise:"))
    profile.write_text(text)         # the chain refers to ${emg_noise}: calibration stands in for it
    calibrate(GRAPH, profile, rest=rest_file, maximum=max_file, settle=0.5, noise=True)
    others = lambda lines: [line for line in lines if not line.startswith(("emg_rest:", "emg_max:"))]
    after = profile.read_text().splitlines()
    assert others(after[:-1]) == others(text.splitlines()) and after[-1].startswith("emg_noise: ")
    assert yaml.safe_load(profile.read_text())["emg_noise"] == pytest.approx(expected_noise(rest, top, 0.5), rel=1e-5)


def test_the_calibrate_command_with_noise(tmp_path, recordings, capsys):
    _, _, rest_file, max_file = recordings
    profile = tmp_path / "subject.yaml"
    shutil.copy(ROOT / "graphs" / "subjects" / "subject3.yaml", profile)
    argv = ["calibrate", str(GRAPH), "--subject", str(profile), "--rest", str(rest_file),
            "--max", str(max_file), "--settle", "0.5", "--noise", "--dry-run"]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[5].startswith("  emg_max: ") and lines[6].startswith("  emg_noise: ")
    assert lines[6].endswith("(was 0.115122)") and lines[7] == "not written (dry run)"
