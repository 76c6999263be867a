"""The NI-DAQmx backend against a fake with the nidaqmx API's shape (fake_nidaqmx.py): the tasks
it creates, their channels, timing and buffers, the reads and writes of each frame and the safe
write at the end, with the arguments the API takes; the fake's signatures are the installed
package's. What no fake can show (the driver, real timing, buffers) is listed in
blocks/io/daq/ni.py."""
import inspect
import sys

import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.runtime import Session
from pipeline.validation import load_model

from . import fake_nidaqmx as fake

real = pytest.importorskip("nidaqmx")       # in the test extra: the signatures to compare with

LATENCY = 5


def lab_graph(**changes):
    """The paper's lab: pressures and EMG on Dev1 (PCI-6229), encoders on Dev2 (PCI-6602), the
    valves on Dev1's analogue outputs, all at 1 kHz in a 2 kHz graph."""
    blocks = {
        "sensors": {"type": "analog_in", "rate": 1000, "backend": "nidaqmx", "device": "Dev1",
                    "channels": ["ai0", "ai3"], "input_range": [[0, 10], [-1, 1]], "scale": [60.0, 1.0]},
        "encoders": {"type": "counter_in", "rate": 1000, "backend": "nidaqmx", "device": "Dev2",
                     "channels": ["ctr0", "ctr1"], "pulses_per_rev": 2500, "decoding": "x2",
                     "clock": "/Dev1/ai/SampleClock"},
        "command": {"type": "sine_wave", "rate": 1000, "amplitude": 300.0, "frequency": 2.0, "bias": 300.0},
        "valves": {"type": "analog_out", "backend": "nidaqmx", "device": "Dev1", "channels": ["ao0", "ao1"],
                   "scale": 1 / 60, "output_range": [0, 10], "safe": [0.0, 1.0], "latency": LATENCY},
        "both": {"type": "mux", "inputs": 2},
    }
    for name, spec in changes.items():
        blocks[name] = {**blocks[name], **spec}
    return {"graph": "lab", "rate": 2000.0, "frame": 2 * LATENCY, "blocks": blocks,
            "wires": ["command -> both.in1", "command -> both.in2", "both -> valves"]}


@pytest.mark.parametrize("name, method", [
    ("add_ai_voltage_chan", "AIChannelCollection"), ("add_ci_ang_encoder_chan", "CIChannelCollection"),
    ("add_ao_voltage_chan", "AOChannelCollection")])
def test_the_fake_channels_take_the_real_arguments(name, method):
    from nidaqmx.task import collections
    assert _params(getattr(getattr(collections, method), name)) == _params(getattr(getattr(fake, method), name))


def test_the_fake_task_timing_and_errors_take_the_real_arguments():
    from nidaqmx.task._timing import Timing
    for attr in ("__init__", "read", "write", "start", "stop", "close"):
        assert _params(getattr(real.Task, attr)) == _params(getattr(fake.Task, attr)), attr
    assert _params(Timing.cfg_samp_clk_timing) == _params(fake.Timing.cfg_samp_clk_timing)
    assert _params(real.errors.DaqError.__init__) == _params(fake.DaqError.__init__)
    for enum_name in ("AcquisitionType", "EncoderType", "AngleUnits", "RegenerationMode", "SampleTimingType"):
        real_enum, fake_enum = getattr(real.constants, enum_name), getattr(fake.constants, enum_name)
        for member in fake_enum:
            assert real_enum[member.name].value == member.value, (enum_name, member.name)


def _params(fn):
    return [(p.name, p.kind) for p in inspect.signature(fn).parameters.values()]


def run_lab(samples=200, **changes):
    with fake.installed():
        model = load_model(lab_graph(**changes))
        result = Session(model).run(samples)
        return model, result.signals, list(fake.LOG)


def calls(log, task, name=None):
    return [(call, args) for number, call, args in log if number == task and (name is None or call == name)]


def test_inputs_are_continuous_sample_clocked_tasks_read_frame_by_frame():
    model, signals, log = run_lab()
    tasks = {args["physical_channel"]: number for number, call, args in log if call.startswith("add_")}
    ai = tasks["Dev1/ai0"]
    assert tasks["Dev1/ai3"] == ai                                    # one task for the set
    adds = [args for _, args in calls(log, ai, "add_ai")]
    assert [(a["min_val"], a["max_val"]) for a in adds] == [(0.0, 10.0), (-1.0, 1.0)]
    (_, timing), = calls(log, ai, "cfg_samp_clk_timing")
    assert timing == {"rate": 1000.0, "source": "", "sample_mode": fake.AcquisitionType.CONTINUOUS,
                      "samps_per_chan": 10000, "active_edge": fake.Edge.RISING}
    steps = [c for c, _ in calls(log, ai)]
    assert steps[:5] == ["Task", "add_ai", "add_ai", "cfg_samp_clk_timing", "start"] and steps[-1] == "close"
    reads = [args["number_of_samples_per_channel"] for _, args in calls(log, ai, "read")]
    assert reads == [5] * 20 and sum(reads) == 100                    # 10 frames of 5 ticks at 1 kHz
    i = np.arange(100)
    expected = np.column_stack([60.0 * fake.ai_volts(0, i), fake.ai_volts(3, i)])
    assert signals["sensors.out"].tobytes() == expected.tobytes()


def test_each_encoder_is_a_ticks_task_on_the_given_clock():
    model, signals, log = run_lab()
    for channel, number in ((0, 3), (1, 4)):
        task = next(n for n, call, args in log if call == "add_ci" and args["physical_channel"] == f"Dev2/ctr{channel}")
        (_, add), = calls(log, task, "add_ci")
        assert add["decoding_type"] is fake.EncoderType.X_2 and add["units"] is fake.AngleUnits.TICKS
        assert add["pulses_per_rev"] == 2500 and add["zidx_enable"] is False and add["initial_angle"] == 0.0
        (_, timing), = calls(log, task, "cfg_samp_clk_timing")
        assert timing["source"] == "/Dev1/ai/SampleClock" and timing["rate"] == 1000.0
    i = np.arange(100)
    counts = np.column_stack([fake.counts(0, i), fake.counts(1, i)])
    assert signals["encoders.out"].tobytes() == (counts * (2 * np.pi / (2 * 2500))).tobytes()   # θ = n·2π/(d·N)


def test_outputs_queue_the_latency_then_each_frame_and_end_on_the_safe_value():
    model, signals, log = run_lab()
    task = next(n for n, call, args in log if call == "add_ao")
    steps = calls(log, task)
    names = [c for c, _ in steps]
    assert names[:4] == ["Task", "add_ao", "add_ao", "cfg_samp_clk_timing"]
    assert fake.TASKS[task].out_stream.regen_mode is fake.RegenerationMode.DONT_ALLOW_REGENERATION
    writes = [args for c, args in steps if c == "write"]
    prefill, frames, safe = writes[0], writes[1:-1], writes[-1]
    assert names.index("start") == names.index("write") + 1            # the D samples, then start
    assert prefill["data"].tobytes() == np.tile([[0.0], [1.0]], LATENCY).tobytes()   # the safe value, D times
    assert prefill["auto_start"] is False and not prefill["running"]
    assert [w["data"].shape for w in frames] == [(2, 5)] * 20           # channels × ticks, every frame
    assert all(w["auto_start"] is False and w["running"] and not w["on_demand"] for w in frames)
    sent = np.concatenate([w["data"] for w in frames], axis=1)
    command = np.clip(signals["command.out"] * (1 / 60), 0.0, 10.0)       # v = clip(scale·u, 0, 10 V)
    assert sent.tobytes() == np.vstack([command, command]).tobytes()
    assert names[-3:] == ["stop", "write", "close"]                    # stopped, the safe value at once
    assert safe["on_demand"] and safe["auto_start"] is True and safe["data"].ravel().tolist() == [0.0, 1.0]
    status = model.blocks["valves"].inst.status()
    assert status["safe_written"] and status["volts"] == [0.0, 1.0] and status["samples"] == 100


def test_a_device_that_is_not_there_names_those_that_are():
    with pytest.raises(UserError) as err:
        run_lab(sensors={"device": "Dev3"})
    text = err.value.render()
    assert "no NI-DAQmx device 'Dev3' on this machine" in text
    assert "allowed: Dev1 (PCI-6229), Dev2 (PCI-6602)" in text and "did you mean 'Dev2'?" in text


def test_a_channel_the_device_lacks_names_its_channels():
    with pytest.raises(UserError) as err:
        run_lab(valves={"channels": ["ao0", "ao4"]})
    text = err.value.render()
    assert "device 'Dev1' (nidaqmx) has no analogue output channel 'ao4'" in text
    assert "allowed: ao0, ao1, ao2, ao3" in text


def test_a_live_run_checks_the_device_before_anything_opens():
    with fake.installed():
        session = Session(load_model(lab_graph(encoders={"device": "Dev9"})))
        with pytest.raises(UserError, match="block 'encoders' .counter_in. cannot run live: no NI-DAQmx device 'Dev9'"):
            session.nodes["main"].live_check()
        assert not fake.TASKS                                         # nothing was opened


def test_without_the_driver_or_the_package_the_error_says_what_to_install(monkeypatch):
    with fake.installed(driver=False), pytest.raises(UserError, match=r"NI-DAQmx \(NI's driver\) is not installed"):
        Session(load_model(lab_graph())).run(10)
    monkeypatch.setitem(sys.modules, "nidaqmx", None)                 # the package missing: import fails
    with pytest.raises(UserError) as err:
        Session(load_model(lab_graph())).run(10)
    assert "the nidaqmx backend needs the nidaqmx package" in err.value.render()
    assert "pip install 'rehabflow[daq]'" in err.value.render()


def test_counters_without_a_sample_clock_are_refused_at_load_time():
    with pytest.raises(UserError, match="NI-DAQmx counters need a sample clock terminal"):
        load_model(lab_graph(encoders={"clock": ""}))
