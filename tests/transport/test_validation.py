"""Validation of what the transport needs: feedback between nodes only through a delay of at
least a frame (the error names the wire and the delay needed), and the live: policy."""
import pytest

from pipeline.errors import UserError
from pipeline.validation import load_model


def loop(back: dict, nodes=True) -> dict:
    g = {"graph": "fb", "rate": 1000, "frame": 10,
         "blocks": {"ref": {"type": "sine_wave"}, "err": {"type": "sum", "signs": "+-"},
                    "ctrl": {"type": "gain", "gain": 0.5}, "back": back},
         "wires": ["ref -> err.in1", "err -> ctrl -> back -> err.in2"]}
    if nodes:
        g["nodes"] = {"a": ["ref", "err"], "b": ["ctrl", "back"]}
    return g


def errors_of(graph, **kw) -> str:
    with pytest.raises(UserError) as info:
        load_model(graph, **kw)
    return info.value.render()


def test_a_delay_of_a_frame_carries_feedback_between_nodes():
    assert set(load_model(loop({"type": "delay", "length": 10})).nodes) == {"a", "b"}
    assert set(load_model(loop({"type": "delay", "length": 3}), frame=3).nodes) == {"a", "b"}


def test_a_unit_delay_between_nodes_is_rejected_naming_the_wire_and_the_delay_needed():
    text = errors_of(loop({"type": "unit_delay"}))
    assert "feedback between nodes a → b → a without a frame of delay" in text
    assert "wire 'back.out' → 'err.in2' closes the loop" in text
    assert "'err.out' (a) → 'ctrl.in' (b)" in text
    assert "delay block of length ≥ frame = 10 samples" in text


def test_a_delay_shorter_than_the_frame_is_rejected_saying_so():
    text = errors_of(loop({"type": "delay", "length": 4}))
    assert "the delay 'back' knows 4 samples ahead; a frame is 10 of its samples" in text
    assert "shorter --frame" in text


def test_a_slow_delay_counts_in_its_own_samples():
    # at 100 Hz (a tenth of the base rate) a frame of 30 base samples is 3 of the delay's samples
    slow = {"graph": "fb", "rate": 1000, "frame": 30,
            "blocks": {"ref": {"type": "sine_wave"}, "err": {"type": "sum", "signs": "+-"},
                       "down": {"type": "rate_transition", "rate": 100},
                       "back": {"type": "delay", "length": 3},
                       "up": {"type": "rate_transition", "rate": 1000}},
            "wires": ["ref -> err.in1", "err -> down -> back -> up -> err.in2"],
            "nodes": {"a": ["ref", "err", "up"], "b": ["down", "back"]}}
    assert set(load_model(slow).nodes) == {"a", "b"}
    assert "a frame is 4 of its samples" in errors_of(slow, frame=31)


@pytest.mark.parametrize("live, message", [
    ({"deadline_ms": 0}, "live.deadline_ms must be a number > 0 [ms], got 0"),
    ({"reconnect_s": -1}, "live.reconnect_s must be a number ≥ 0 [s], got -1"),
    ({"missing": "last"}, "live.missing must be hold or zeros, got 'last'"),
    ({"dedline_ms": 5}, "unknown live key 'dedline_ms'"),
    ("fast", "'live' must be a mapping"),
])
def test_the_live_policy_is_checked(live, message):
    g = loop({"type": "delay", "length": 10})
    g["live"] = live
    assert message in errors_of(g)


def test_the_live_policy_reaches_the_run_plan():
    from pipeline.runtime.pacing import LiveOptions
    from pipeline.transport.plan import RunPlan
    g = loop({"type": "delay", "length": 10})
    g["live"] = {"deadline_ms": 25, "missing": "zeros", "reconnect_s": 4}
    model = load_model(g)
    live = LiveOptions.from_graph(model.flat.live, 1.0)
    assert (live.deadline, live.missing, live.reconnect) == (0.025, "zeros", 4.0)
    plain = RunPlan(model, "s", 10, 100, [], LiveOptions(1.0)).hash
    assert RunPlan(model, "s", 10, 100, [], live).hash != plain      # part of the session's hash
