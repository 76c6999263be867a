"""emg_source's file backend on the formats EMG comes in: EDF/BDF written with edfio's own
writer, XDF written by the specification (tests/blocks/emg/emg_file_writers.py), OpenSignals
.h5 written with h5py in the real file's layout, and the real ../shared/data/bsnb_emg_bursts.h5.
Each is read back through a graph run and compared sample for sample with the values written,
converted to volts here with numpy by the format's documented formula; bad files, channels,
streams and units are refused before the run, with the graph's file:line, the block and the
allowed values."""
import sys
from pathlib import Path

import edfio
import h5py
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.testing import block_graph, run_graph
from pipeline.validation import load_model
from tests.blocks.emg.emg_file_writers import PluxChannel, XdfStream, write_opensignals, write_xdf

FS = 2000.0
N = 3000
ROOT = Path(__file__).resolve().parents[3]
REAL = ROOT.parent / "shared" / "data" / "bsnb_emg_bursts.h5"     # its README: mV = raw·3.0/2^bits − 1.5
EDF_DIGITAL = (-32768, 32767)
BDF_DIGITAL = (-8388608, 8388607)


def source(path, rate=FS, **params):
    return block_graph("emg_source", {"backend": "file", "file": str(path), **params}, {}, rate=rate)


def played(path, rate=FS, **params):
    """The block's output over the whole recording (the run stops at its last sample)."""
    y = run_graph(source(path, rate, **params), 10 ** 6)["dut.out"]
    return y.reshape(len(y), -1)


def error_of(path, rate=FS, **params) -> str:
    with pytest.raises(UserError) as info:
        load_model(source(path, rate, **params))
    return str(info.value)


def edf_physical(digital, physical_range, digital_range):
    """The EDF specification's calibration: pmin + (d − dmin)·(pmax − pmin)/(dmax − dmin)."""
    (pmin, pmax), (dmin, dmax) = physical_range, digital_range
    return pmin + (digital.astype(np.float64) - dmin) * (pmax - pmin) / (dmax - dmin)


def assert_within_lsb(y, expected, lsb):
    # edfio computes (d + offset)·gain, the test the specification's form: the same values up to
    # rounding, far below a millionth of the quantisation step
    assert y.shape == expected.shape
    worst = np.max(np.abs(y - expected) / lsb)
    assert worst <= 1e-6, f"{worst} LSB apart"


def digital(seed, n=N, bounds=EDF_DIGITAL, dtype=np.int16):
    return np.random.default_rng(seed).integers(bounds[0], bounds[1] + 1, n).astype(dtype)


@pytest.fixture
def edf_file(tmp_path):
    """Two EMG signals at 2 kHz (uV, mV) and an accelerometer at 500 Hz; records of 0.5 s."""
    fpl, edc, acc = digital(1), digital(2), digital(3, n=N // 4)
    signals = [
        edfio.EdfSignal.from_digital(fpl, FS, label="EMG FPL", physical_dimension="uV",
                                     physical_range=(-5000, 5000), digital_range=EDF_DIGITAL),
        edfio.EdfSignal.from_digital(edc, FS, label="EMG EDC", physical_dimension="mV",
                                     physical_range=(-2.5, 7.5), digital_range=EDF_DIGITAL),
        edfio.EdfSignal.from_digital(acc, FS / 4, label="ACC", physical_dimension="g",
                                     physical_range=(-8, 8), digital_range=EDF_DIGITAL),
    ]
    path = tmp_path / "session.edf"
    edfio.Edf(signals, data_record_duration=0.5).write(path)
    volts = np.column_stack([edf_physical(fpl, (-5000, 5000), EDF_DIGITAL) * 1e-6,
                             edf_physical(edc, (-2.5, 7.5), EDF_DIGITAL) * 1e-3])
    lsb = np.array([10000 / 65535 * 1e-6, 10 / 65535 * 1e-3])
    return path, volts, lsb


def test_edf_channels_by_name_or_index_in_volts_at_the_file_rate(edf_file):
    path, volts, lsb = edf_file
    assert_within_lsb(played(path, channel=["EMG FPL", "EMG EDC"]), volts, lsb)
    assert_within_lsb(played(path, channel=2), volts[:, 1:], lsb[1])
    assert_within_lsb(played(path, channel=[2, "EMG FPL"]), volts[:, ::-1], lsb[::-1])
    assert_within_lsb(played(path, channel="EMG FPL", gain=2.0), 2.0 * volts[:, :1], 2.0 * lsb[0])
    # start/end cut seconds of the file: samples round(start·fs) … round(end·fs) − 1
    assert_within_lsb(played(path, channel=1, start=0.25, end=1.0), volts[500:2000, :1], lsb[0])
    assert_within_lsb(played(path, channel=1, start=1.0), volts[2000:, :1], lsb[0])


def test_edf_rate_and_units_are_checked_before_the_run(edf_file):
    path, _, _ = edf_file
    message = error_of(path)             # every channel: they do not share a rate
    assert "session.edf: the channels have different rates" in message
    assert "3 'ACC' (g, 500 Hz)" in message and "1 'EMG FPL' (uV, 2000 Hz)" in message
    message = error_of(path, channel="ACC")
    assert "channel 3 'ACC' (g, 500 Hz): the unit 'g' is not a voltage" in message
    assert "allowed: a voltage: V, mV, uV (µV), nV" in message
    message = error_of(path, channel="EMG X")
    assert "session.edf has no channel named 'EMG X'; its channels: 1 'EMG FPL' (uV, 2000 Hz), " \
           "2 'EMG EDC' (mV, 2000 Hz), 3 'ACC' (g, 500 Hz)" in message
    assert "session.edf has no channel 4: it has 3" in error_of(path, channel=4)
    assert "a .edf file has no streams to choose from" in error_of(path, channel=1, stream="EMG")
    message = error_of(path, rate=1000.0, channel=1)
    assert "session.edf is sampled at 2000 Hz but this block runs at 1000 Hz" in message
    assert played(path, rate=1000.0, channel=1, resample=True).shape == (N // 2, 1)
    assert "end 2 s is past the recording's end (1.5 s)" in error_of(path, channel=1, end=2.0)
    assert "end 0.5 s is not after start 1 s" in error_of(path, channel=1, start=1.0, end=0.5)


def test_bdf_24_bit_in_volts(tmp_path):
    d = digital(4, bounds=BDF_DIGITAL, dtype=np.int32)
    signal = edfio.BdfSignal.from_digital(d, FS, label="EMG", physical_dimension="V",
                                          physical_range=(-0.4, 0.4), digital_range=BDF_DIGITAL)
    edfio.Bdf([signal], data_record_duration=0.5).write(tmp_path / "biosemi.bdf")
    expected = edf_physical(d, (-0.4, 0.4), BDF_DIGITAL)[:, None]
    assert_within_lsb(played(tmp_path / "biosemi.bdf"), expected, 0.8 / 16777215)
    (tmp_path / "edf.bdf").write_bytes((tmp_path / "biosemi.bdf").read_bytes().replace(b"\xffBIOSEMI", b"0       ", 1))
    assert "edf.bdf: not a BDF file" in error_of(tmp_path / "edf.bdf")


def test_truncated_or_unreadable_edf_is_refused(edf_file, tmp_path):
    path, _, _ = edf_file
    data = path.read_bytes()
    (tmp_path / "cut.edf").write_bytes(data[:-1000])
    message = error_of(tmp_path / "cut.edf", channel=1)
    assert "cut.edf: truncated or damaged (Incomplete data record at the end of the EDF file" in message
    (tmp_path / "header.edf").write_bytes(data[:300])
    assert "header.edf: not a readable EDF file" in error_of(tmp_path / "header.edf")
    (tmp_path / "text.edf").write_text("not an EDF file at all")
    assert "text.edf: not an EDF file" in error_of(tmp_path / "text.edf")


def xdf_session(tmp_path, **emg):
    """An EMG stream (float32, µV and mV), one without channel metadata (int16), and markers."""
    rng = np.random.default_rng(5)
    emg_values = (rng.standard_normal((N, 2)) * 200).astype(np.float32)
    raw = rng.integers(-2000, 2000, (N, 3)).astype(np.int16)
    streams = [XdfStream("Amp EMG", "EMG", FS, emg_values, channels=[("FPL", "microvolts"), ("EDC", "mV")],
                         **emg),
               XdfStream("Glove", "Bend", FS, raw, channel_format="int16"),
               XdfStream("Events", "Markers", 0, [["grasp"], ["release"]], channel_format="string")]
    path = tmp_path / "session.xdf"
    write_xdf(path, streams)
    return path, emg_values, raw


def test_xdf_stream_and_channel_by_name_type_or_index_in_volts(tmp_path):
    path, emg, raw = xdf_session(tmp_path)
    volts = np.column_stack([emg[:, 0].astype(np.float64) * 1e-6, emg[:, 1].astype(np.float64) * 1e-3])
    assert np.array_equal(played(path, stream="Amp EMG"), volts)
    assert np.array_equal(played(path, stream="EMG", channel="EDC"), volts[:, 1:])
    assert np.array_equal(played(path, stream="EMG", channel=[2, 1]), volts[:, ::-1])
    # no unit in the metadata: microvolts assumed (and said so in the channel listing)
    assert np.array_equal(played(path, stream="Glove"), raw.astype(np.float64) * 1e-6)
    message = error_of(path, stream="Glove", channel="thumb")
    assert "1 (no unit: microvolts assumed, 2000 Hz)" in message


def test_xdf_bad_streams_channels_and_units(tmp_path):
    path, _, _ = xdf_session(tmp_path)
    message = error_of(path)
    assert "session.xdf holds 3 streams: 'Amp EMG' (2 channels, type 'EMG', 2000 Hz), " \
           "'Glove' (3 channels, type 'Bend', 2000 Hz), 'Events' (0 channels, type 'Markers')" in message
    assert "allowed: stream: the name or type of one of them" in message
    assert "session.xdf has no stream named 'EEG' (or of that type); it holds 'Amp EMG'" in error_of(path, stream="EEG")
    assert "stream 'Events' holds text (markers), not samples" in error_of(path, stream="Markers")
    message = error_of(path, stream="EMG", channel="ECR")
    assert "has no channel named 'ECR'; its channels: 1 'FPL' (microvolts, 2000 Hz), 2 'EDC' (mV, 2000 Hz)" in message
    write_xdf(tmp_path / "irregular.xdf", [XdfStream("Amp", "EMG", 0, np.zeros((10, 1)))])
    assert "stream 'Amp' has an irregular rate (nominal_srate 0)" in error_of(tmp_path / "irregular.xdf")
    write_xdf(tmp_path / "force.xdf", [XdfStream("Force", "Force", FS, np.zeros((10, 1)), channels=[("Fz", "N")])])
    assert "channel 1 'Fz' (N, 2000 Hz): the unit 'N' is not a voltage" in error_of(tmp_path / "force.xdf")
    assert "session.xdf is sampled at 2000 Hz but this block runs at 1000 Hz" in error_of(path, rate=1000.0,
                                                                                          stream="EMG")


def test_truncated_or_unreadable_xdf_is_refused(tmp_path):
    path, _, _ = xdf_session(tmp_path)
    data = path.read_bytes()
    (tmp_path / "cut.xdf").write_bytes(data[:len(data) // 2])
    assert "cut.xdf: truncated or damaged: the chunk at byte" in error_of(tmp_path / "cut.xdf", stream="EMG")
    xdf_session(tmp_path, footer_count=N + 100)     # the footer counts samples that are not there
    assert f"stream 'Amp EMG' holds {N} samples but its footer says {N + 100} were recorded" in error_of(
        path, stream="EMG")
    (tmp_path / "text.xdf").write_text("not XDF")
    assert "text.xdf: not a readable XDF file" in error_of(tmp_path / "text.xdf")


def opensignals_volts(raw, bits):
    """The README's conversion: mV = raw·3.0/2^bits − 1.5, then V = mV / 1000."""
    return (raw.astype(np.float64) * 3.0 / 2.0 ** bits - 1.5) / 1000.0


def plux_file(tmp_path, name="plux.h5", bits=16, **options):
    rng = np.random.default_rng(6)
    first = rng.integers(0, 2 ** bits, (2, N)).astype(np.uint16)
    second = rng.integers(0, 2 ** bits, N).astype(np.uint16)
    devices = {"00:07:80:3B:46:61": [PluxChannel(1, first[0], "PORT1_CHN1"),
                                     PluxChannel(3, first[1], "PORT3_CHN1", sensor="ECG")],
               "00:07:80:0F:30:C4": [PluxChannel(2, second, "PORT2_CHN1")]}
    write_opensignals(tmp_path / name, devices, rate=int(FS), bits=bits, **options)
    return tmp_path / name, first, second


def test_opensignals_emg_channels_in_volts(tmp_path):
    path, first, second = plux_file(tmp_path, bits=12)
    assert np.array_equal(played(path, stream="00:07:80:3B:46:61", channel="PORT1_CHN1"),
                          opensignals_volts(first[0], 12)[:, None])
    assert np.array_equal(played(path, stream="00:07:80:3B:46:61", channel="channel_1"),
                          opensignals_volts(first[0], 12)[:, None])
    assert np.array_equal(played(path, stream="00:07:80:0F:30:C4"), opensignals_volts(second, 12)[:, None])


def test_opensignals_bad_devices_channels_and_sensors(tmp_path):
    path, _, _ = plux_file(tmp_path)
    message = error_of(path)
    assert "plux.h5 holds 2 devices: '00:07:80:0F:30:C4' (1 channel, 2000 Hz), " \
           "'00:07:80:3B:46:61' (2 channels, 2000 Hz)" in message
    assert "plux.h5 has no device 'AA:BB'; it holds '00:07:80:0F:30:C4'" in error_of(path, stream="AA:BB")
    message = error_of(path, stream="00:07:80:3B:46:61")      # both channels: one is an ECG sensor
    assert "channel 2 'channel_3' / 'PORT3_CHN1' (ADC counts, 16 bit, sensor ECG, 2000 Hz): a ECG sensor: " \
           "only EMG sensor channels are converted" in message
    path, _, _ = plux_file(tmp_path, "short.h5", nsamples=N + 1)
    message = error_of(path, stream="00:07:80:3B:46:61", channel=1)    # the file is checked whole
    assert f"short.h5: 00:07:80:0F:30:C4/raw/channel_2 holds {N} samples but the device says " \
           f"nsamples = {N + 1} (truncated?)" in message
    path, _, _ = plux_file(tmp_path, "bitalino.h5", device="bitalino_rev")
    assert "a BITalino EMG sensor has another transfer function" in error_of(path, stream="00:07:80:0F:30:C4")
    (tmp_path / "cut.h5").write_bytes((tmp_path / "plux.h5").read_bytes()[:4000])
    assert "cut.h5: not a readable HDF5 file, or truncated" in error_of(tmp_path / "cut.h5")
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.create_dataset("emg", data=np.zeros(10))
    assert "other.h5: not an OpenSignals file" in error_of(tmp_path / "other.h5")


@pytest.mark.skipif(not REAL.is_file(), reason=f"the real recording {REAL} is not here (../shared/data)")
def test_the_real_opensignals_recording_at_its_rate_in_volts():
    with h5py.File(REAL, "r") as f:
        device = f["00:07:80:3B:46:61"]
        rate, bits = float(device.attrs["sampling rate"]), int(device.attrs["resolution"][0])
        raw = device["raw/channel_3"][:, 0]
    assert rate == 1000.0 and bits == 16 and len(raw) == 28519
    y = played(REAL, rate=1000.0)
    assert np.array_equal(y, opensignals_volts(raw, bits)[:, None])
    assert np.abs(y).max() < 1.5e-3        # ±1.5 mV: the sensor's range, in volts
    assert "bsnb_emg_bursts.h5 is sampled at 1000 Hz but this block runs at 2000 Hz" in error_of(REAL)


def test_a_missing_reader_names_the_extra(tmp_path, monkeypatch, edf_file):
    path, _, _ = edf_file
    monkeypatch.setitem(sys.modules, "edfio", None)      # as if it were not installed
    message = error_of(path, channel=1)
    assert "reading .edf files needs the 'edfio' package, which is not installed" in message
    assert "pip install 'rehabflow[emg-files]'" in message


def test_errors_point_at_the_graph_file_line_and_block(tmp_path, edf_file):
    path, _, _ = edf_file
    graph = tmp_path / "replay.yaml"
    graph.write_text("graph: replay\nrate: 2000\nblocks:\n  emg:\n    type: emg_source\n    backend: file\n"
                     f"    file: {path.name}\n    channel: EMG X\n")
    with pytest.raises(UserError) as info:
        load_model(str(graph))
    message = info.value.render()
    assert f"{graph}:8:14" in message and "block: emg" in message
    assert "allowed: a channel's name or its 1-based index, as listed" in message


def test_channel_must_be_a_name_or_an_index_and_only_for_the_file_backend(tmp_path, edf_file):
    path, _, _ = edf_file
    assert "expected a channel's name or 1-based index" in error_of(path, channel=[True])
    assert "expected a channel's name or 1-based index" in error_of(path, channel=1.5)
    g = block_graph("emg_source", {"channel": 1}, {"in": np.zeros(10)}, rate=FS)
    with pytest.raises(UserError, match="'channel' picks from a recording, but the backend is synthetic"):
        load_model(g)


def test_csv_and_npz_channels_by_name_or_index(tmp_path):
    signal = np.random.default_rng(7).standard_normal((400, 3))
    lines = ["FPL,EDC,ECR"] + [",".join(repr(float(v)) for v in row) for row in signal]
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n")
    assert np.array_equal(played(tmp_path / "c.csv", fs=FS, channel=["ECR", 1]), signal[:, [2, 0]])
    np.savez(tmp_path / "a.npz", signal=signal, fs=FS)
    assert np.array_equal(played(tmp_path / "a.npz", channel=2), signal[:, 1:2])
    assert "a.npz has no channel 4: it has 3 (1 (V, 2000 Hz), 2 (V, 2000 Hz), 3 (V, 2000 Hz))" in error_of(
        tmp_path / "a.npz", channel=4)
