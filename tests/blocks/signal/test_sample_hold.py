"""sample_hold: the input held from each rising, falling or either edge of the trigger, checked
against a direct loop; a slower input is read as held."""
import numpy as np
import pytest

from pipeline.testing import run_block


def expected(u, trigger, edge, initial=0.0):
    held, high, out = np.full(u.shape[1], initial), False, []
    for k in range(len(u)):
        now = trigger[k] != 0
        if (edge in ("rising", "either") and now and not high) or (edge in ("falling", "either") and high and not now):
            held = u[k].copy()
        high = now
        out.append(held.copy())
    return np.array(out)


@pytest.mark.parametrize("edge", ["rising", "falling", "either"])
def test_holds_the_input_from_each_edge(edge):
    rng = np.random.default_rng(4)
    u = rng.standard_normal((300, 2))
    trigger = rng.random(300) < 0.3
    out = run_block("sample_hold", {"edge": edge, "initial": 7.0}, {"in": u, "trigger": trigger})
    assert np.array_equal(out["out"], expected(u, trigger, edge, 7.0))


def test_a_trigger_high_from_the_start_is_a_rising_edge_at_sample_0():
    u = np.arange(6.0)
    out = run_block("sample_hold", {}, {"in": u, "trigger": np.array([1, 1, 0, 0, 1, 1])})
    assert out["out"].tolist() == [0.0, 0.0, 0.0, 0.0, 4.0, 4.0]


def test_a_slower_input_is_read_as_held():
    slow = np.arange(10.0)                                   # 100 Hz, into a 1 kHz trigger
    trigger = (np.arange(100) % 10) == 5
    out = run_block("sample_hold", {}, {"in": slow, "trigger": trigger}, input_rates={"in": 100.0}, samples=100)
    assert out["out"][np.flatnonzero(trigger)].tolist() == slow.tolist()
