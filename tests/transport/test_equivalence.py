"""Splitting a graph into nodes over zenoh never changes a result: 1, 2 and 4 nodes give the
bit-identical outputs of the in-process run, for several frame lengths, with slow signals (frames
without samples), parameter changes and a stop_simulation in one node."""
import numpy as np
import pytest

from pipeline.changes import ParamChange
from pipeline.testing import run_graph

RATE, SAMPLES = 1000, 700


def feedforward(nodes: dict | None) -> dict:
    g = {"graph": "split", "rate": RATE, "frame": 10,
         "blocks": {"ref": {"type": "sine_wave", "frequency": 3.0, "amplitude": 2.0},
                    "noise": {"type": "white_noise", "seed": 11, "variance": 0.1},
                    "mix": {"type": "sum", "signs": "++"},
                    "lp": {"type": "butter_lowpass", "cutoff": 30.0, "order": 2},
                    "g": {"type": "gain", "gain": 0.8},
                    "slow": {"type": "rate_transition", "rate": 100},
                    "acc": {"type": "discrete_integrator", "gain": 2.0},
                    "back": {"type": "rate_transition", "rate": 1000},
                    "d": {"type": "delay", "length": 16, "initial": -1.0},
                    "out": {"type": "sum", "signs": "+-"}},
         "wires": ["ref -> mix.in1", "noise -> mix.in2", "mix -> lp -> g -> slow -> acc -> back -> d",
                   "d -> out.in1", "lp -> out.in2"]}
    if nodes:
        g["nodes"] = nodes
    return g


SPLITS = {
    1: None,
    2: {"acquire": ["ref", "noise", "mix", "lp"], "process": ["g", "slow", "acc", "back", "d", "out"]},
    4: {"acquire": ["ref", "noise", "mix"], "filter": ["lp", "g"], "slow": ["slow", "acc", "back"],
        "sink": ["d", "out"]},
}


@pytest.fixture(scope="module")
def reference():
    return run_graph(feedforward(None), SAMPLES, frame=13)


@pytest.mark.parametrize("nodes, frame", [(1, 7), (2, 1), (2, 7), (2, 16), (4, 1), (4, 7), (4, 16)])
def test_a_split_over_zenoh_gives_the_in_process_bytes(tx, reference, nodes, frame):
    result = tx.run_threads(feedforward(SPLITS[nodes]), SAMPLES, frame=frame)
    assert result.samples == SAMPLES
    assert tx.same_signals(result.signals, reference) == ""
    assert result.gaps == 0 and result.late == 0 and result.rejected == 0


def test_processes_give_the_same_bytes_as_threads_and_in_process(tx, reference, graph_file, tmp_path):
    path = graph_file(feedforward(SPLITS[4]))
    out = tmp_path / "run.npz"
    proc = tx.cli("run", path, "--duration", SAMPLES / RATE, "--frame", 7, "--save", out)
    assert proc.returncode == 0, proc.stderr
    assert "over zenoh: 4 node(s) in processes" in proc.stdout
    saved = np.load(out)
    got = {k: saved[k] for k in saved.files if "@" not in k}
    assert tx.same_signals(got, reference) == ""


def test_a_parameter_change_takes_effect_at_its_sample_in_every_node(tx):
    changes = [ParamChange(333, "g", "gain", -0.5), ParamChange(401, "acc", "gain", 0.25)]
    from pipeline.validation import load_model
    from pipeline.runtime import Session
    expected = Session(load_model(feedforward(None), frame=9)).run(SAMPLES, changes=changes).signals
    result = tx.run_threads(feedforward(SPLITS[4]), SAMPLES, frame=9, changes=changes)
    assert tx.same_signals(result.signals, expected) == ""
    # and the change is really there: the gain's output flips sign at sample 333
    g_out = result.signals["g.out"]
    assert np.all(g_out[333:] == -0.5 * result.signals["lp.out"][333:])
    assert np.all(g_out[:333] == 0.8 * result.signals["lp.out"][:333])


def stopping(nodes) -> dict:
    k = np.arange(400)
    g = {"graph": "stops", "rate": 100, "frame": 8,
         "blocks": {"x": {"type": "from_workspace", "data": k.astype(float)},
                    "lp": {"type": "butter_lowpass", "cutoff": 10.0},
                    "flag": {"type": "from_workspace", "data": (k == 137).astype(float)},
                    "halt": {"type": "stop_simulation"},
                    "y": {"type": "gain", "gain": 3.0}},
         "wires": ["x -> lp -> y", "flag -> halt"]}
    if nodes:
        g["nodes"] = nodes
    return g


@pytest.mark.parametrize("frame", [1, 8, 50])
def test_a_stop_in_one_node_ends_every_node_at_the_same_sample(tx, frame):
    # the stopping node reads nothing: the others may run ahead of it, and must still end at 138
    nodes = {"watch": ["flag", "halt"], "source": ["x"], "work": ["lp", "y"]}
    expected = run_graph(stopping(None), 400, frame=frame)
    assert len(expected["x.out"]) == 138
    result = tx.run_threads(stopping(nodes), 400, frame=frame)
    assert result.stopped_early and result.samples == 138
    assert tx.same_signals(result.signals, expected) == ""


def feedback(nodes: dict | None) -> dict:
    """A loop err → ctrl → plant → slow → acc → back → d → err: the delay d (16 samples) carries
    it back across nodes."""
    g = {"graph": "loop", "rate": RATE, "frame": 10,
         "blocks": {"ref": {"type": "sine_wave", "frequency": 4.0},
                    "noise": {"type": "white_noise", "seed": 5, "variance": 0.01},
                    "mix": {"type": "sum", "signs": "++"},
                    "err": {"type": "sum", "signs": "+-"},
                    "ctrl": {"type": "gain", "gain": 0.6},
                    "plant": {"type": "butter_lowpass", "cutoff": 25.0, "order": 2},
                    "slow": {"type": "rate_transition", "rate": 100},
                    "acc": {"type": "discrete_integrator", "gain": 20.0},
                    "back": {"type": "rate_transition", "rate": 1000},
                    "d": {"type": "delay", "length": 16}},
         "wires": ["ref -> mix.in1", "noise -> mix.in2", "mix -> err.in1",
                   "err -> ctrl -> plant -> slow -> acc -> back -> d -> err.in2"]}
    if nodes:
        g["nodes"] = nodes
    return g


LOOP_SPLITS = {
    2: {"control": ["ref", "noise", "mix", "err", "ctrl"], "plant": ["plant", "slow", "acc", "back", "d"]},
    4: {"acquire": ["ref", "noise", "mix"], "control": ["err", "ctrl"], "plant": ["plant", "slow", "acc"],
        "feedback": ["back", "d"]},
}


@pytest.mark.parametrize("nodes", [2, 4])
@pytest.mark.parametrize("frame", [1, 7, 16])
def test_feedback_through_a_delay_across_nodes_gives_the_in_process_bytes(tx, nodes, frame):
    reference = run_graph(feedback(None), SAMPLES, frame=5)
    assert np.abs(reference["d.out"]).max() > 0.1           # the loop really carries something
    result = tx.run_threads(feedback(LOOP_SPLITS[nodes]), SAMPLES, frame=frame)
    assert tx.same_signals(result.signals, reference) == ""


def test_feedback_across_processes(tx, graph_file, tmp_path):
    reference = run_graph(feedback(None), SAMPLES, frame=5)
    out = tmp_path / "loop.npz"
    proc = tx.cli("run", graph_file(feedback(LOOP_SPLITS[4])), "--duration", SAMPLES / RATE,
                  "--frame", 16, "--save", out)
    assert proc.returncode == 0, proc.stderr
    saved = np.load(out)
    assert tx.same_signals({k: saved[k] for k in saved.files if "@" not in k}, reference) == ""


def test_a_split_simulation_in_its_own_frame_gives_the_in_process_bytes(tx, graph_file, tmp_path):
    from pipeline.validation import SIMULATION_FRAME_SECONDS
    own = int(SIMULATION_FRAME_SECONDS * RATE)
    samples = 2 * own + own // 2        # two whole frames of the simulation's own, the last half one
    reference = run_graph(feedforward(None), samples, frame=13)
    out = tmp_path / "own.npz"
    proc = tx.cli("run", graph_file(feedforward(SPLITS[4])), "--duration", samples / RATE, "--save", out)
    assert proc.returncode == 0, proc.stderr
    assert f"frame {own}, the simulation's own (the graph's: 10" in proc.stdout
    saved = np.load(out)
    assert tx.same_signals({k: saved[k] for k in saved.files if "@" not in k}, reference) == ""


def test_a_split_loop_runs_in_frames_its_delay_allows(tx, graph_file, tmp_path):
    reference = run_graph(feedback(None), SAMPLES, frame=5)
    out = tmp_path / "loop.npz"
    proc = tx.cli("run", graph_file(feedback(LOOP_SPLITS[4])), "--duration", SAMPLES / RATE, "--save", out)
    assert proc.returncode == 0, proc.stderr
    assert "frame 10)" in proc.stdout          # the delay of 16 samples: one graph frame of 10
    saved = np.load(out)
    assert tx.same_signals({k: saved[k] for k in saved.files if "@" not in k}, reference) == ""


def test_a_split_run_that_collects_nothing_outlasts_the_credit(tx, graph_file):
    # 100 windows, more than a producer may run ahead of its readers (CREDIT_WINDOWS = 64): the
    # launcher's observer gets no frame, so it must not be one of the readers that give credit
    proc = tx.cli("run", graph_file(feedforward(SPLITS[4])), "--duration", 1.0, "--frame", 10, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "1000 samples" in proc.stdout
