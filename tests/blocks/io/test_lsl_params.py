"""lsl_in and lsl_out parameters refused at load time, with no network (nothing here loads
pylsl); and the configuration rehabflow writes for liblsl."""
import sys
from pathlib import Path

import pytest

from blocks.io import lsl_config
from pipeline.errors import UserError
from pipeline.runtime import Session
from pipeline.validation import load_model


def lsl_in(**params):
    return {"graph": "lsl", "rate": 1000, "blocks": {"emg": {"type": "lsl_in", **params}}}


def lsl_out(inputs=1, **params):
    blocks = {f"s{i + 1}": {"type": "constant", "value": [1.0, 2.0] if i else 0.5} for i in range(inputs)}
    blocks["pub"] = {"type": "lsl_out", "inputs": inputs, **params}
    return {"graph": "lsl", "rate": 1000, "blocks": blocks,
            "wires": [f"s{i + 1} -> pub.in{i + 1}" for i in range(inputs)]}


REFUSED = {
    "no name or type": (lsl_in(channels=2), "give the stream's name or stream_type"),
    "a quote": (lsl_in(name="amp's", channels=2), "name may not contain '"),
    "an index beyond the channels": (lsl_in(name="amp", channels=2, select=[1, 3]),
                                     "index 3 is not a channel of 2"),
    "indices and labels mixed": (lsl_in(name="amp", channels=2, select=[1, "c2"]),
                                 "mixes indices and labels"),
    "a bad session": (lsl_in(name="amp", channels=2, session_id="lab A"), "is not a session name"),
    "no channels": (lsl_in(name="amp"), "channels"),
    "an outlet without a name": (lsl_out(), "an LSL stream needs a name"),
    "labels that do not match the channels": (lsl_out(2, name="x", labels=["a", "b"]),
                                              "2 labels for 3 channels"),
    "units that do not match the channels": (lsl_out(2, name="x", units=["V"]), "expected 3 units"),
}


@pytest.mark.parametrize("case", REFUSED, ids=list(REFUSED))
def test_refused_at_load_time(case):
    graph, message = REFUSED[case]
    with pytest.raises(UserError) as err:
        load_model(graph)
    assert message in err.value.render()


def test_the_simulated_backends_need_no_stream_name():
    load_model(lsl_in(backend="simulated", channels=4, select=[4, 2]))
    load_model(lsl_out(2, backend="simulated"))


def test_the_output_width_is_the_selection_or_the_channels():
    model = load_model(lsl_in(name="amp", channels=8, select=["c1", "c5", "c6"]))
    assert model.blocks["emg"].out_widths["out"] == 3
    assert load_model(lsl_in(stream_type="EMG", channels=8)).blocks["emg"].out_widths["out"] == 8


def test_the_configuration_is_the_most_confined_one():
    text = lsl_config.CONFINED.format(session="lab1")
    for line in ("ResolveScope = machine", "ListenAddress = 127.0.0.1", "MachineAddresses = {127.0.0.1}",
                 "IPv6 = disable", "KnownPeers = {}", "SessionID = lab1", "TTLOverride = 0"):
        assert line in text.splitlines()


def test_validating_an_lsl_graph_loads_no_lsl():
    """Validation (and `rehabflow blocks show`) never load liblsl: only open() does."""
    load_model(lsl_in(name="amp", channels=2))
    assert "pylsl" not in sys.modules


def test_the_readme_example_graph_validates(tmp_path):
    readme = (Path(__file__).resolve().parents[3] / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Lab Streaming Layer"):]
    example = section[section.index("```yaml\n") + 8:section.index("```\n", section.index("```yaml"))]
    path = tmp_path / "lsl_envelope.yaml"
    path.write_text(example, encoding="utf-8")
    model = load_model(str(path))
    assert model.blocks["amp"].out_widths["out"] == 2


def test_a_live_run_without_pylsl_is_refused_before_anything_opens(monkeypatch):
    monkeypatch.setattr(lsl_config, "find_spec", lambda name: None)      # as if not installed
    graph = lsl_in(name="amp", channels=2)
    graph["blocks"]["pub"] = {"type": "lsl_out", "backend": "simulated"}
    graph["wires"] = ["emg -> pub"]
    (node,) = Session(load_model(graph)).nodes.values()
    with pytest.raises(UserError) as err:
        node.live_check()
    text = err.value.render()
    assert "block 'emg' (lsl_in) cannot run live: pylsl is not installed" in text
    assert "pip install 'rehabflow[lsl]', or backend: simulated" in text
    graph["blocks"]["emg"]["backend"] = "simulated"                      # needs no pylsl
    (node,) = Session(load_model(graph)).nodes.values()
    node.live_check()
