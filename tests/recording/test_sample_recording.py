"""The shipped sample recording: small, complete, and replayed bit for bit by today's code."""
import subprocess
import sys
from pathlib import Path

from pipeline.recording import load
from pipeline.replay import plan_replay
from pipeline.runtime import Session

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "recordings" / "emg_intent-sample.mcap"


def test_the_sample_is_small_and_complete():
    assert SAMPLE.stat().st_size < 5_000_000
    rec = load(SAMPLE)
    assert not rec.truncated and rec.graph_name == "emg_intent"
    assert rec.duration == 10.0 and "chain.normalize.out" in rec.signals


def test_replaying_the_sample_reproduces_every_channel():
    rec = load(SAMPLE)
    plan = plan_replay(rec)
    assert {"chain.emg_in.subject", "chain.emg_in.daq"} <= set(plan.substituted)   # the acquisition blocks
    signals = Session(plan.model, frame=1000).run(plan.samples).signals
    for name, sig in rec.signals.items():
        assert signals[name].tobytes() == sig.data.tobytes(), name


def test_cli_replay_of_an_edit_reports_what_changed(tmp_path):
    out = tmp_path / "edited.mcap"
    cli = [sys.executable, "-m", "pipeline.cli"]
    proc = subprocess.run(cli + ["replay", str(SAMPLE), "--set", "chain.threshold.level=0.45",
                                 "--record", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "chain.threshold.state: differs" in proc.stdout
    assert "chain.normalize.out" not in proc.stdout        # upstream of the edit: unchanged
    diff = subprocess.run(cli + ["diff", str(SAMPLE), str(out)], capture_output=True, text=True, cwd=ROOT)
    assert diff.returncode == 1 and "divergence starts in block chain.threshold" in diff.stdout
