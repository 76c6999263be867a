"""console prints one line per triggered sample, the same whatever the frame length."""
import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import run_graph


def graph(fmt="trial {0:.0f}: rms {1[0]:.2f} {1[1]:.2f} at t={t:.2f}"):
    k = np.arange(40)
    return {"graph": "console", "rate": 100,
            "blocks": {"trial": {"type": "from_workspace", "data": (k // 10).astype(float)},
                       "rms": {"type": "from_workspace", "data": np.c_[k * 0.5, -k * 0.25]},
                       "done": {"type": "from_workspace", "data": (k % 10 == 9).astype(float)},
                       "out": {"type": "console", "inputs": 2, "format": fmt}},
            "wires": ["done -> out.trigger", "trial -> out.in1", "rms -> out.in2"]}


@pytest.mark.parametrize("frame", [1, 3, 7, 64])
def test_prints_each_triggered_sample_in_order(frame, capsys):
    run_graph(graph(), 40, frame=frame)
    lines = capsys.readouterr().out.splitlines()
    expected = [f"trial {k // 10}: rms {k * 0.5:.2f} {-k * 0.25:.2f} at t={k / 100:.2f}"
                for k in (9, 19, 29, 39)]
    assert lines == expected


def test_a_format_that_cannot_be_filled_is_refused_at_validation():
    with pytest.raises(UserError) as err:
        load_model(graph("{0} {5}"))
    assert "cannot format" in err.value.render() and "format" in err.value.render()


def test_integer_inputs_take_integer_formats(capsys):
    k = np.arange(20)
    g = {"graph": "ints", "rate": 10,
         "blocks": {"n": {"type": "counter", "upper_limit": 100},
                    "t": {"type": "from_workspace", "data": (k % 5 == 4).astype(float)},
                    "out": {"type": "console", "inputs": 1, "format": "count {0:03d}"}},
         "wires": ["t -> out.trigger", "n -> out.in1"]}
    run_graph(g, 20)
    assert capsys.readouterr().out.splitlines() == ["count 004", "count 009", "count 014", "count 019"]
