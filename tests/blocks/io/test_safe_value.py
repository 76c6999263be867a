"""analog_out's safe value is on the outputs however a run ends: at its last sample, on an
exception inside the run, on Ctrl-C (KeyboardInterrupt in the run loop) and at exit; a live
run refuses an analog_out without one, before anything opens; a --shadow run writes nothing else."""
import numpy as np
import pytest

from blocks.io.daq import devices
from blocks.io.daq.backend import AnalogOutputs
from pipeline.errors import UserError
from pipeline.runtime import Listener, Session
from pipeline.validation import load_model
from pipeline.runtime.lab import LabModel
from pipeline.runtime.pacing import LiveOptions

from .examples import LOOP

SAFE = -0.5


def valve_graph(safe=SAFE):
    spec = {"type": "analog_out", "channels": "ao0", "lab": LOOP, "latency": 5, "output_range": [-2, 2]}
    if safe is not None:
        spec["safe"] = safe
    return {"graph": "valve", "rate": 1000.0, "frame": 5,
            "blocks": {"command": {"type": "constant", "value": 1.5}, "valve": spec},
            "wires": ["command -> valve"]}


class Interrupt(Listener):
    """Raises in the run loop once the first samples are delivered (as Ctrl-C or a bug would)."""

    def __init__(self, exc):
        self.exc = exc

    def frame(self, k0, n, frames):
        raise self.exc


def run_valve(samples, listeners=()):
    """Run the valve graph; the valve block's status after the run, however it ended."""
    model = load_model(valve_graph())
    session = Session(model)
    session.batch_samples = 10            # deliver to the listeners (which may raise) every 10 samples
    try:
        session.run(samples, listeners=list(listeners))
    finally:
        run_valve.status = model.blocks["valve"].inst.status()
    return run_valve.status


def assert_safe(status):
    lsb = 20 / 65536
    assert status["safe_written"] is True
    assert status["volts"] == [round(SAFE / lsb) * lsb]
    assert status["state"] == "closed" and not devices.open_devices()


def test_the_safe_value_is_written_at_the_normal_end():
    status = run_valve(100)
    assert status["samples"] == 100
    assert_safe(status)


@pytest.mark.parametrize("exc", [RuntimeError("a bug"), KeyboardInterrupt()], ids=["exception", "ctrl-c"])
def test_the_safe_value_is_written_when_the_run_is_interrupted(exc):
    with pytest.raises(type(exc)):
        run_valve(2000, [Interrupt(exc)])
    assert 0 < run_valve.status["samples"] < 2000
    assert_safe(run_valve.status)


class Holder:
    """Stands for a block holding a device."""
    name = "holder"


def test_at_exit_every_open_output_goes_safe():
    holder = Holder()
    device = devices.open_device("simulated", "exit", {"lab": LOOP, "lab_params": {}}, holder, lab_model=LabModel)
    try:
        outputs = device.analog_output(AnalogOutputs(("ao0",), 1000.0, ((-1.0, 1.0),), 3, (0.0,), (0.25,)))
        outputs.write(np.full((4, 1), 0.9))
        devices._safe_at_exit()
        assert outputs.last_volts() == [round(0.25 / (20 / 65536)) * (20 / 65536)]
    finally:
        devices.release(device, holder)


def test_a_live_run_refuses_an_analog_out_without_a_safe_value():
    session = Session(load_model(valve_graph(safe=None)))
    with pytest.raises(UserError) as err:
        session.nodes["main"].live_check()
    text = err.value.render()
    assert "block 'valve' (analog_out) cannot run live: analog_out drives an actuator, and no safe value " \
           "is declared" in text
    assert "safe: the voltage per channel that makes it safe, e.g. safe: 0.0 (vent)" in text
    Session(load_model(valve_graph())).nodes["main"].live_check()          # with one: fine


def test_a_safe_value_outside_the_output_range_is_refused():
    with pytest.raises(UserError, match=r"the safe value 3 V is outside the output range \[-2, 2\] V"):
        load_model(valve_graph(safe=3.0))


def test_a_shadow_run_holds_the_safe_value_and_the_lab_sees_nothing_else():
    """The loop lab copies ao0 to ai1: read back, a live run's valve shows its command (1.5 V),
    a --shadow run's only the safe value."""
    def read_back(shadow: bool) -> np.ndarray:
        graph = valve_graph()
        graph["blocks"]["back"] = {"type": "analog_in", "channels": "ai1", "lab": LOOP}
        session = Session(load_model(graph), taps=["back.out"])
        result = session.run(200, live=LiveOptions(speed=1.0, overrun="count", shadow=shadow))
        return result.signals["back.out"][20:]           # past the valve's latency
    lsb = 20 / 65536
    assert np.allclose(read_back(False), 1.5, atol=2 * lsb)
    assert np.allclose(read_back(True), SAFE, atol=2 * lsb)
