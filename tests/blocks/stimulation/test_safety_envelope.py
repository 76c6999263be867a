"""The stimulation safety envelope, limit by limit, against values worked out by hand; a
property test that no command, however wild, leaves it; and the declarations it refuses
(incomplete, inconsistent, beyond the Rehastim2's own ranges)."""
import dataclasses
import math

import pytest
from hypothesis import given, settings, strategies as st

from blocks.stimulation.safety_envelope import (REHASTIM2, ChannelLimits, Envelope, EnvelopeError,
                                                declared_envelope)

LIMITS = {"max_current": 15.0, "max_pulse_width": 350.0, "frequency": [10, 40], "max_charge": 4.2,
          "max_step": 3.0, "max_on": 1.0}


def envelope(policy="clamp", **override) -> Envelope:
    return Envelope(declared_envelope({**LIMITS, **override}, [1, 2]), policy, frequency=20.0)


def send(env, c1, c2=0.0, w1=300.0, w2=300.0):
    currents, widths, hits = env.apply({1: c1, 2: c2}, {1: w1, 2: w2})
    return currents, widths, [(h.channel, h.limit, h.sent) for h in hits]


def test_inside_the_envelope_nothing_changes():
    env = envelope()
    for current in (0.0, 3.0, 6.0, 9.0):          # steps of 3 mA: within max_step
        currents, widths, hits = send(env, current, w1=300.0)
        assert currents[1] == current and widths[1] == 300.0 and hits == []


def test_clamp_brings_each_limit_inside_and_reports_it():
    env = envelope(max_step=100.0)
    # 20 mA > 15 mA: clamped to 15; at 300 µs that is 4.5 µC > 4.2 µC: the current drops to 14 mA
    currents, widths, hits = send(env, 20.0, w1=300.0)
    assert currents[1] == pytest.approx(14.0) and widths[1] == 300.0
    assert hits == [(1, "max_current", 15.0), (1, "max_charge", pytest.approx(14.0))]
    # 400 µs > 350 µs: clamped; 10 mA × 350 µs = 3.5 µC is inside the charge limit
    currents, widths, hits = send(env, 10.0, w1=400.0)
    assert (currents[1], widths[1]) == (10.0, 350.0) and hits == [(1, "max_pulse_width", 350.0)]


def test_refuse_sends_zero_for_that_channel_only():
    env = envelope("refuse", max_step=100.0)
    currents, widths, hits = send(env, 20.0, c2=5.0)
    assert currents == {1: 0.0, 2: 5.0}
    assert hits == [(1, "max_current", 0.0)]


def test_the_step_limit_ramps_under_clamp_and_holds_under_refuse():
    ramp = envelope()
    assert [send(ramp, 12.0)[0][1] for _ in range(5)] == [3.0, 6.0, 9.0, 12.0, 12.0]
    hold = envelope("refuse")
    assert [send(hold, 12.0)[0][1] for _ in range(3)] == [0.0, 0.0, 0.0]
    assert send(hold, 2.0)[0][1] == 2.0                      # within 3 mA of the last sent: accepted


def test_nan_and_infinity_are_refused_whatever_the_policy():
    for policy in ("clamp", "refuse"):
        env = envelope(policy)
        send(env, 3.0)
        currents, widths, hits = send(env, math.nan, c2=math.inf)
        assert currents == {1: 0.0, 2: 0.0} and widths == {1: 0.0, 2: 0.0}
        assert [h[:2] for h in hits] == [(1, "not a number"), (2, "not a number")]


def test_a_channel_on_longer_than_max_on_is_forced_off_until_released():
    env = envelope(max_on=1.0)                    # 1 s at 20 Hz: 20 updates
    sent = [send(env, 3.0)[0][1] for _ in range(25)]
    assert sent[:20] == [3.0] * 20 and sent[20:] == [0.0] * 5
    assert send(env, 0.0)[0][1] == 0.0             # released
    assert send(env, 3.0)[0][1] == 3.0             # and may stimulate again


@pytest.mark.parametrize("override, message", [
    ({"max_current": 200.0}, "channel 1: max_current 200 mA is beyond what the device can deliver"),
    ({"max_pulse_width": 600.0}, "channel 1: max_pulse_width 600 µs is beyond what the device can deliver"),
    ({"frequency": [0.5, 20]}, "channel 1: frequency 0.5–20 Hz is beyond what the device can deliver"),
    ({"max_charge": 70.0}, "channel 1: max_charge 70 µC is beyond what the device can deliver"),
    ({"max_step": -1.0}, "channel 1: max_step must be a positive number, got -1.0"),
    ({"frequency": [30, 20]}, "channel 1: frequency must be [lowest, highest] in Hz, got [30, 20]"),
    ({"max_amps": 1.0}, "channel 1: unknown limit 'max_amps'"),
])
def test_bad_declarations_name_the_limit_and_the_channel(override, message):
    with pytest.raises(EnvelopeError) as caught:
        declared_envelope({**LIMITS, **override}, [1, 2])
    assert caught.value.message == message


def test_a_missing_limit_and_a_missing_envelope():
    with pytest.raises(EnvelopeError, match="channel 2: the envelope has no max_on"):
        declared_envelope({**{k: v for k, v in LIMITS.items() if k != "max_on"},
                           "channels": {1: {"max_on": 2.0}}}, [1, 2])
    with pytest.raises(EnvelopeError, match="needs a safety envelope"):
        declared_envelope({}, [1])


def test_per_channel_overrides_and_the_frequency_check():
    limits = declared_envelope({**LIMITS, "channels": {2: {"max_current": 8.0}}}, [1, 2])
    assert limits[1].max_current == 15.0 and limits[2].max_current == 8.0
    assert REHASTIM2.charge == 65.0
    with pytest.raises(EnvelopeError, match="the stimulation frequency 50 Hz is outside its envelope 10–40 Hz"):
        Envelope(limits, "clamp", frequency=50.0)
    assert isinstance(limits[1], ChannelLimits)


def test_what_leaves_is_on_the_device_grid_and_rounded_towards_the_last_current():
    env = envelope(max_step=100.0)
    assert send(env, 9.7)[0][1] == 9.0            # up from 0: rounded down
    assert send(env, 5.2)[0][1] == 6.0            # down from 9: rounded up, towards the last
    assert send(env, 5.0, w1=300.6)[1][1] == 300.0  # whole µs


def test_the_charge_is_that_of_the_pulse_the_device_delivers():
    # a 10 µs pulse is delivered 20 µs wide: 130 mA × 20 µs = 2.6 µC > 2 µC allowed
    env = Envelope(declared_envelope({**LIMITS, "max_current": 130.0, "max_charge": 2.0, "max_step": 200.0}, [1]),
                   frequency=20.0)
    currents, widths, hits = env.apply({1: 130.0}, {1: 10.0})
    assert currents[1] == 100.0 and [h.limit for h in hits] == ["max_charge"]     # 100 mA × 20 µs = 2 µC


def test_an_upper_limit_below_the_last_current_rounds_down_not_towards_it():
    # Found by the property test: at 1 mA, 126 µs is 0.126 µC; a 0.125 µC limit allows 0.99 mA,
    # which must become 0 mA (the grid below the limit), not 1 mA (the grid towards the last current).
    env = envelope(max_current=1.5, max_pulse_width=126.0, max_charge=0.125, max_step=1.0)
    assert send(env, 1.5, w1=0.0)[0][1] == 1.0         # 1.5 mA allowed is 1 mA on the grid
    currents, _, hits = send(env, 1.0, w1=126.0)
    assert currents[1] == 0.0 and [h[1] for h in hits if h[0] == 1] == ["max_charge"]


def test_an_upper_limit_wins_over_the_step_limit():
    env = envelope(max_step=3.0)
    for _ in range(5):
        send(env, 12.0, w1=100.0)                   # ramps to 12 mA at 100 µs (1.2 µC)
    currents, _, hits = send(env, 12.0, w1=350.0)   # 12 mA × 350 µs = 4.2 µC: at the limit, allowed
    assert currents[1] == 12.0 and hits == []
    env.limits[1] = dataclasses.replace(env.limits[1], max_charge=2.1)
    currents, _, hits = send(env, 12.0, w1=350.0)   # 2.1 µC at 350 µs is 6 mA: a 6 mA drop > max_step
    assert currents[1] == 6.0 and [h[1] for h in hits] == ["max_charge", "max_step"]


@settings(max_examples=300, deadline=None)
@given(commands=st.lists(st.tuples(st.one_of(st.floats(-50, 400), st.sampled_from([math.nan, math.inf, -math.inf])),
                                   st.one_of(st.floats(-10, 800), st.sampled_from([math.nan, 0.0, 10.0]))),
                         min_size=1, max_size=80),
       policy=st.sampled_from(["clamp", "refuse"]),
       max_current=st.floats(1, 130), max_width=st.floats(20, 500), max_charge=st.floats(0.1, 65),
       max_step=st.floats(1, 50), max_on=st.floats(0.05, 2))
def test_no_command_ever_leaves_the_envelope(commands, policy, max_current, max_width, max_charge, max_step, max_on):
    limits = {"max_current": max_current, "max_pulse_width": max_width, "frequency": [1, 50],
              "max_charge": max_charge, "max_step": max_step, "max_on": max_on}
    env = Envelope(declared_envelope(limits, [1]), policy, frequency=20.0)
    last, on_for = 0.0, 0.0
    for asked_current, asked_width in commands:
        currents, widths, _ = env.apply({1: asked_current}, {1: asked_width})
        current, width = currents[1], widths[1]
        assert current == int(current) and width == int(width)                 # whole mA, whole µs
        assert 0 <= current <= max_current and 0 <= width <= max_width
        assert current * max(width, 20.0) / 1000.0 <= max_charge + 1e-9         # the delivered pulse
        assert current - last <= max_step + 1e-9                                # never a larger rise
        charge_bound = math.floor(max_charge * 1000.0 / max(width, 20.0) + 1e-9)
        forced = current == 0 or current == charge_bound or policy == "refuse"
        assert last - current <= max_step + 1e-9 or forced                      # a larger fall: forced
        on_for = on_for + 0.05 if current > 0 else 0.0
        assert on_for <= max_on + 1e-9                                          # never on too long
        last = current
