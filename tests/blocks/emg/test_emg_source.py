"""emg_source: the ADC of the synthetic backend against a numpy quantiser; the file backend reads
.npz/.npy/.csv exactly, resamples like scipy.signal.resample_poly when asked, and refuses bad
files with an error naming the file."""
import numpy as np
import pytest
from scipy.signal import resample_poly

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import block_graph, frame_invariance, run_block, run_graph

FS = 2000.0
SIGNAL = np.random.default_rng(21).standard_normal((600, 3)) * 0.2


def test_synthetic_backend_is_a_clipping_quantising_adc():
    u = np.random.default_rng(1).standard_normal(1000) * 0.6
    y = run_block("emg_source", {"gain": 2.0, "full_scale": 1.0, "bits": 8}, {"in": u}, rate=FS)["out"]
    lsb = 2.0 / 256
    assert np.array_equal(y, np.clip(np.round(2.0 * u / lsb) * lsb, -1.0, 1.0 - lsb))
    assert np.mean(np.abs(y) >= 1.0 - lsb) > 0.05          # some samples really clip
    ideal = run_block("emg_source", {"bits": 0}, {"in": u}, rate=FS)["out"]
    assert np.array_equal(ideal, u)


def test_synthetic_backend_samples_its_input_at_its_own_rate():
    u = np.random.default_rng(2).standard_normal(1000)
    y = run_block("emg_source", {"bits": 0}, {"in": u}, rate=FS, block_rate=500.0)["out"]
    assert np.array_equal(y, u[::4])


def file_source(path, samples=None, rate=FS, **params):
    g = block_graph("emg_source", {"backend": "file", "file": str(path), **params}, {}, rate=rate)
    return g


def test_npz_npy_and_csv_are_read_exactly(tmp_path):
    np.savez(tmp_path / "a.npz", signal=SIGNAL, fs=FS)
    np.save(tmp_path / "b.npy", SIGNAL)
    lines = ["ch1,ch2,ch3"] + [",".join(repr(float(v)) for v in row) for row in SIGNAL]
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "d.csv").write_text("\n".join(lines[1:]))               # no header
    np.savez(tmp_path / "e.npz", signal=SIGNAL[:, 0], fs=2000)          # 1-D: one channel
    for name, params, expected in (("a.npz", {}, SIGNAL), ("b.npy", {"fs": FS}, SIGNAL),
                                   ("c.csv", {"fs": FS}, SIGNAL), ("d.csv", {"fs": FS}, SIGNAL),
                                   ("e.npz", {"gain": 0.5}, 0.5 * SIGNAL[:, :1])):
        y = run_graph(file_source(tmp_path / name, **params), 600)["dut.out"]
        assert np.array_equal(y.reshape(600, -1), expected), name


def test_resampled_only_when_asked_like_resample_poly(tmp_path):
    np.savez(tmp_path / "slow.npz", signal=SIGNAL, fs=1000.0)
    with pytest.raises(UserError) as info:
        load_model(file_source(tmp_path / "slow.npz"))
    message = str(info.value)
    assert "slow.npz is sampled at 1000 Hz but this block runs at 2000 Hz" in message
    assert "resample: true" in message
    y = run_graph(file_source(tmp_path / "slow.npz", resample=True), 1200)["dut.out"]
    assert np.array_equal(y, resample_poly(SIGNAL, 2, 1, axis=0))
    np.save(tmp_path / "x.npy", SIGNAL)
    y = run_graph(file_source(tmp_path / "x.npy", fs=3000.0, resample=True), 400)["dut.out"]
    assert np.array_equal(y, resample_poly(SIGNAL, 2, 3, axis=0))


@pytest.mark.parametrize("after, expected", [
    ("zero", np.vstack([SIGNAL[:, :1], np.zeros((50, 1))])),
    ("hold", np.vstack([SIGNAL[:, :1], np.tile(SIGNAL[-1:, :1], (50, 1))])),
    ("repeat", np.vstack([SIGNAL[:, :1], SIGNAL[:50, :1]])),
])
def test_after_the_last_sample(tmp_path, after, expected):
    np.savez(tmp_path / "r.npz", signal=SIGNAL[:, 0], fs=FS)
    y = run_graph(file_source(tmp_path / "r.npz", after_end=after), 650)["dut.out"]
    assert np.array_equal(y, expected[:, 0])


def test_stop_ends_the_run_at_the_last_sample_whatever_the_frame(tmp_path):
    np.savez(tmp_path / "r.npz", signal=SIGNAL, fs=FS)
    g = file_source(tmp_path / "r.npz")
    assert len(run_graph(g, 10_000)["dut.out"]) == 600
    ok, why = frame_invariance(g, 700, frames=(1, 7, 64, 1000))
    assert ok, why


def error_of(path, **params):
    with pytest.raises(UserError) as info:
        load_model(file_source(path, **params))
    return str(info.value)


def test_bad_files_get_clear_errors_naming_the_file(tmp_path):
    assert f"{tmp_path / 'none.npz'}: no such file" in error_of(tmp_path / "none.npz")
    assert "unknown recording format '.txt'" in error_of(tmp_path / "a.txt")
    (tmp_path / "junk.npz").write_bytes(b"this is not a zip archive")
    assert "junk.npz: not a readable .npz archive" in error_of(tmp_path / "junk.npz")
    np.savez(tmp_path / "keys.npz", emg=SIGNAL, rate=FS)
    message = error_of(tmp_path / "keys.npz")
    assert "keys.npz: no 'signal' and no 'fs' in the archive (it holds 'emg', 'rate')" in message
    np.savez(tmp_path / "fs.npz", signal=SIGNAL, fs=[1.0, 2.0])
    assert "'fs' must be one number" in error_of(tmp_path / "fs.npz")
    np.savez(tmp_path / "ok.npz", signal=SIGNAL, fs=FS)
    assert "the file says fs = 2000 Hz, the block says 1000 Hz" in error_of(tmp_path / "ok.npz", fs=1000.0)
    np.save(tmp_path / "norate.npy", SIGNAL)
    assert "norate.npy: this format holds no sample rate" in error_of(tmp_path / "norate.npy")
    np.save(tmp_path / "text.npy", np.array(["a", "b"]))
    assert "text.npy: samples of dtype <U1, not numbers" in error_of(tmp_path / "text.npy", fs=FS)
    np.save(tmp_path / "wide.npy", SIGNAL.T)
    assert "more channels than samples" in error_of(tmp_path / "wide.npy", fs=FS)
    np.save(tmp_path / "cube.npy", np.zeros((10, 2, 2)))
    assert "an array of shape (10, 2, 2); expected samples × channels" in error_of(tmp_path / "cube.npy", fs=FS)
    (tmp_path / "ragged.csv").write_text("1,2\n3,4\n5\n")
    assert "ragged.csv:3: 1 columns, but the first row has 2" in error_of(tmp_path / "ragged.csv", fs=FS)
    (tmp_path / "word.csv").write_text("1,2\n3,x\n")
    assert "word.csv:2: column 2 is 'x', not a number" in error_of(tmp_path / "word.csv", fs=FS)
    (tmp_path / "empty.csv").write_text("a,b\n")
    assert "empty.csv: no samples" in error_of(tmp_path / "empty.csv", fs=FS)


def test_nan_or_infinite_samples_in_a_file_are_refused(tmp_path):
    bad = SIGNAL.copy()
    bad[120, 1] = np.nan
    bad[300, 0] = np.nan
    bad[400, 2] = np.inf
    np.savez(tmp_path / "nan.npz", signal=bad, fs=FS)
    message = error_of(tmp_path / "nan.npz")
    assert "nan.npz: 2 NaN and 1 infinite sample(s), the first at sample 120, channel 1" in message
    (tmp_path / "nan.csv").write_text("1.0\nnan\n2.0\n")
    assert "nan.csv: 1 NaN sample(s), the first at sample 1, channel 0" in error_of(tmp_path / "nan.csv", fs=FS)
