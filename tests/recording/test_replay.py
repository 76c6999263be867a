"""Replay as a library call (what `rehabflow replay` prints): plan, run, compare bit for bit;
and replaying a recording cut short (a crash, a full disk): what was recovered replays."""
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from pipeline.frames import decode
from pipeline.recording import load
from pipeline.recording.writer import Recorder
from pipeline.replay import plan_replay, replay
from pipeline.runtime import Session
from pipeline.validation import load_model

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "recordings" / "emg_intent-sample.mcap"
SOURCES = ["rehabflow/local/chain.emg_in.subject/out", "rehabflow/local/chain.emg_in.subject/activation",
           "rehabflow/local/chain.emg_in.subject/clean", "rehabflow/local/chain.emg_in.daq/out"]   # topics
THRESHOLD = ["chain.threshold.state", "chain.threshold.grasp_onset", "chain.threshold.release_onset"]


def test_replay_of_the_sample_through_its_graph_reproduces_every_channel():
    result = replay(SAMPLE)
    assert result.reproduced and result.differing == []
    assert sorted(result.compared) == sorted(load(SAMPLE))
    assert result.run.samples == result.plan.samples == 20000 and result.recorded_to is None


def test_replay_of_an_edit_names_what_changed_and_records_it(tmp_path):
    out = tmp_path / "edited.mcap"
    result = replay(SAMPLE, set_args=["chain.threshold.level=0.45"], record_to=out)
    assert not result.reproduced and sorted(result.differing) == sorted(THRESHOLD)
    assert len(result.compared) == len(load(SAMPLE))
    assert result.recorded_to == out
    recorded = load(out)
    assert recorded.run_options == {"replay_of": str(SAMPLE), "graph": None,
                                    "set": ["chain.threshold.level=0.45"], "map": [], "speed": None}
    for name in THRESHOLD:
        assert recorded[name].data.tobytes() == result.run.signals[name].tobytes()


def truncated_copy(path: Path, out: Path, fraction: float) -> Path:
    raw = path.read_bytes()
    out.write_bytes(raw[:int(len(raw) * fraction)])
    return out


def samples_in_complete_chunks(path: Path) -> dict:
    """Samples per topic in the messages the mcap package's own reader still yields."""
    topics, counts = {}, {}
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message) and record.channel_id in topics:
                    topic = topics[record.channel_id]
                    counts[topic] = counts.get(topic, 0) + decode(record.data).count
        except EndOfFile:
            pass
    return counts


def test_cli_replay_of_a_truncated_sample_replays_what_was_recovered(tmp_path):
    cut = truncated_copy(SAMPLE, tmp_path / "cut.mcap", 0.8)
    counts = samples_in_complete_chunks(cut)
    ends = min(counts[topic] for topic in SOURCES)    # the sources run at the base rate, 2000 Hz
    assert 0 < ends < 20000
    with pytest.warns(RuntimeWarning) as caught:
        channels = len(load(cut))
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "replay", str(cut)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert f"warning: {caught[0].message}" in proc.stderr and "the file ends early" in proc.stderr
    assert (f"the recording ends at sample {ends} ({ends / 2000:g} s of sample clock): replaying what "
            "was recovered") in proc.stdout
    assert f"replayed {ends} samples ({ends / 2000:g} s)" in proc.stdout
    assert f"{channels} of {channels} recorded channels reproduced bit for bit" in proc.stdout


def test_replay_of_a_truncated_recording_made_here(tmp_path):
    graph = tmp_path / "g.yaml"
    graph.write_text("graph: g\nrate: 1000\nframe: 10\nblocks:\n"
                     "  noise: {type: white_noise, seed: 2}\n  lp: {type: butter_lowpass, cutoff: 20.0}\n"
                     "  slow: {type: rate_transition, rate: 100}\nwires:\n  - noise -> lp -> slow\n")
    model = load_model(graph)
    whole = tmp_path / "whole.mcap"
    Session(model).run(3000, listeners=[Recorder(whole, model, {}, message_seconds=0.1, chunk_size=4096)])
    cut = truncated_copy(whole, tmp_path / "cut.mcap", 0.6)
    ends = samples_in_complete_chunks(cut)["rehabflow/local/noise/out"]
    assert 0 < ends < 3000
    with pytest.warns(RuntimeWarning, match="the file ends early"):
        result = replay(cut, maps=["noise.out=noise.out"])
    assert result.plan.recovered_samples == ends == result.plan.samples == result.run.samples
    assert result.compared == ["noise.out", "lp.out", "slow.out"] and result.reproduced
    assert len(result.run.signals["slow.out"]) == -(-ends // 10)
    assert plan_replay(load(whole), maps=["noise.out=noise.out"]).recovered_samples is None
