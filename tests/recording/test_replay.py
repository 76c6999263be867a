"""Replay as a library call (what `rehabflow replay` prints): plan, run, compare bit for bit."""
from pathlib import Path

from pipeline.recording import load
from pipeline.replay import replay

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "recordings" / "emg_intent-sample.mcap"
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
