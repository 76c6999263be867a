"""rehabflow view / export --format rrd: a recording streamed into rerun with its graph's
layout; the overview of a long one decimated to min/max pairs; damaged input reported."""
import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main as cli_main
from pipeline.recording import load
from pipeline.view.convert import convert
from pipeline.view.decimate import MinMaxDecimator
from pipeline.view.sinks import Targets

from .rrd import blueprint_count, scalars, texts

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "recordings" / "emg_intent-sample.mcap"


def test_export_rrd_holds_every_sample_of_the_layout(tmp_path, capsys):
    out = tmp_path / "sample.rrd"
    assert cli_main(["export", str(SAMPLE), "--format", "rrd", "-o", str(out)]) == 0
    assert f"wrote 7 signals in 6 panels to {out}" in capsys.readouterr().out
    rec = load(SAMPLE)
    assert blueprint_count(out) == 1
    for name in ("chain.emg_in.daq.out", "chain.normalize.out", "chain.law.current"):
        t, rows = scalars(out, "/" + name.replace(".", "/"))
        sig = rec[name]
        assert np.allclose(t, sig.t) and np.array_equal(rows.reshape(sig.data.shape), sig.data)


def test_a_long_recording_is_shown_as_a_min_max_overview(tmp_path):
    out = tmp_path / "overview.rrd"
    done = convert(SAMPLE, Targets(rrd=out), max_points=20_000)
    done.close()
    rec = load(SAMPLE)
    # 4 line signals at 2 kHz for 10 s (+ 2 × 20 Hz): 2 rows per bucket, all within the budget
    assert done.bucket_seconds == pytest.approx(2 * 10.0 * 6 / 20_000)
    bucket = int(round(done.bucket_seconds * 2000))
    raw = rec["chain.emg_in.daq.out"].data
    t, rows = scalars(out, "/chain/emg_in/daq/out")
    whole = len(raw) // bucket
    expected = np.stack([raw[:whole * bucket].reshape(whole, bucket).min(axis=1),
                         raw[:whole * bucket].reshape(whole, bucket).max(axis=1)], axis=1).reshape(-1)
    assert np.array_equal(rows[:2 * whole, 0], expected)
    assert np.allclose(t[:2 * whole:2], np.arange(whole) * bucket / 2000.0)
    assert 2 * whole <= len(rows) <= 2 * whole + 2
    # the 20 Hz current is slower than two samples per bucket: sent as it is
    assert len(scalars(out, "/chain/law/current")[0]) == len(rec["chain.law.current"].data)
    # onsets are found in the full-rate samples whatever the overview
    flag = rec["chain.threshold.grasp_onset"].data.astype(bool)
    onsets = np.flatnonzero(flag & ~np.concatenate([[False], flag[:-1]])) / 2000.0
    assert np.allclose(scalars(out, "/events/chain/threshold/grasp_onset")[0], onsets)


def test_a_stretch_at_full_resolution(tmp_path):
    out = tmp_path / "stretch.rrd"
    done = convert(SAMPLE, Targets(rrd=out), start=2.0, end=3.5, max_points=20_000)
    done.close()
    assert done.bucket_seconds is None            # 1.5 s fits the budget
    t, rows = scalars(out, "/chain/emg_in/daq/out")
    raw = load(SAMPLE)["chain.emg_in.daq.out"].data
    assert np.allclose(t, np.arange(4000, 7000) / 2000.0) and np.array_equal(rows[:, 0], raw[4000:7000])


def test_the_decimator_keeps_the_envelope_across_batches():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(1003, 2))
    d = MinMaxDecimator(10, 100.0)
    parts = [d.add(0, x[:317]), d.add(317, x[317:700]), d.add(700, x[700:]), d.flush()]
    t = np.concatenate([p[0] for p in parts])
    rows = np.vstack([p[1] for p in parts if len(p[1])])
    assert len(rows) == 2 * 101
    for b in range(100):
        block = x[10 * b:10 * b + 10]
        assert np.array_equal(rows[2 * b], block.min(axis=0)) and np.array_equal(rows[2 * b + 1], block.max(axis=0))
        assert t[2 * b] == pytest.approx(b / 10) and t[2 * b + 1] == pytest.approx(b / 10 + 0.05)
    assert np.array_equal(rows[-1], x[1000:].max(axis=0))


def test_a_truncated_recording_is_shown_as_far_as_it_goes(tmp_path, capsys):
    cut = tmp_path / "cut.mcap"
    data = SAMPLE.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    out = tmp_path / "cut.rrd"
    assert cli_main(["view", str(cut), "--rrd", str(out), "--web", "--web-port", "0", "--serve-seconds", "0"]) == 0
    shown = capsys.readouterr()
    assert "warning:" in shown.err and "the file ends early" in shown.err and "shown as far as it goes" in shown.err
    t, rows = scalars(out, "/chain/emg_in/daq/out")
    raw = load(SAMPLE)["chain.emg_in.daq.out"].data
    assert 0 < len(t) < len(raw) and np.array_equal(rows[:, 0], raw[: len(t)])
    assert texts(out, "/text/viewer") == []


def test_not_a_recording_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "graph.mcap"
    shutil.copy(ROOT / "graphs" / "basics_demo.yaml", bad)
    assert cli_main(["view", str(bad), "--rrd", str(tmp_path / "x.rrd")]) == 1
    err = capsys.readouterr().err
    assert "is not an MCAP file" in err and "Traceback" not in err
    assert cli_main(["view", str(tmp_path / "missing.mcap")]) == 1
    assert "recording not found" in capsys.readouterr().err


def test_viewing_an_invalid_graph_gives_its_diagnostics(capsys):
    bad = ROOT / "tests" / "bad_graphs" / "15_algebraic_loop.yaml"
    assert cli_main(["run", str(bad), "--rrd", "unused.rrd"]) == 1
    err = capsys.readouterr().err
    assert "algebraic loop" in err and "15_algebraic_loop.yaml:" in err
    assert not Path("unused.rrd").exists()
