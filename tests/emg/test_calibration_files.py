"""rehabflow calibrate on the recording formats of emg_source's file backend (EDF, XDF,
OpenSignals .h5), with --channel and --stream, and both phases from one file given two time
ranges: equal to calibrating from two files cut at those ranges."""
import shutil
from pathlib import Path

import edfio
import numpy as np
import pytest

from pipeline.calibration import calibrate, parse_channel, parse_range
from pipeline.cli import main
from pipeline.errors import UserError
from tests.blocks.emg.emg_file_writers import PluxChannel, XdfStream, write_opensignals, write_xdf

ROOT = Path(__file__).resolve().parents[2]
GRAPH = ROOT / "graphs" / "emg_intent.yaml"
FS = 2000.0
DIGITAL = (-32768, 32767)
PHYSICAL = (-2000.0, 2000.0)          # uV
REST, MAXIMUM = (0.0, 5.0), (12.0, 18.0)


@pytest.fixture
def profile(tmp_path):
    path = tmp_path / "subject.yaml"
    shutil.copy(ROOT / "graphs" / "subjects" / "subject1.yaml", path)
    return path


def session_counts(seconds=20.0):
    """ADC counts of a session: rest (0–5 s, ±10 uV), a maximum contraction (12–18 s, ±1 mV), light
    activity between; and a second, quiet channel."""
    n = int(seconds * FS)
    t = np.arange(n) / FS
    rng = np.random.default_rng(40)
    scale = np.where(t < 5, 10.0, np.where((t >= 12) & (t < 18), 1000.0, 100.0))    # uV
    emg = rng.standard_normal(n) * scale
    counts = np.clip(np.round(emg / (PHYSICAL[1] - PHYSICAL[0]) * 65535), *DIGITAL).astype(np.int16)
    quiet = rng.integers(-30, 30, n).astype(np.int16)
    return counts, quiet


def write_edf(path, counts, quiet):
    signals = [edfio.EdfSignal.from_digital(c, FS, label=label, physical_dimension="uV", physical_range=PHYSICAL,
                                            digital_range=DIGITAL) for c, label in ((counts, "FDS"), (quiet, "REF"))]
    edfio.Edf(signals, data_record_duration=0.5).write(path)


def cut(x, seconds):
    return x[int(seconds[0] * FS):int(seconds[1] * FS)]


def test_one_file_with_two_ranges_equals_two_files_cut_there(profile, tmp_path):
    counts, quiet = session_counts()
    write_edf(tmp_path / "session.edf", counts, quiet)
    write_edf(tmp_path / "rest.edf", cut(counts, REST), cut(quiet, REST))
    write_edf(tmp_path / "max.edf", cut(counts, MAXIMUM), cut(quiet, MAXIMUM))
    one = calibrate(GRAPH, profile, rest=tmp_path / "session.edf", rest_range=REST,
                    maximum=tmp_path / "session.edf", max_range=MAXIMUM, channel="FDS", write=False)
    two = calibrate(GRAPH, profile, rest=tmp_path / "rest.edf", maximum=tmp_path / "max.edf", channel="FDS",
                    write=False)
    assert np.array_equal(one.emg_rest, two.emg_rest) and np.array_equal(one.emg_max, two.emg_max)
    assert np.array_equal(one.rest.envelope, two.rest.envelope)
    assert one.rest.seconds == 4.0 and one.maximum.seconds == 5.0        # after the 1 s settling
    assert one.emg_max[0] > 20 * one.emg_rest[0]
    assert "session.edf from 12 s to 18 s, channel FDS" in one.maximum.source
    by_index = calibrate(GRAPH, profile, rest=tmp_path / "rest.edf", maximum=tmp_path / "max.edf", channel=1,
                         write=False)
    assert np.array_equal(by_index.emg_max, two.emg_max)


def test_the_calibrate_command_with_ranges_channel_and_stream(profile, tmp_path, capsys):
    counts, quiet = session_counts()
    values = np.column_stack([quiet, counts]).astype(np.float32) * np.float32(0.5)    # some microvolts
    write_xdf(tmp_path / "session.xdf", [
        XdfStream("Amp", "EMG", FS, values, channels=[("REF", "microvolts"), ("FDS", "microvolts")]),
        XdfStream("Events", "Markers", 0, [["rest"], ["max"]], channel_format="string")])
    argv = ["calibrate", str(GRAPH), "--subject", str(profile), "--rest", str(tmp_path / "session.xdf"),
            "--rest-range", "0:5", "--max", str(tmp_path / "session.xdf"), "--max-range", "12:18",
            "--stream", "EMG", "--channel", "FDS"]
    before = profile.read_text()
    assert main(argv + ["--dry-run"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == f"calibration of {profile} (envelope chain.env.out, eq. 17)"
    assert lines[1].startswith("  rest ") and "over 4 s; recording" in lines[1]
    assert "session.xdf from 0 s to 5 s, channel FDS, stream EMG)" in lines[1]
    assert lines[2].startswith("  maximum ") and "from 12 s to 18 s" in lines[2]
    assert lines[3].startswith("  max/rest ") and lines[4].startswith("  emg_rest: ")
    assert lines[5].startswith("  emg_max: ") and lines[6] == "not written (dry run)"
    assert profile.read_text() == before
    direct = calibrate(GRAPH, profile, rest=tmp_path / "session.xdf", rest_range=REST, write=False,
                       maximum=tmp_path / "session.xdf", max_range=MAXIMUM, stream="EMG", channel="FDS")
    assert f"emg_rest: {direct.emg_rest[0]:.6g}" in out and f"emg_max: {direct.emg_max[0]:.6g}" in out
    assert main(argv) == 0 and f"written to {profile}" in capsys.readouterr().out


def test_an_opensignals_recording_resampled_to_the_graph_rate(profile, tmp_path):
    rng = np.random.default_rng(41)
    quiet = np.round(32768 + rng.standard_normal(6000) * 20).astype(np.uint16)       # 1 kHz, 6 s
    strong = np.round(32768 + rng.standard_normal(6000) * 3000).astype(np.uint16)
    devices = {"00:07:80:3B:46:61": [PluxChannel(1, np.concatenate([quiet, strong]), "PORT1_CHN1")]}
    write_opensignals(tmp_path / "plux.h5", devices, rate=1000)
    result = calibrate(GRAPH, profile, rest=tmp_path / "plux.h5", rest_range=(0, 6), resample=True,
                       maximum=tmp_path / "plux.h5", max_range=(6, None), write=False)
    assert result.emg_max[0] > 50 * result.emg_rest[0]
    with pytest.raises(UserError, match="plux.h5 is sampled at 1000 Hz but this block runs at 2000 Hz"):
        calibrate(GRAPH, profile, rest=tmp_path / "plux.h5", maximum=tmp_path / "plux.h5", write=False)


def test_bad_ranges_channels_and_options_are_clear_errors(profile, tmp_path, capsys):
    counts, quiet = session_counts(seconds=8.0)
    write_edf(tmp_path / "short.edf", counts, quiet)
    with pytest.raises(UserError) as info:
        calibrate(GRAPH, profile, rest=tmp_path / "short.edf", rest_range=REST, channel="FDS",
                  maximum=tmp_path / "short.edf", max_range=MAXIMUM)
    assert "short.edf: start 12 s is past the recording's end (8 s)" in str(info.value)
    assert "--max-range" in info.value.render()
    with pytest.raises(UserError) as info:
        calibrate(GRAPH, profile, rest=tmp_path / "short.edf", maximum=tmp_path / "short.edf", channel="EMG")
    assert "short.edf has no channel named 'EMG'; its channels: 1 'FDS' (uV, 2000 Hz), 2 'REF'" in str(info.value)
    assert "--channel" in info.value.render()
    with pytest.raises(UserError, match="--rest-range reads from a recording, but the synthetic subject"):
        calibrate(GRAPH, profile, rest_range=REST)
    for text in ("5", "a:b", "5:2", "-1:3", "0:inf"):
        with pytest.raises(UserError, match="--rest-range"):
            parse_range(text, "--rest-range")
    assert parse_range("12:", "--max-range") == (12.0, None) and parse_range(":5", "--rest-range") == (0.0, 5.0)
    assert parse_channel("FDS") == "FDS" and parse_channel("2") == 2 and parse_channel("1, FDS") == [1, "FDS"]
    assert main(["calibrate", str(GRAPH), "--subject", str(profile), "--rest", str(tmp_path / "short.edf"),
                 "--max", str(tmp_path / "short.edf"), "--rest-range", "x"]) == 1
    assert "--rest-range 'x': not a time range" in capsys.readouterr().err
