"""electrode_array: the paper's labels, the channel's current shared by its pads (closed form),
relay switching (break before make, d = ⌈switch_time·rate⌉ samples), never a pad on two channels,
and clear errors for a bad layout or a pad set off the array."""
import numpy as np
import pytest

from blocks.stimulation.layout import read_layout
from pipeline.errors import UserError
from pipeline.testing import run_block
from pipeline.validation import load_model

RATE = 20.0
FPL = [f"{r}{c}" for r in "ABCD" for c in range(1, 5)]


def test_labels_run_row_by_row_like_the_papers():
    layout = read_layout("ABCD", 4)
    assert layout.labels == tuple(FPL)
    assert read_layout("EFGH", 4).labels[0] == "E1" and read_layout("EFGH", 4).labels[-1] == "H4"
    assert layout.positions[FPL.index("C2")].tolist() == [2.0, 1.0]
    assert read_layout(["EDC", "X"], 2).labels == ("EDC1", "EDC2", "X1", "X2")


def test_the_channel_current_is_shared_equally_by_its_pads():
    pads = ["A1", "A4", "B2", "B3", "B4", "C2"]          # the paper's subject 1 grasp
    current = np.array([10.0, 0.0, 3.0, 15.0, np.nan, -2.0])
    out = run_block("electrode_array", {"sets": pads}, {"current": current}, rate=RATE)
    expected = np.zeros((len(current), 16))
    on = [FPL.index(p) for p in pads]
    expected[:, on] = np.where(np.isfinite(current) & (current > 0), current, 0.0)[:, None] / len(pads)
    assert np.allclose(out["pads"], expected, rtol=0, atol=1e-12)
    assert np.all(out["connected"] == 1)                  # fixed routing: connected from the start
    assert out["pads"][0].sum() == pytest.approx(10.0)    # a constant-current channel


def test_conductance_weights_the_share():
    conductance = np.linspace(0.5, 2.0, 16)
    pads = ["E1", "F3", "H4"]
    out = run_block("electrode_array", {"rows": "EFGH", "sets": pads, "conductance": conductance.tolist()},
                    {"current": np.full(4, 12.0)}, rate=RATE)
    labels = read_layout("EFGH", 4).labels
    g = conductance[[labels.index(p) for p in pads]]
    assert np.allclose(out["pads"][0, [labels.index(p) for p in pads]], 12.0 * g / g.sum(), rtol=1e-12)


def test_switching_opens_first_and_closes_the_new_set_after_the_switching_time():
    sets = [["A1", "A2"], ["B1", "B2", "B3"]]
    select = np.array([0, 1, 1, 1, 1, 2, 2, 2, 2, 0, 0, 1, 1, 1, 1, 1])
    current = np.full(len(select), 6.0)
    # 0.12 s at 20 Hz: 2.4 samples, so the relays close 3 samples after the request
    out = run_block("electrode_array", {"sets": sets, "routing": "select", "switch_time": 0.12},
                    {"current": current, "select": select}, rate=RATE)
    connected = out["connected"]
    assert connected.tolist() == [0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 0, 0, 1, 1]
    on = out["pads"] > 0
    assert not on[connected == 0].any()                   # switching: no pad driven
    assert np.allclose(out["pads"][4, :2], 3.0) and np.allclose(out["pads"][8, 4:7], 2.0)
    instant = run_block("electrode_array", {"sets": sets, "routing": "select", "switch_time": 0.0},
                        {"current": current, "select": select}, rate=RATE)
    assert instant["connected"].tolist() == select.tolist()
    # the default 0.2 ms is one sample at 20 Hz: a set closes at the pulse after its request,
    # and a change from one set to another leaves one pulse without any
    default = run_block("electrode_array", {"sets": sets, "routing": "select"},
                        {"current": current, "select": select}, rate=RATE)
    assert default["connected"].tolist() == [0, 0, 1, 1, 1, 0, 2, 2, 2, 0, 0, 0, 1, 1, 1, 1]


def test_a_pad_is_never_on_two_channels():
    sets = [["A1", "A2"], ["A2", "A3"], ["D4", "D3"]]
    select = np.array([[1, 0], [1, 2], [1, 2], [0, 2], [0, 2], [3, 2]])
    out = run_block("electrode_array", {"sets": sets, "routing": "select", "channels": 2, "switch_time": 0.0},
                    {"current": np.full((6, 2), 4.0), "select": select}, rate=RATE)
    # channel 2 wants A2 A3 while channel 1 holds A1 A2: it waits until channel 1 lets go
    assert out["connected"].tolist() == [[1, 0], [1, 0], [1, 0], [0, 2], [0, 2], [3, 2]]
    assert np.allclose(out["pads"][5].sum(), 8.0)


def graph(**params):
    return {"graph": "array", "rate": RATE, "blocks": {
        "cmd": {"type": "constant", "value": 5.0},
        "array": {"type": "electrode_array", **params}}, "wires": ["cmd -> array.current"]}


@pytest.mark.parametrize("params, message, allowed", [
    ({"rows": ["A", "A"], "sets": ["A1", "A2"]}, "the pad labels collide: 'A1' is row 1 (A) column 1 and row 2 (A) column 1",
     "rows whose labels are all different"),
    ({"rows": ["A", "A1"], "columns": 11, "sets": ["A1", "A2"]},
     "the pad labels collide: 'A11' is row 1 (A) column 11 and row 2 (A1) column 1", "each row name once"),
    ({"sets": ["A1", "E5"]}, "pad 'E5' is not on the array (4 × 4 pads, A1 … D4)", "one of A1, A2"),
    ({"sets": ["A1", "A1"]}, "pad A1 is in the set twice", "each pad once"),
    ({"sets": [["A1", "A2"], ["A2", "B2"]], "channels": 2}, "channels 1 and 2 would both drive pad A2",
     "sets without a pad in common"),
    ({"sets": [["A1", "A2"], ["B2"]]}, "fixed routing puts channel c on set c, but there are 2 sets for 1 channels",
     "1 sets (one per channel), or routing: select"),
])
def test_bad_layouts_and_pad_sets_are_refused_with_the_block_and_what_is_allowed(params, message, allowed):
    with pytest.raises(UserError) as err:
        load_model(graph(**params))
    text = err.value.render()
    assert message in text and "block: array" in text and allowed in text, text
