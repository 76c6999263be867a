"""The rehastim2 sink against the emulator on a real pseudo-terminal: what it sends and when —
nothing before the handshake, nothing with current before it is armed, keep-alives while it
waits, the envelope applied to every update (checked against a direct computation of the
envelope's rules), shadow mode never arming — and the bad input that must be a clear error
before anything reaches the device."""
import math
import os
import pty
import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial

from blocks.io.rehastim2.codec import (GetStimulationMode, InitAck, InitChannelListMode, StartChannelListMode,
                                       Watchdog)
from pipeline.cli.live_display import LiveDisplay
from pipeline.errors import UserError
from tests.stimulation.faults import STIM_LOOP, start_live, wait_stimulating

# live runs paced by the wall clock against the emulated Rehastim2: in a process of their own at
# the ordinary priority, beside the rest of the suite compiling at a lower one (tests/run.py)
pytestmark = pytest.mark.serial

ROOT = Path(__file__).resolve().parents[2]
LIVE_GRAPH = ROOT / "graphs" / "emg_intent_live.yaml"
RATIO = 50                 # stim_loop.yaml: 1000 Hz base rate, updates at 20 Hz


def host_packets(emulator) -> list:
    """The valid packets the host sent, in order."""
    return [record.packet for record in emulator.received() if record.packet is not None]


def kept_alive_to_its_end(emulator) -> bool:
    """No watchdog timeout before the host's last packet. The device's watchdog runs out 1.2 s
    after the host's last packet even once a run has ended (the real one then drops the PC), so
    a test that looks more than 1.2 s after the run's last keep-alive (a loaded machine winds a
    run down slower) sees that timeout, which says nothing about the run."""
    last = max(record.t for record in emulator.received() if record.packet is not None)
    return all(expiry > last for expiry in emulator.watchdog_timeouts())


def asked_current(sample: int) -> float:
    """stim_loop.yaml's wave at an update: 10·sin(2π·0.5·t − π/2) + 10 mA, t = tick / 20 Hz."""
    t = (sample // RATIO) / 20.0
    return 10.0 * math.sin(2 * math.pi * 0.5 * t - 1.5707963) + 10.0


def envelope_by_hand(asked: list[float], max_current=15.0, max_step=2.0) -> list[float]:
    """stim_loop's envelope (clamp), its width inside every limit: the current clamped to
    max_current, then to ±max_step of the last one, on the 1 mA grid rounded towards the last."""
    sent, last = [], 0.0
    for current in asked:
        current = min(max(current, 0.0), max_current)
        current = min(max(current, last - max_step), last + max_step)
        current = math.floor(current + 1e-9) if current >= last else math.ceil(current - 1e-9)
        sent.append(float(current))
        last = current
    return sent


def test_nothing_is_sent_before_the_handshake_and_the_channel_list_only_once_armed(rehastim2):
    run = start_live(STIM_LOOP, rehastim2, duration=2.0).join()
    assert run.error is None
    packets = host_packets(rehastim2)
    kinds = [type(p) for p in packets]
    assert kinds[:2] == [InitAck, GetStimulationMode]             # the device's Init answered first
    first_init = kinds.index(InitChannelListMode)
    assert StartChannelListMode not in kinds[:first_init]         # no update before the channel list
    armed = run.events.of("armed")
    assert len(armed) == 1 and armed[0]["by"] == "--arm"
    assert kept_alive_to_its_end(rehastim2)


def test_the_operator_arms_and_until_then_the_link_is_kept_alive_and_nothing_stimulates(rehastim2):
    run = start_live(STIM_LOOP, rehastim2, arming="operator", duration=5.0)
    assert rehastim2.wait_until(lambda device: device.connected, 240.0)
    time.sleep(2.0)                                               # longer than the device's 1.2 s watchdog
    assert InitChannelListMode not in [type(p) for p in host_packets(rehastim2)]
    assert [p for p in rehastim2.pulses() if p.current_ma > 0] == []
    assert Watchdog in [type(p) for p in host_packets(rehastim2)]
    assert rehastim2.watchdog_timeouts() == [] and rehastim2.connected
    run.context.operator_armed.set()
    assert wait_stimulating(rehastim2, 5.0)
    run.join()
    assert run.error is None and run.events.of("armed")[0]["by"] == "the operator"


def test_a_run_that_may_never_arm_stimulates_nothing(rehastim2):
    run = start_live(STIM_LOOP, rehastim2, arming="never", duration=3.0).join()
    assert run.error is None
    assert InitChannelListMode not in [type(p) for p in host_packets(rehastim2)]
    assert rehastim2.pulses() == [] and kept_alive_to_its_end(rehastim2)
    assert run.events.of("armed") == []


def test_shadow_never_arms_and_records_what_the_envelope_would_have_sent(rehastim2, tmp_path):
    out = tmp_path / "shadow.mcap"
    run = start_live(STIM_LOOP, rehastim2, shadow=True, duration=3.0, record=out).join()
    assert run.error is None
    assert InitChannelListMode not in [type(p) for p in host_packets(rehastim2)]
    assert rehastim2.pulses() == [] and kept_alive_to_its_end(rehastim2)
    from pipeline.recording import load
    would = [e for e in load(out).events if e["kind"] == "would_send"]
    assert len(would) >= 40                                       # 3 s at 20 Hz, from the first frame
    samples = [e["sample"] for e in would]
    assert samples == sorted(samples) and all(s % RATIO == 0 for s in samples)
    expected = envelope_by_hand([asked_current(s) for s in samples])
    assert [e["current"] for e in would] == [[c, c] for c in expected]
    assert all(e["pulse_width"] == [200, 200] and e["mode"] == [0, 0] for e in would)
    assert max(expected) == 15.0 and any(e["kind"] == "limit" for e in load(out).events)   # it did clamp


def test_the_live_graph_stimulates_within_the_subjects_envelope(rehastim2):
    """graphs/emg_intent_live.yaml against the emulator: the law's currents on the profile's
    channels, every pulse within its envelope (subject 1: 15 mA, 400 µs, 6 µC, 5 mA a step)."""
    from tests.stimulation.faults import outside_envelope
    run = start_live(LIVE_GRAPH, rehastim2, duration=9.0, port_setting="stimulator.port")
    run.join()
    assert run.error is None, run.error
    pulses = rehastim2.pulses()
    assert {p.channel for p in pulses if p.current_ma > 0} == {1, 2}     # grasp (FPL) and release (EDC)
    assert {p.width_us for p in pulses if p.current_ma > 0} == {350}
    envelope = {"max_current": 15, "max_pulse_width": 400, "max_charge": 6, "max_step": 5, "max_on": 20}
    assert outside_envelope(pulses, envelope) == []
    assert run.events.of("stimulation_stopped")[0]["stop_on_the_wire"]


def test_the_terminal_shows_the_stimulator_its_channels_the_envelope_and_the_limit_hits(rehastim2):
    master, slave = pty.openpty()
    with os.fdopen(slave, "w", encoding="utf-8", closefd=True) as terminal:
        display = LiveDisplay(1.0, stream=terminal)
        run = start_live(STIM_LOOP, rehastim2, duration=3.0, listeners=[display]).join()
        assert run.error is None
        terminal.flush()
        shown = b""
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:
                break
            shown += chunk
            if len(chunk) < 65536:
                break
    os.close(master)
    text = shown.decode("utf-8", "replace")
    assert "stimulator: ARMED on " + rehastim2.port in text
    assert "FPL ch 1: " in text and "EDC ch 2: " in text and " mA 200 µs single" in text
    assert "envelope: ≤15 mA, ≤300 µs, 10–50 Hz, ≤4 µC, ±2 mA/update, ≤30 s on; clamp" in text
    assert "limit hits: " in text and "ch 1 max_step ×" in text


# ---------------------------------------------------------------------------- bad input
def rehabflow(*args, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def assert_clear_error(done: subprocess.CompletedProcess, *words) -> None:
    assert done.returncode != 0
    assert "Traceback" not in done.stderr and "error" in done.stderr, done.stderr
    for word in words:
        assert word in done.stderr, done.stderr


def test_a_port_that_does_not_exist_is_a_clear_error():
    done = rehabflow("run", str(STIM_LOOP), "--live", "--arm", "--set", "port=/dev/rehastim2-none")
    assert_clear_error(done, "/dev/rehastim2-none")


def test_a_busy_port_is_a_clear_error_and_the_device_hears_nothing(rehastim2):
    with serial.Serial(rehastim2.port, exclusive=True):
        done = rehabflow("run", str(STIM_LOOP), "--live", "--arm", "--set", f"port={rehastim2.port}")
    assert_clear_error(done, rehastim2.port, "busy")
    assert host_packets(rehastim2) == []


def test_a_device_that_never_answers_is_a_clear_error_and_nothing_is_armed(make_rehastim2):
    silent = make_rehastim2(silent=True)
    run = start_live(STIM_LOOP, silent, duration=2.0).join()
    assert isinstance(run.error, UserError) and silent.port in str(run.error)
    assert run.events.of("armed") == []


def test_bytes_that_are_not_sciencemode_are_a_clear_error(rehastim2):
    rehastim2.garble_output()
    run = start_live(STIM_LOOP, rehastim2, duration=2.0).join()
    assert isinstance(run.error, UserError)
    assert run.events.of("armed") == [] and rehastim2.pulses() == []


@pytest.mark.parametrize("setting, words", [
    ("stimulator.envelope={max_current: 200, max_pulse_width: 300, frequency: [10, 50], max_charge: 4, "
     "max_step: 2, max_on: 30}", ["max_current 200 mA is beyond what the device can deliver", "130 mA"]),
    ("stimulator.channels=[1, 9]", ["channels", "[1, 8]"]),
    ("stimulator.envelope=null", ["cannot run live", "safety envelope"]),
    ("port=''", ["cannot run live", "serial port"]),
])
def test_a_stimulator_that_cannot_run_live_is_refused_before_any_device_opens(rehastim2, setting, words):
    port = [] if setting.startswith("port=") else ["--set", f"port={rehastim2.port}"]
    checked = rehabflow("validate", str(STIM_LOOP), "--live", *port, "--set", setting)
    assert_clear_error(checked, *words)
    done = rehabflow("run", str(STIM_LOOP), "--live", "--arm", *port, "--set", setting)
    assert_clear_error(done, *words)
    assert host_packets(rehastim2) == []                          # the port was never even opened
