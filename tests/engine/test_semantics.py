"""The semantics every graph keeps: feedback, sorted order, multirate ticks, frame invariance."""
import numpy as np
import pytest

from pipeline.validation import load_model
from pipeline.testing import frame_invariance, run_graph


def test_feedback_through_unit_delay_is_the_closed_form_recursion():
    # y(k) = u(k) + a·y(k−1)  ⇒  for a unit step, y(k) = (1 − a^(k+1)) / (1 − a)
    a = 0.9
    g = {"graph": "fb", "rate": 100, "frame": 3,
         "blocks": {"u": {"type": "constant", "value": 1.0},
                    "s": {"type": "sum", "signs": "++"},
                    "d": {"type": "unit_delay"},
                    "a": {"type": "gain", "gain": a}},
         "wires": ["u -> s.in1", "s -> d -> a -> s.in2"]}
    y = run_graph(g, 60)["s.out"]
    k = np.arange(60)
    np.testing.assert_allclose(y, (1 - a ** (k + 1)) / (1 - a), rtol=1e-13)
    # and exactly the recursion, evaluated in the same order
    expect, prev = [], 0.0
    for _ in k:
        prev = 1.0 + a * prev
        expect.append(prev)
    assert np.array_equal(y, expect)


def test_sorted_order_follows_feedthrough_not_declaration():
    g = {"graph": "order", "rate": 10,
         "blocks": {"late": {"type": "gain", "gain": 2.0},
                    "early": {"type": "gain", "gain": 3.0},
                    "src": {"type": "from_workspace", "data": [1.0, 2.0, 3.0]}},
         "wires": ["src -> early -> late"]}
    model = load_model(g)
    assert model.order == ["src", "early", "late"]
    assert np.array_equal(run_graph(g, 3)["late.out"], [6.0, 12.0, 18.0])


def test_unit_delay_breaks_the_loop_and_is_sorted_by_declaration():
    g = {"graph": "o", "rate": 10,
         "blocks": {"s": {"type": "sum", "signs": "+-"}, "d": {"type": "unit_delay"},
                    "c": {"type": "constant", "value": 1.0}},
         "wires": ["c -> s.in1", "s -> d -> s.in2"]}
    # d's output does not depend on its input: it can run before s (declaration order s, d, c
    # would put s first, but s needs c and d)
    order = load_model(g).order
    assert order.index("c") < order.index("s") and order.index("d") < order.index("s")


def test_multirate_ticks_hold_and_sample():
    # a 250 Hz counter inside a 1 kHz graph: it ticks at k = 0, 4, 8, … and is held between
    g = {"graph": "mr", "rate": 1000, "frame": 3,
         "blocks": {"ramp": {"type": "from_workspace", "data": np.arange(24.0)},
                    "slow": {"type": "rate_transition", "rate": 250},
                    "delay": {"type": "unit_delay"},
                    "fast": {"type": "rate_transition", "rate": 1000}},
         "wires": ["ramp -> slow -> delay -> fast"]}
    s = run_graph(g, 24)
    assert np.array_equal(s["slow.out"], np.arange(0, 24, 4.0))           # sampled at its ticks
    assert np.array_equal(s["delay.out"], [0, 0, 4, 8, 12, 16])            # z⁻¹ at 250 Hz
    assert np.array_equal(s["fast.out"], np.repeat([0, 0, 4, 8, 12, 16], 4))  # held at 1 kHz


def test_slow_block_sees_the_fast_value_of_the_same_instant():
    # at a common tick the fast producer runs first (sorted order), so the slow consumer samples
    # the current value, not the previous one (single-tasking: no hidden delay)
    g = {"graph": "same", "rate": 100, "frame": 5,
         "blocks": {"x": {"type": "from_workspace", "data": np.arange(10.0)},
                    "g": {"type": "gain", "gain": 1.0},
                    "s": {"type": "rate_transition", "rate": 50}},
         "wires": ["x -> g -> s"]}
    assert np.array_equal(run_graph(g, 10)["s.out"], [0, 2, 4, 6, 8])


@pytest.mark.parametrize("frames", [(1, 2, 3, 7, 13, 64, 10_001)])
def test_frame_invariance_of_a_closed_multirate_loop(frames):
    g = {"graph": "inv", "rate": 1000,
         "blocks": {"sine": {"type": "sine_wave", "frequency": 3.0},
                    "err": {"type": "sum", "signs": "+-"},
                    "lp": {"type": "butter_lowpass", "cutoff": 40.0, "order": 3},
                    "slow": {"type": "rate_transition", "rate": 100},
                    "d": {"type": "unit_delay"},
                    "back": {"type": "rate_transition", "rate": 1000}},
         "wires": ["sine -> err.in1", "err -> lp -> slow -> d -> back -> err.in2"]}
    ok, why = frame_invariance(g, 2000, frames)
    assert ok, why


def test_a_delay_between_nodes_sends_its_output_a_frame_ahead_without_changing_results():
    g = {"graph": "split", "rate": 100,
         "blocks": {"src": {"type": "from_workspace", "data": np.arange(40.0)},
                    "d": {"type": "delay", "length": 8, "initial": -1.0},
                    "g": {"type": "gain", "gain": 2.0}},
         "wires": ["src -> d -> g"]}
    one = run_graph(g, 40)
    split = dict(g, nodes={"producer": ["src", "d"], "consumer": ["g"]})
    for frame in (1, 3, 8):
        from pipeline.runtime import Session
        session = Session(load_model(split, frame=frame))
        assert ("d", "out") in session.ahead
        signals = session.run(40).signals
        assert np.array_equal(signals["g.out"], one["g.out"])
    assert np.array_equal(one["g.out"], np.r_[np.full(8, -2.0), 2 * np.arange(32.0)])
