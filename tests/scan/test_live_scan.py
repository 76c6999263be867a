"""The live matrix scan (rehabflow scan --live) against the real things: the Rehastim2 emulator on
a pty, and a data glove over LSL inside a network namespace of the test's own (tests/netns.py;
those tests skip where `ip netns` is not available) or the simulated glove.

On simulated hardware (the emulator, the simulated hand) a live scan reaches the simulation's
result trial for trial, and what reached the device is what the scan asked: only the scanned
array's channel, each trial's current, within the envelope, stopped after every trial. A glove
that stops answering mid-scan is a clear error, stimulation stops, and the scan resumes from its
state. A live scan that could not stimulate what it asks is refused before any device opens."""
import os
import re
import selectors
import signal
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.calibration import read_keys
from pipeline.cli import main
from pipeline.errors import UserError
from pipeline.scan import scan
from pipeline.scan.live import LiveTrials
from pipeline.testing import run_block
from tests.netns import Namespace, why_unavailable
from tests.scan.glove_outlet import readings
from tests.stimulation.faults import outside_envelope

# live runs paced by the wall clock against the emulated Rehastim2: in a process of their own at
# the ordinary priority, beside the rest of the suite compiling at a lower one (tests/run.py)
pytestmark = pytest.mark.serial

ROOT = Path(__file__).resolve().parents[2]
SUBJECT = ROOT / "graphs" / "subjects" / "subject2.yaml"
ENVELOPE = {"max_current": 15, "max_pulse_width": 400, "max_charge": 6, "max_step": 5, "max_on": 20}   # subject 2's
REST_ANGLES = [30.0, 40.0, 28.0, 35.0, 33.0, 42.0, 29.0, 38.0]
NO_NETNS = why_unavailable()
needs_netns = pytest.mark.skipif(bool(NO_NETNS), reason=f"LSL tests need a network namespace: {NO_NETNS}")


def profile_copy(tmp_path: Path, name: str, tolerance: float = 3.0, max_current: float = 15.0) -> Path:
    """Subject 2's profile with another scan tolerance (fewer trials) or scan.max_current."""
    text = SUBJECT.read_text(encoding="utf-8")
    text = re.sub(r"(?m)^  tolerance: 3 ", f"  tolerance: {tolerance:g} ", text)
    text = re.sub(r"(?m)^(scan:\n  max_current:) 15 ", rf"\1 {max_current:g} ", text)
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def stimulated_trials(pulses, gap: float = 1.0) -> list[list]:
    """The pulses with current, one list per trial (a trial's pulses are 50 ms apart, trials seconds)."""
    groups = []
    for pulse in (p for p in pulses if p.current_ma > 0):
        if not groups or pulse.t - groups[-1][-1].t > gap:
            groups.append([])
        groups[-1].append(pulse)
    return groups


def test_a_live_scan_on_simulated_hardware_reaches_the_simulations_result(rehastim2, tmp_path):
    profile = profile_copy(tmp_path, "live.yaml", tolerance=13)        # subject 2's grasp: 5 trials
    trials = LiveTrials(profile, "grasp", glove="simulated", set_args=[f"stimulator.port={rehastim2.port}"])
    live = scan(profile, "grasp", trials=trials)
    simulated = scan(profile_copy(tmp_path, "simulated.yaml", tolerance=13), "grasp", write=False)
    assert live.outcome.within and live.written
    assert [t.candidate for t in live.outcome.trials] == [t.candidate for t in simulated.outcome.trials]
    for mine, theirs in zip(live.outcome.trials, simulated.outcome.trials):
        assert np.allclose(mine.measurement.angles, theirs.measurement.angles, rtol=0, atol=1e-9)
    best = live.outcome.best.candidate
    assert read_keys(profile, {"scan_grasp_pads": None, "scan_grasp_current": None}) == {
        "scan_grasp_pads": f"[{', '.join(best.pads)}]", "scan_grasp_current": f"{best.current:g}"}
    # what reached the device: the FPL channel only, 350 µs, each trial's current, within the envelope
    stimulating = [t.candidate for t in live.outcome.trials if not t.candidate.is_rest]
    pulses = rehastim2.pulses()
    groups = stimulated_trials(pulses)
    assert len(groups) == len(stimulating) >= 3
    assert {p.channel for p in pulses if p.current_ma > 0} == {1}
    assert {p.width_us for p in pulses if p.current_ma > 0} == {350}
    assert [max(p.current_ma for p in group) for group in groups] == [c.current for c in stimulating]
    assert all(1.3 <= group[-1].t - group[0].t <= 1.6 for group in groups)       # 1.5 s each
    assert outside_envelope(pulses, ENVELOPE) == []
    assert len([t for t in rehastim2.stop_times()]) >= len(live.outcome.trials)  # stopped after each


def test_a_trial_whose_stimulation_stopped_before_its_measurement_does_not_count(rehastim2, tmp_path):
    """An electrode error while a trial stimulates: the sink stops (latched), the trial is not
    scored as if it had stimulated, the scan stops with the trials before it kept."""
    profile = profile_copy(tmp_path, "electrode.yaml")
    trials = LiveTrials(profile, "grasp", glove="simulated", set_args=[f"stimulator.port={rehastim2.port}"])

    def after(trial):                  # trial 2 is the first to stimulate: the fault comes in trial 3
        if trial.number == 2:
            threading.Thread(target=electrode_error_in_the_second_stimulation, args=(rehastim2,), daemon=True).start()
    with pytest.raises(UserError) as err:
        scan(profile, "grasp", trials=trials, on_trial=after)
    state = tmp_path / "electrode.grasp.live-scan-state.json"
    assert re.search(r"the posture could not be measured \(the stimulator stopped before the posture was "
                     r"measured \(sample \d+\): .*electrode.*\): stimulation is off; the 2 trials so far are "
                     rf"kept in {re.escape(str(state))}", str(err.value)), str(err.value)
    groups = stimulated_trials(rehastim2.pulses())
    assert len(groups) == 2 and groups[-1][-1].t - groups[-1][0].t < 1.3      # the third trial cut short


def electrode_error_in_the_second_stimulation(emulator) -> None:
    """An electrode error 0.3 s after the second stimulating trial began."""
    def on_for_a_while(device):
        groups = stimulated_trials(device.pulses)
        return len(groups) >= 2 and groups[1][-1].t - groups[1][0].t >= 0.3
    if emulator.wait_until(on_for_a_while, 60.0):
        emulator.electrode_error()


def test_a_scan_the_stimulator_would_clamp_is_refused_before_any_device_opens(rehastim2, tmp_path):
    profile = profile_copy(tmp_path, "low.yaml")
    text = profile.read_text(encoding="utf-8").replace(
        "  envelope:\n    max_current: 15 ", "  envelope:\n    max_current: 12 ")
    profile.write_text(text, encoding="utf-8")
    with pytest.raises(UserError) as err:
        LiveTrials(profile, "grasp", glove="simulated", set_args=[f"stimulator.port={rehastim2.port}"])
    assert ("scan.max_current = 15 mA is above the stimulator's envelope on channel 1 (12 mA): the stimulator "
            "would clamp the scan's highest currents") in str(err.value)
    assert rehastim2.received() == []


def test_a_live_scan_needs_the_stimulators_port_and_asks_the_operator_or_arm(tmp_path, capsys):
    profile = profile_copy(tmp_path, "p.yaml")
    assert main(["scan", "--subject", str(profile), "--posture", "grasp", "--live", "--glove", "simulated",
                 "--arm"]) == 1
    err = capsys.readouterr().err
    assert "a live stimulator needs its serial port" in err and "block: stimulator" in err
    assert main(["scan", "--subject", str(profile), "--posture", "grasp", "--live"]) == 2      # stdin: no terminal
    assert "a live scan asks the operator before each trial" in capsys.readouterr().err
    assert main(["scan", "--subject", str(profile), "--posture", "grasp", "--arm"]) == 2
    assert "--arm and --glove are options of a live scan (--live)" in capsys.readouterr().err
    assert not (tmp_path / "p.grasp.live-scan-state.json").exists()


# ------------------------------------------------------------------ a glove over LSL (netns)
@pytest.fixture
def lab():
    with Namespace("glove") as ns:
        yield ns


def first_line(proc, timeout: float = 60.0) -> str:
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stdout, selectors.EVENT_READ)
        if not selector.select(timeout):
            proc.kill()
            raise AssertionError(f"no output within {timeout} s: {proc.communicate()[1]}")
    return proc.stdout.readline().strip()


def start_glove(lab, profile: Path, angles=REST_ANGLES) -> subprocess.Popen:
    proc = lab.start("python", "-m", "tests.scan.glove_outlet", f"--profile={profile}",
                     "--angles=" + ",".join(f"{a:g}" for a in angles), "--noise=0.5")
    assert first_line(proc) == "ready"
    return proc


@needs_netns
def test_the_glove_over_lsl_reads_the_angles_its_calibration_maps_the_sensors_to(lab, tmp_path):
    profile = profile_copy(tmp_path, "glove.yaml")
    start_glove(lab, profile)
    graph = tmp_path / "glove_only.yaml"
    graph.write_text(f"graph: glove_only\nrate: 100\nframe: 5\nprofile: {profile}\nblocks:\n"
                     f"  glove: {{type: {ROOT / 'graphs/subsystems/glove_lsl.yaml'}, glove: ${{glove}}}}\n"
                     "  zero: {type: constant, value: [0.0]}\n"
                     "wires:\n  - zero -> glove.flexor\n  - zero -> glove.extensor\n", encoding="utf-8")
    out, status = tmp_path / "signals.npz", tmp_path / "status.json"
    done = lab.run("python", "-m", "tests.blocks.io.lsl_processes", "run", graph, "--samples=200",
                   "--speed=1", f"--out={out}", f"--status={status}", timeout=240)
    assert done.returncode == 0, done.stderr
    angles = np.load(out)["glove.calibration.angles"]
    assert angles.shape == (200, 8)
    # 0.5 raw units of noise on a sensor whose 100° spans ~125 units: the mean within 0.1°
    assert np.allclose(angles.mean(axis=0), REST_ANGLES, atol=0.1), angles.mean(axis=0)


def scan_in(lab, profile: Path, port: str, *args) -> subprocess.Popen:
    """`rehabflow scan --live` with the LSL glove, inside the namespace (its output piped)."""
    return lab.start("python", "-m", "pipeline.cli", "scan", "--subject", profile, "--posture", "grasp",
                     "--live", "--arm", "--set", f"stimulator.port={port}", *args)


@needs_netns
def test_a_glove_that_stops_answering_mid_scan_stops_stimulation_and_the_scan_resumes(lab, tmp_path, rehastim2):
    profile = profile_copy(tmp_path, "silent.yaml")
    glove = start_glove(lab, profile)
    run = scan_in(lab, profile, rehastim2.port)
    # the glove stops answering (its process stopped, its connection kept) while a trial stimulates
    assert rehastim2.wait_until(lambda device: len(stimulated_trials(device.pulses)) >= 2, 120.0), run.stderr
    os.kill(glove.pid, signal.SIGSTOP)
    silent_at = rehastim2.now()
    out, err = run.communicate(timeout=120)
    assert run.returncode == 1, err
    state = tmp_path / "silent.grasp.live-scan-state.json"
    assert re.search(r"error: the posture could not be measured \(the glove: block 'glove\.sensors': LSL "
                     r"stream 'CyberGlove' .* was lost at sample \d+: no sample for 0\.\d s\): stimulation is "
                     rf"off; the 2 trials so far are kept in {re.escape(str(state))}", err), err
    assert "Traceback" not in err and "trial 2: " in out and "trial 3: " not in out
    # stimulation stopped: StopChannelListMode on the wire after the loss, no pulse with current
    # later than the loss (0.25 s) and the stop (well within a stimulation period or two)
    assert any(t > silent_at for t in rehastim2.stop_times())
    late = [p for p in rehastim2.pulses() if p.current_ma > 0 and p.t > silent_at + 0.25 + 0.2]
    assert late == []
    # the glove answers again: the same command resumes after the 2 trials kept
    os.kill(glove.pid, signal.SIGCONT)
    rehastim2.ready_for_a_client()
    again = scan_in(lab, profile, rehastim2.port, "--max-trials", "3")
    out, err = again.communicate(timeout=120)
    assert again.returncode == 1, err                       # not within ±3° after 3 trials: state kept
    assert f"(resumed after 2 trials from {state})" in out and "trial 3: " in out and "trial 1: " not in out
    assert state.exists()


def test_the_test_glove_reads_what_the_calibration_maps_back_to_its_angles():
    glove = yaml.safe_load(SUBJECT.read_text(encoding="utf-8"))["glove"]
    raw = readings(glove, np.asarray(REST_ANGLES))[[s - 1 for s in glove["sensors"]]]
    out = run_block("glove_calibration", {"flat": glove["flat"], "fist": glove["fist"]}, {"in": raw[None, :]})
    assert np.allclose(out["angles"][0], REST_ANGLES, atol=1e-9)
