"""Recordings in the tools people already use: Foxglove's JSON channels, decoded with the
standard mcap reader and checked against their own JSON schema, sample for sample."""
import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.well_known import MessageEncoding, SchemaEncoding

from pipeline.cli import main as cli_main
from pipeline.recording import load
from pipeline.runner import run

GRAPH = """\
graph: fox
rate: 1000
frame: 10
duration: 0.5
blocks:
  sine:  {type: sine_wave, frequency: 3.0}
  two:   {type: gain, gain: [1.0, -2.0]}
  slow:  {type: rate_transition, rate: 100}
  bad:   {type: gain, gain: .inf}
wires:
  - sine -> two
  - sine -> slow
  - sine -> bad
"""


def decoded(path) -> dict:
    """topic -> [(log time, message dict)], every message validated against its channel's schema."""
    out = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding != MessageEncoding.JSON:
                continue
            assert schema.encoding == SchemaEncoding.JSONSchema
            body = json.loads(message.data)
            jsonschema.validate(body, json.loads(schema.data))
            assert body["timestamp"]["sec"] * 10**9 + body["timestamp"]["nsec"] == message.log_time
            out.setdefault(channel.topic, []).append((message.log_time, body))
    return out


@pytest.fixture
def recording(tmp_path):
    graph = tmp_path / "fox.yaml"
    graph.write_text(GRAPH)
    out = tmp_path / "fox.mcap"
    report = run(graph, record=out, foxglove=True, taps=["sine.out", "two.out", "slow.out", "bad.out"])
    return out, report.result.signals


def check(messages: dict, signals: dict):
    sine = messages["/sine/out"]
    assert [b["sample"] for _, b in sine] == list(range(500))
    assert np.array_equal([b["value"] for _, b in sine], signals["sine.out"])
    start = sine[0][0]
    assert all(t - start == k * 1_000_000 for k, (t, _) in enumerate(sine))     # the sample clock, 1 ms
    assert np.array_equal([b["values"] for _, b in messages["/two/out"]], signals["two.out"])
    slow = messages["/slow/out"]
    assert len(slow) == 50 and all(t - start == k * 10_000_000 for k, (t, _) in enumerate(slow))
    assert all(b["value"] is None for _, b in messages["/bad/out"])              # NaN and ±inf as null


def test_record_time_channels_decode_with_the_standard_reader(recording):
    path, signals = recording
    check(decoded(path), signals)
    assert np.array_equal(load(path)["sine.out"].data, signals["sine.out"])     # the frames are there too


def test_export_writes_them_from_a_recording(recording, tmp_path, capsys):
    path, signals = recording
    plain = tmp_path / "plain.mcap"
    run(tmp_path / "fox.yaml", record=plain)
    out = tmp_path / "plain-foxglove.mcap"
    assert cli_main(["export", str(plain), "--format", "foxglove"]) == 0
    assert f"wrote 1550 JSON messages (one per sample) to {out}" in capsys.readouterr().out
    check(decoded(out), signals)


def test_export_can_thin_long_signals(recording, tmp_path):
    path, signals = recording
    out = tmp_path / "thin.mcap"
    assert cli_main(["export", str(path), "--format", "foxglove", "--max-rate", "100", "-o", str(out),
                     "--tap", "sine.out"]) == 0
    sine = decoded(out)["/sine/out"]
    assert [b["sample"] for _, b in sine] == list(range(0, 500, 10))
    assert np.array_equal([b["value"] for _, b in sine], signals["sine.out"][::10])


def test_export_names_an_unknown_signal(recording, tmp_path, capsys):
    path, _ = recording
    assert cli_main(["export", str(path), "--format", "foxglove", "--tap", "sine.outt",
                     "-o", str(tmp_path / "x.mcap")]) == 1
    assert "has no signal 'sine.outt'" in capsys.readouterr().err
    assert not Path(tmp_path / "x.mcap").exists()


def test_foxglove_needs_record(tmp_path, capsys):
    graph = tmp_path / "fox.yaml"
    graph.write_text(GRAPH)
    assert cli_main(["run", str(graph), "--foxglove"]) == 1
    assert "--foxglove needs --record" in capsys.readouterr().err
