"""rehabflow calibrate: EMG_0 and EMG_Max (eq. 17) measured with the subject's graph, from the
synthetic subject, from recording files and from an MCAP session; written into the profile in
place; implausible results refused."""
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.signal import butter, lfilter, sosfilt

from pipeline.calibration import calibrate
from pipeline.cli import main
from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.runtime import Session

ROOT = Path(__file__).resolve().parents[2]
GRAPH = ROOT / "graphs" / "emg_intent.yaml"
FS = 2000.0
APPENDED = "\n# another section, appended later by another tool\nplant:\n  mass: 1.5   # kg\n"


@pytest.fixture
def profile(tmp_path):
    path = tmp_path / "subject.yaml"
    shutil.copy(ROOT / "graphs" / "subjects" / "subject1.yaml", path)
    with open(path, "a") as f:
        f.write(APPENDED)
    return path


def unchanged_except(before: str, after: str, keys) -> bool:
    strip = lambda text: [l for l in text.splitlines() if not any(l.startswith(k + ":") for k in keys)]
    return strip(before) == strip(after)


def envelope_reference(x):
    """The chain's envelope written with scipy: comb (eq. 16, N_s = 100), |·|, 2nd-order 8 Hz low-pass."""
    b = np.zeros(101)
    b[0], b[100] = 1.0, -1.0
    return sosfilt(butter(2, 8.0, fs=FS, output="sos"), np.abs(lfilter(b / np.sqrt(2), [1.0], x)))


def test_synthetic_subject_calibration_is_written_in_place(profile):
    before = profile.read_text()
    result = calibrate(GRAPH, profile, seconds=4.0, settle=1.0)
    after = profile.read_text()
    assert unchanged_except(before, after, ("emg_rest", "emg_max")) and after.endswith(APPENDED)
    data = yaml.safe_load(after)
    assert data["emg_rest"] == pytest.approx(float(result.emg_rest[0]), rel=1e-5)
    assert data["emg_max"] == pytest.approx(float(result.emg_max[0]), rel=1e-5)
    assert "# V, EMG_0: the envelope at rest" in after.splitlines()[[l.startswith("emg_rest:") for l in after.splitlines()].index(True)]
    assert result.emg_max[0] > 10 * result.emg_rest[0]
    text = result.render()
    assert "rest" in text and "maximum" in text and "max/rest" in text and f"written to {profile}" in text
    # with these values, the subject's rest reads α ≈ 0 and a maximum contraction α ≈ 1
    for level, alpha in (("rest", 0.0), ("max", 1.0)):
        model = load_model(GRAPH, profile=str(profile), set_args=[f"chain.activation=[{{{level}: 4}}]",
                                                                  "chain.k1=0", "chain.k2=0"])
        a = Session(model, taps=["chain.normalize.out"]).run(8000).signals["chain.normalize.out"][2000:]
        assert abs(a.mean() - alpha) < 0.05


def test_from_recording_files_matches_scipy(profile, tmp_path):
    rng = np.random.default_rng(30)
    rest = 0.01 * rng.standard_normal(8000)
    top = 0.3 * rng.standard_normal(10000) + 0.02 * np.sin(2 * np.pi * 50 * np.arange(10000) / FS)
    np.savez(tmp_path / "rest.npz", signal=rest, fs=FS)
    np.save(tmp_path / "max.npy", top)
    result = calibrate(GRAPH, profile, rest=tmp_path / "rest.npz", maximum=tmp_path / "max.npy", fs=FS, settle=0.5)
    np.testing.assert_allclose(result.emg_rest, envelope_reference(rest)[1000:].mean(), rtol=1e-12)
    np.testing.assert_allclose(result.emg_max, envelope_reference(top)[1000:].mean(), rtol=1e-12)
    assert "recording" in result.rest.source and result.rest.seconds == 3.5
    np.savetxt(tmp_path / "rest.csv", rest[:, None], delimiter=",", header="emg", comments="")
    again = calibrate(GRAPH, profile, rest=tmp_path / "rest.csv", maximum=tmp_path / "max.npy", fs=FS,
                      settle=0.5, write=False)
    np.testing.assert_allclose(again.emg_rest, result.emg_rest, rtol=1e-12)


def test_from_an_mcap_session_equals_the_synthetic_measurement(profile, tmp_path):
    off = ["--set", "chain.k1=0", "--set", "chain.k2=0"]
    for level in ("rest", "max"):
        status = main(["run", str(GRAPH), "--profile", str(profile), "--duration", "4", "-q",
                       "--set", f"chain.activation=[{{{level}: 4}}]", *off,
                       "--record", str(tmp_path / f"{level}.mcap"), "--record-taps", "chain.emg_in.daq.out"])
        assert status == 0
    recorded = calibrate(GRAPH, profile, rest=tmp_path / "rest.mcap", maximum=tmp_path / "max.mcap", write=False)
    synthetic = calibrate(GRAPH, profile, seconds=4.0, write=False)
    np.testing.assert_allclose(recorded.emg_rest, synthetic.emg_rest, rtol=1e-12)
    np.testing.assert_allclose(recorded.emg_max, synthetic.emg_max, rtol=1e-12)


def test_implausible_results_are_refused_and_nothing_is_written(profile, tmp_path):
    before = profile.read_bytes()
    x = 0.05 * np.random.default_rng(2).standard_normal(6000)
    np.savez(tmp_path / "same.npz", signal=x, fs=FS)
    np.savez(tmp_path / "double.npz", signal=2 * x, fs=FS)
    with pytest.raises(UserError) as info:
        calibrate(GRAPH, profile, rest=tmp_path / "same.npz", maximum=tmp_path / "same.npz")
    assert "the maximum contraction is not clearly above rest" in str(info.value)
    with pytest.raises(UserError) as info:
        calibrate(GRAPH, profile, rest=tmp_path / "same.npz", maximum=tmp_path / "double.npz")
    assert "ratio 2" in str(info.value) and "EMG_Max ≥ 3 × EMG_0" in str(info.value)
    assert profile.read_bytes() == before
    ok = calibrate(GRAPH, profile, rest=tmp_path / "same.npz", maximum=tmp_path / "double.npz", min_ratio=1.5,
                   write=False)
    assert ok.emg_max[0] == pytest.approx(2 * ok.emg_rest[0], rel=1e-9)    # the envelope is linear in |x|
    assert profile.read_bytes() == before                                 # a dry run writes nothing


def test_bad_recordings_and_arguments_are_clear_errors(profile, tmp_path):
    bad = np.zeros(4000)
    bad[10] = np.nan
    np.savez(tmp_path / "nan.npz", signal=bad, fs=FS)
    with pytest.raises(UserError, match="nan.npz: 1 NaN sample"):
        calibrate(GRAPH, profile, rest=tmp_path / "nan.npz", maximum=tmp_path / "nan.npz")
    with pytest.raises(UserError, match="give both phases"):
        calibrate(GRAPH, profile, rest=tmp_path / "nan.npz")
    with pytest.raises(UserError, match="subject profile not found"):
        calibrate(GRAPH, tmp_path / "nobody.yaml")
    np.savez(tmp_path / "short.npz", signal=np.zeros(1500), fs=FS)
    with pytest.raises(UserError, match="less than 0.5 s is left"):
        calibrate(GRAPH, profile, rest=tmp_path / "short.npz", maximum=tmp_path / "short.npz")
    np.save(tmp_path / "x.npy", np.zeros(5000))
    with pytest.raises(UserError, match="holds no sample rate"):
        calibrate(GRAPH, profile, rest=tmp_path / "x.npy", maximum=tmp_path / "x.npy")


def test_a_profile_without_the_keys_gets_them_appended(tmp_path):
    path = tmp_path / "new.yaml"
    shutil.copy(ROOT / "graphs" / "subjects" / "subject2.yaml", path)
    text = "".join(l for l in path.read_text().splitlines(keepends=True)
                   if not l.startswith(("emg_rest:", "emg_max:")))
    path.write_text(text + "emg_rest: 0.02\nemg_max: 0.3\n")   # the graph needs values to load
    result = calibrate(GRAPH, path, seconds=3.0)
    data = yaml.safe_load(path.read_text())
    assert data["emg_rest"] == pytest.approx(float(result.emg_rest[0]), rel=1e-5)
    bare = tmp_path / "bare.yaml"
    bare.write_text(text)
    from pipeline.calibration import write_keys
    write_keys(bare, {"emg_rest": "0.01", "emg_max": "0.2"})
    assert bare.read_text() == text + "emg_rest: 0.01\nemg_max: 0.2\n"


def test_the_calibrate_command(profile, capsys):
    assert main(["calibrate", str(GRAPH), "--subject", str(profile), "--seconds", "3", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "emg_rest:" in out and "emg_max:" in out and "not written (dry run)" in out
    assert main(["calibrate", str(GRAPH), "--subject", "missing.yaml"]) == 1
    assert "subject profile not found: missing.yaml" in capsys.readouterr().err
