"""narrows(old, new): what an armed stimulator's envelope may change to while it runs — every
limit equal or stricter, the frequency band inside the old one — and the reason otherwise."""
import pytest

from blocks.stimulation.safety_envelope import declared_envelope, narrows

LIMITS = {"max_current": 15.0, "max_pulse_width": 350.0, "frequency": [10, 40], "max_charge": 4.2,
          "max_step": 3.0, "max_on": 1.0}


def envelope(channels=(1, 2), **override):
    return declared_envelope({**LIMITS, **override}, list(channels))


def test_the_same_envelope_narrows_and_so_does_a_stricter_one_on_every_limit():
    assert narrows(envelope(), envelope()) is None
    stricter = envelope(max_current=12.0, max_pulse_width=300.0, frequency=[15, 30], max_charge=3.0,
                        max_step=1.0, max_on=0.5)
    assert narrows(envelope(), stricter) is None
    assert narrows(envelope(), envelope(frequency=[10, 40])) is None          # the band's own edges


@pytest.mark.parametrize("limit, wider, unit", [("max_current", 16.0, "mA"), ("max_pulse_width", 400.0, "µs"),
                                                ("max_charge", 5.0, "µC"), ("max_step", 3.5, "mA"),
                                                ("max_on", 2.0, "s")])
def test_a_limit_that_rises_is_named_with_its_channel_and_values(limit, wider, unit):
    was = LIMITS[limit]
    reason = narrows(envelope(), envelope(**{limit: wider}))
    assert reason == f"channel 1: {limit} would rise from {was:g} to {wider:g} {unit}"


@pytest.mark.parametrize("band", [[5, 40], [10, 45], [5, 50]])
def test_a_frequency_band_reaching_outside_the_old_one_does_not_narrow(band):
    reason = narrows(envelope(), envelope(frequency=band))
    assert reason == f"channel 1: the frequency band {band[0]:g}–{band[1]:g} Hz is not inside 10–40 Hz"


def test_only_the_channel_that_widens_is_named_and_lowering_another_limit_does_not_make_up_for_it():
    old = envelope()
    new = declared_envelope({**LIMITS, "max_current": 10.0, "channels": {2: {"max_on": 1.5}}}, [1, 2])
    assert narrows(old, new) == "channel 2: max_on would rise from 1 to 1.5 s"


def test_an_envelope_for_other_channels_does_not_narrow():
    reason = narrows(envelope((1, 2)), envelope((1, 3)))
    assert reason == "it drives channels [1, 2], and the new envelope is for channels [1, 3]"
