"""Recordings: MCAP files written by the recorder, read back, replayed, repaired, compared."""
import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.recording import load
from pipeline.recording.diff import diff
from pipeline.recording.repair import repair
from pipeline.recording.writer import Recorder
from pipeline.replay import plan_replay
from pipeline.changes import ParamChange
from pipeline.runtime import Session

ROOT = Path(__file__).resolve().parents[2]

GRAPH = """\
graph: rec_demo
rate: 1000
frame: 10
duration: 2.0
blocks:
  noise: {type: white_noise, seed: 5, variance: 0.5}
  sine:  {type: sine_wave, frequency: 3.0}
  mix:   {type: sum, signs: "++"}
  lp:    {type: butter_lowpass, cutoff: ${cutoff}, order: 2}
  slow:  {type: rate_transition, rate: 100}
  gain:  {type: gain, gain: 2.0}
wires:
  - noise -> mix.in1
  - sine -> mix.in2
  - mix -> lp -> slow -> gain
"""


@pytest.fixture
def graph_dir(tmp_path):
    (tmp_path / "rec_demo.yaml").write_text(GRAPH + "profile: p.yaml\n")
    (tmp_path / "p.yaml").write_text("cutoff: 30.0\n")
    return tmp_path


def record(graph_dir, out, changes=(), set_args=(), samples=2000):
    model = load_model(graph_dir / "rec_demo.yaml", set_args=list(set_args))
    session = Session(model)
    recorder = Recorder(out, model, {"set": list(set_args)})
    result = session.run(samples, listeners=[recorder], changes=list(changes))
    return result


def test_recorded_signals_equal_the_run_bit_for_bit(graph_dir, tmp_path):
    out = tmp_path / "a.mcap"
    result = record(graph_dir, out, changes=[ParamChange(700, "gain", "gain", 3.0)])
    rec = load(out)
    assert set(rec.signals) == set(result.signals)
    for name, data in result.signals.items():
        sig = rec.signals[name]
        assert sig.data.dtype == data.dtype and sig.data.tobytes() == data.tobytes(), name
        assert sig.rate == result.rates[name]
        assert np.array_equal(sig.index, np.arange(len(data)))
        assert not sig.gaps
    assert rec.signals["slow.out"].rate == 100.0 and len(rec.signals["slow.out"].index) == 200
    assert rec.changes == [ParamChange(700, "gain", "gain", 3.0)]
    info = rec.info
    versions = json.loads(info["versions"])
    assert {"rehabflow", "numpy", "numba", "llvmlite"} <= set(versions)
    assert json.loads(info["seeds"]) == {"noise.seed": "5"}
    assert info["graph_file"] == "rec_demo.yaml" and info["profile_file"] == "p.yaml"
    assert rec.attachments["rec_demo.yaml"].decode().startswith("graph: rec_demo")
    assert rec.attachments["p.yaml"] == b"cutoff: 30.0\n"
    assert rec.resolved["blocks"]["lp"]["params"]["cutoff"] == 30.0
    assert set(rec.metadata["rehabflow.blocks"]) >= {"white_noise", "butter_lowpass"}
    assert rec.metadata["rehabflow.end"]["outcome"] == "complete"


def test_the_standard_mcap_reader_lists_channels_and_schemas(graph_dir, tmp_path):
    from mcap.reader import make_reader
    out = tmp_path / "a.mcap"
    record(graph_dir, out)
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic for c in summary.channels.values()}
        assert "rehabflow/local/lp/out" in topics and "rehabflow/local/slow/out" in topics
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["rehabflow.Frame"].encoding == "rehabflow-frame-layout"
        assert json.loads(schemas["rehabflow.Frame"].data)["header_bytes"] == 48
        assert summary.statistics.message_count > 0 and summary.chunk_indexes
        # log time is the wall clock, publish time the sample clock
        msgs = [m for _, c, m in reader.iter_messages(topics=["rehabflow/local/lp/out"])]
        assert abs(msgs[0].log_time / 1e9 - time.time()) < 600
        from pipeline.frames import decode
        firsts = [decode(m.data).first for m in msgs]
        assert firsts[0] == 0 and firsts == sorted(firsts)
        assert [m.publish_time for m in msgs] == [round(f / 1000.0 * 1e9) for f in firsts]


def test_replay_through_the_unchanged_graph_is_bit_identical(graph_dir, tmp_path):
    out = tmp_path / "a.mcap"
    record(graph_dir, out, changes=[ParamChange(500, "gain", "gain", 0.5)])
    rec = load(out)
    plan = plan_replay(rec, maps=["noise.out=noise.out"])
    assert plan.substituted == {"noise": {"out": "noise.out"}}
    assert plan.model.blocks["noise"].cls.type == "recorded_signal"
    replayed = Session(plan.model).run(plan.samples, changes=rec.changes).signals
    for name, sig in rec.signals.items():
        assert replayed[name].tobytes() == sig.data.tobytes(), name


def test_replay_through_an_edited_graph_changes_only_what_is_downstream(graph_dir, tmp_path):
    out_a, out_b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    record(graph_dir, out_a)
    rec = load(out_a)
    edited = tmp_path / "edited.yaml"
    edited.write_text(GRAPH.replace("cutoff: ${cutoff}", "cutoff: 12.0"))
    plan = plan_replay(rec, graph=edited, maps=["noise.out=noise.out"])
    recorder = Recorder(out_b, plan.model, {"replay_of": str(out_a)})
    Session(plan.model).run(plan.samples, listeners=[recorder])
    rows, origin = diff(rec, load(out_b))
    status = {r.name: r.status for r in rows}
    assert status == {"noise.out": "same", "sine.out": "same", "mix.out": "same",
                      "lp.out": "differs", "slow.out": "differs", "gain.out": "differs"}
    assert origin == "lp.out"


def test_replay_errors_name_what_the_recording_has(graph_dir, tmp_path):
    out = tmp_path / "a.mcap"
    model = load_model(graph_dir / "rec_demo.yaml")
    recorder = Recorder(out, model, {}, taps=[("lp", "out"), ("gain", "out")])
    Session(model, taps=[("lp", "out"), ("gain", "out")]).run(300, listeners=[recorder])
    rec = load(out)
    with pytest.raises(UserError) as err:
        plan_replay(rec, maps=["noise.out=noise.out"])
    assert "no signal 'noise.out'" in err.value.render() and "lp.out" in err.value.render()
    # a recorded signal fed into a port of another rate
    with pytest.raises(UserError) as err:
        plan_replay(rec, maps=["lp.out=slow.out"])
    assert "recorded at 1000 Hz" in err.value.render() and "100 Hz" in err.value.render()


def test_a_recording_is_never_overwritten(graph_dir, tmp_path):
    out = tmp_path / "a.mcap"
    out.write_bytes(b"precious")
    with pytest.raises(UserError, match="never overwritten"):
        record(graph_dir, out)
    assert out.read_bytes() == b"precious"


def test_bad_files_get_clear_errors(graph_dir, tmp_path):
    not_mcap = tmp_path / "x.mcap"
    not_mcap.write_text("hello, not an mcap file at all")
    with pytest.raises(UserError, match="not an MCAP file"):
        load(not_mcap)
    with pytest.raises(UserError, match="recording not found"):
        load(tmp_path / "missing.mcap")
    # a foreign MCAP file
    from mcap.writer import Writer
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        w.finish()
    with pytest.raises(UserError, match="not a rehabflow recording"):
        load(foreign)
    # an incompatible format version
    future = tmp_path / "future.mcap"
    with open(future, "wb") as f:
        w = Writer(f)
        w.start(profile="rehabflow")
        w.add_metadata("rehabflow.recording", {"format": "99", "graph": "x"})
        w.finish()
    with pytest.raises(UserError, match="format version 99; this build reads version 1"):
        load(future)


def test_corrupt_chunk_is_skipped_and_reported(graph_dir, tmp_path):
    out = tmp_path / "a.mcap"
    model = load_model(graph_dir / "rec_demo.yaml")
    recorder = Recorder(out, model, {}, chunk_size=4096)
    Session(model).run(2000, listeners=[recorder])
    raw = bytearray(out.read_bytes())
    mid = len(raw) // 2
    raw[mid:mid + 16] = bytes(16)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(raw))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = load(bad)
    assert rec.truncated and any("corrupt" in str(w.message) or "unreadable" in str(w.message)
                                 for w in caught)


def test_sigkill_mid_session_loses_under_a_second_and_repair_restores_an_index(graph_dir, tmp_path):
    out = tmp_path / "killed.mcap"
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "run", str(graph_dir / "rec_demo.yaml"),
                             "--duration", "60", "--speed", "1", "--record", str(out)], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 180     # a start-up on a busy machine (kernels from a cold cache)
    while (not out.exists() or out.stat().st_size < 20_000) and time.time() < deadline:
        time.sleep(0.1)      # wait until it is recording for real
    assert out.exists() and out.stat().st_size >= 20_000, "the run never started recording"
    time.sleep(2.5)
    os.kill(proc.pid, signal.SIGKILL)
    killed_at = time.time()
    proc.wait()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = load(out)
    assert rec.truncated and any("recovered" in str(w.message) for w in caught)
    # the sample clock runs at wall speed (--speed 1): what is missing is killed_at - last write
    from mcap.stream_reader import StreamReader
    from mcap.records import Message
    first_log = None
    with open(out, "rb") as f:
        try:
            for r in StreamReader(f).records:
                if isinstance(r, Message):
                    first_log = r.log_time if first_log is None else min(first_log, r.log_time)
        except Exception:
            pass
    elapsed = killed_at - first_log / 1e9
    lost = elapsed - rec.duration
    assert rec.duration > 1.0 and lost < 1.2, (elapsed, rec.duration)
    fixed, _ = repair(out)
    from mcap.reader import make_reader
    with open(fixed, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.chunk_indexes and summary.statistics.message_count > 0
    again = load(fixed)
    assert not again.truncated
    for name, sig in rec.signals.items():
        assert again.signals[name].data.tobytes() == sig.data.tobytes()
    with pytest.raises(UserError, match="never overwritten"):
        repair(out)


def test_cli_inspect_export_diff(graph_dir, tmp_path):
    out = tmp_path / "a.mcap"
    record(graph_dir, out)
    cli = [sys.executable, "-m", "pipeline.cli"]
    shown = subprocess.run(cli + ["inspect", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert shown.returncode == 0, shown.stderr
    assert "lp.out" in shown.stdout and "graph: rec_demo" in shown.stdout and "--- rec_demo.yaml ---" in shown.stdout
    npz = tmp_path / "a.npz"
    subprocess.run(cli + ["export", str(out), "--format", "npz", "-o", str(npz)], check=True, cwd=ROOT)
    rec = load(out)
    data = np.load(npz)
    assert data["lp.out"].tobytes() == rec.signals["lp.out"].data.tobytes()
    assert float(data["slow.out@rate"]) == 100.0
    csv_dir = tmp_path / "csv"
    subprocess.run(cli + ["export", str(out), "--format", "csv", "--tap", "gain.out", "-o", str(csv_dir)],
                   check=True, cwd=ROOT)
    table = np.loadtxt(csv_dir / "gain.out.csv", delimiter=",", skiprows=1)
    assert np.array_equal(table[:, 2], rec.signals["gain.out"].data)
    assert np.allclose(table[:, 1], rec.signals["gain.out"].t)
    same = subprocess.run(cli + ["diff", str(out), str(out)], capture_output=True, text=True, cwd=ROOT)
    assert same.returncode == 0 and "6 of 6 channels agree" in same.stdout
