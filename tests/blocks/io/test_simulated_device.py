"""The simulated DAQ device closes a loop through its lab graph: deterministic, frame-size
invariant for frames up to the output latency D, and refusing what it cannot simulate (a frame
longer than D, a channel its lab lacks, a lab input nobody writes, use from two threads)."""
import threading

import numpy as np
import pytest

from blocks.io.daq.backend import AnalogInputs
from blocks.io.daq.devices import open_device, open_devices, release
from pipeline.errors import UserError
from pipeline.runtime import Session
from pipeline.testing import run_graph
from pipeline.validation import load_model
from pipeline.runtime.lab import LabModel

from .examples import LOOP, SENSORS

D = 6


def closed_loop(latency=D, frame=D, device="loop"):
    """A P controller tracking a sine through the loop lab's first-order lag, over a DAQ."""
    return {"graph": "closed_loop", "rate": 1000.0, "frame": frame,
            "blocks": {"ref": {"type": "sine_wave", "amplitude": 0.8, "frequency": 3.0},
                       "sensor": {"type": "analog_in", "device": device, "channels": ["ai0", "ai1"], "lab": LOOP,
                                  "input_range": [-1, 1]},
                       "lag": {"type": "selector", "indices": [1]},
                       "err": {"type": "sum", "signs": "+-"},
                       "ctl": {"type": "gain", "gain": 4.0},
                       "valve": {"type": "analog_out", "device": device, "channels": "ao0", "lab": LOOP,
                                 "latency": latency, "safe": 0.0, "output_range": [-5, 5]}},
            "wires": ["ref -> err.in1", "sensor -> lag -> err.in2", "err -> ctl -> valve"]}


def test_same_graph_same_bytes_for_every_frame_up_to_the_latency():
    reference = run_graph(closed_loop(), 500, frame=1)
    assert np.ptp(reference["sensor.out"][:, 0]) > 0.5                # the loop really tracks
    for frame in (1, 2, 5, D):
        again = run_graph(closed_loop(), 500, frame=frame)
        for name, data in reference.items():
            assert data.tobytes() == again[name].tobytes(), f"{name} differs with frame {frame}"
    assert not open_devices()                                        # every run let its device go


def test_what_is_written_reaches_the_lab_exactly_d_samples_later():
    s = run_graph(closed_loop(), 200)
    written, seen = s["ctl.out"], s["sensor.out"][:, 1]              # ai1: ao0 as the lab sees it
    dac = np.round(np.clip(written, -5, 5) / (20 / 65536)) * (20 / 65536)
    adc = np.clip(np.round(dac / (2 / 65536)), -32768, 32767) * (2 / 65536)
    assert np.all(seen[:D] == 0.0)                                   # the initial (safe) value
    assert seen[D:].tobytes() == adc[:-D].tobytes()


def test_a_frame_longer_than_the_latency_is_refused():
    with pytest.raises(UserError) as err:
        run_graph(closed_loop(), 100, frame=D + 1)
    text = err.value.render()
    assert "simulated device 'loop': the lab needs ao0 at tick 0 before it is written: a frame is longer " \
           "than the output latency D = 6 samples (6 ms at 1000 Hz)" in text
    assert "frames of at most 6 samples at 1000 Hz" in text and "shorter --frame" in text
    assert not open_devices()


def test_an_unknown_channel_is_refused_naming_the_lab_s_channels():
    graph = {"graph": "bad", "rate": 1000.0, "blocks": {"s": {"type": "analog_in", "channels": ["ai0", "ai7"],
                                                              "device": "rig", "lab": SENSORS}}, "wires": []}
    with pytest.raises(UserError) as err:
        load_model(graph)
    text = err.value.render()
    assert "simulated device 'rig' has no analogue input channel 'ai7'" in text
    assert "allowed: ai0, ai1" in text and "block: s" in text
    graph["blocks"]["s"] = {"type": "counter_in", "channels": "ctr3", "lab": SENSORS}
    with pytest.raises(UserError, match="has no counter channel 'ctr3'"):
        load_model(graph)
    graph["blocks"]["s"] = {"type": "analog_in", "channels": "ai0", "lab": "no_such_lab.yaml"}
    with pytest.raises(UserError, match="lab graph not found: .*no_such_lab.yaml"):
        load_model(graph)
    graph["blocks"]["s"] = {"type": "analog_in", "channels": "ai0"}
    with pytest.raises(UserError, match="simulated device 'Dev1' needs a lab graph"):
        load_model(graph)


def test_a_lab_input_that_no_block_writes_is_refused():
    # the blocks of one device in two node processes: the reader's process has no writer
    graph = {"graph": "half", "rate": 1000.0, "blocks": {"s": {"type": "analog_in", "channels": "ai0", "lab": LOOP}},
             "wires": []}
    with pytest.raises(UserError, match="takes ao0, but no analog_out block in this process writes it"):
        run_graph(graph, 10)
    assert not open_devices()


TWO_LABS = {"graph": "two_labs", "rate": 1000.0,
            "blocks": {"a": {"type": "analog_in", "channels": "ai0", "lab": SENSORS, "device": "rig"},
                       "b": {"type": "analog_in", "channels": "ai0", "lab": LOOP, "device": "rig"}}, "wires": []}


def test_one_device_name_one_lab():
    model = load_model(TWO_LABS)
    try:
        with pytest.raises(UserError, match="device 'rig' is open with other settings .block 'a'"):
            Session(model).run(10)
    finally:
        model.blocks["a"].inst.close()      # see the next test


def test_blocks_opened_before_a_failing_open_are_closed():
    model = load_model(TWO_LABS)
    try:
        with pytest.raises(UserError):
            Session(model).run(10)
        assert not open_devices()
    finally:
        model.blocks["a"].inst.close()


class Holder:
    """Stands for a block holding a device."""
    name = "holder"


def test_a_device_used_from_a_second_thread_is_refused():
    holder = Holder()
    device = open_device("simulated", "threads", {"lab": SENSORS, "lab_params": {}}, holder, lab_model=LabModel)
    try:
        inputs = device.analog_input(AnalogInputs(("ai0",), 1000.0, ((-10.0, 10.0),)))
        inputs.read(5)
        caught = []
        worker = threading.Thread(target=lambda: _capture(caught, inputs.read, 5))
        worker.start()
        worker.join()
        assert caught and "is used from two threads" in caught[0].render()
    finally:
        release(device, holder)
    assert not open_devices()


def _capture(caught, fn, *args):
    try:
        fn(*args)
    except UserError as exc:
        caught.append(exc)
