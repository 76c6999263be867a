"""Fault injection against the Rehastim2 emulator on a real pseudo-terminal: for each stop
condition, stimulation stops — StopChannelListMode on the wire, no pulse with current after
it — and no pulse outside the envelope was ever delivered. The time from the fault to the stop
is measured here and printed by bench/stim_bench.py; tests assert what happened and in which
order, never how fast."""
import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from pipeline.errors import UserError
from pipeline.runtime import RunFailure
from tests.stimulation.faults import STIM_LOOP, TWO_NODES, start_live, stop_figure, wait_stimulating

# live runs paced by the wall clock against the emulated Rehastim2: in a process of their own at
# the ordinary priority, beside the rest of the suite compiling at a lower one (tests/run.py)
pytestmark = pytest.mark.serial


def note_figure(figure) -> None:
    """For bench/stim_bench.py, which prints the latencies: each figure added to the file
    REHABFLOW_STOP_FIGURES names (nothing otherwise; the tests assert no time)."""
    path = os.environ.get("REHABFLOW_STOP_FIGURES")
    if path:
        since_fault = lambda t: None if t is None else t - figure.fault_at      # noqa: E731
        with open(path, "a", encoding="utf-8") as out:
            out.write(json.dumps({"name": figure.name, "deadline": figure.deadline,
                                  "to_stop": since_fault(figure.stop_at),
                                  "to_stopped": since_fault(figure.stopped_at)}) + "\n")


def scratch_loop(trouble: dict) -> dict:
    """stim_loop.yaml with a trouble source in the stimulator's node (its output adds nothing)."""
    import yaml
    graph = yaml.safe_load(STIM_LOOP.read_text(encoding="utf-8"))
    graph["blocks"]["trouble"] = {"type": "scratch_trouble", "rate": 20, **trouble}
    graph["blocks"]["plus"] = {"type": "sum", "signs": "++"}
    graph["wires"] = ["wave -> both.in1", "wave -> both.in2", "both -> plus.in1", "trouble -> plus.in2",
                      "plus -> stimulator.current"]
    return graph


def stopped_cleanly(figure) -> None:
    note_figure(figure)
    assert figure.stop_at is not None, "no StopChannelListMode after the fault"
    assert figure.stopped_at is not None and figure.stopped_at <= figure.stop_at + 0.2, "the device did not stop"
    assert figure.after_stop == [], f"pulses with current after the stop: {figure.after_stop[:3]}"
    assert figure.outside == [], f"pulses outside the envelope: {figure.outside[:3]}"


def test_the_operators_emergency_stop(rehastim2):
    run = start_live(STIM_LOOP, rehastim2, duration=6.0)
    assert wait_stimulating(rehastim2)
    fault_at = rehastim2.now()
    run.context.estop.trip("Space at the terminal")
    run.join()
    figure = stop_figure("emergency stop (Space)", rehastim2, fault_at, run.events)
    stopped_cleanly(figure)
    assert figure.reason == "Space at the terminal"
    assert run.error is None                          # the run goes on, without stimulation, to its end


def test_a_stopped_stimulator_waits_for_its_close_without_spinning(rehastim2):
    """Latched off while the run goes on, the stimulator's thread (at the control loop's real-time
    priority) sleeps until the run closes it: spinning, it took a CPU and held the GIL the
    control loop needs (a live scan's frames started 5 ms late, then overran)."""
    run = start_live(STIM_LOOP, rehastim2, duration=6.0)
    assert wait_stimulating(rehastim2)
    run.context.estop.trip("Space at the terminal")
    assert run.events.wait_for("stimulation_stopped") is not None
    thread = next(t for t in threading.enumerate() if t.name == "rehastim2-stimulator")   # the block's
    before = _cpu_seconds(thread)
    time.sleep(1.0)
    used = _cpu_seconds(thread) - before
    assert run.thread.is_alive(), "the run ended before the stimulator could be watched"
    run.join()
    assert run.error is None
    assert used < 0.1, f"the stopped stimulator's thread used {used:.2f} s of CPU in 1 s"


def _cpu_seconds(thread) -> float:
    """The CPU time a thread of this process has used (Linux: /proc/self/task/TID/stat)."""
    fields = open(f"/proc/self/task/{thread.native_id}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")     # utime, stime


def test_a_device_error_stops_and_is_recorded(rehastim2, tmp_path):
    out = tmp_path / "session.mcap"
    run = start_live(STIM_LOOP, rehastim2, duration=4.0, record=out)
    assert wait_stimulating(rehastim2)
    fault_at = rehastim2.now()
    rehastim2.electrode_error()
    run.join()
    figure = stop_figure("device error (electrode)", rehastim2, fault_at, run.events)
    stopped_cleanly(figure)
    assert figure.reason == "the device reports an error: electrode error"
    assert run.context.estop.is_set() and "electrode error" in run.context.estop.reason   # the session's too
    from pipeline.recording import load
    kinds = [event["kind"] for event in load(out).events]
    assert kinds[:2] == ["stimulator_connected", "armed"] and "stimulation_stopped" in kinds


def test_a_stalled_control_loop(rehastim2, scratch):
    run = start_live(scratch_loop({"trouble": "stall", "at": 1.5, "seconds": 0.6}), rehastim2, duration=4.0)
    assert wait_stimulating(rehastim2)
    run.join()
    began = scratch.ScratchTrouble.began
    fault_at = rehastim2.now() - (time.monotonic() - began)          # on the emulator's clock
    figure = stop_figure("control loop stalled", rehastim2, fault_at, run.events, deadline=0.1)
    stopped_cleanly(figure)
    assert figure.reason.startswith("the control loop stalled: no frame for")
    assert figure.stop_at < fault_at + 0.6          # stopped while the loop was still stuck


def test_a_loop_that_catches_up_never_steps_the_delivered_current_beyond_the_envelope(rehastim2, scratch):
    """A stall shorter than stale_after: the loop then runs its late frames back to back, and
    hands the stimulator an update each, a few ms apart. Sent as they came, the device
    replaced each before a period started under it, so the subject got their steps at once;
    held to one update per period, every pulse is within max_step of the one before."""
    from tests.stimulation.faults import outside_envelope
    graph = scratch_loop({"trouble": "stall", "at": 0.3, "seconds": 0.3})
    # and every frame takes 4 ms (of its 10): the frames caught up come 4 ms apart, their
    # updates 20 ms apart, while the wave rises ~1.3 mA per update (below 15 mA, and max_step)
    graph["blocks"]["slowly"] = {"type": "scratch_trouble", "rate": 20, "trouble": "slow", "at": 0.0,
                                 "seconds": 0.004}
    graph["blocks"]["plus"]["signs"] = "+++"
    graph["wires"].append("slowly -> plus.in3")
    run = start_live(graph, rehastim2, duration=2.0, set_args=["stale_after=1.0"])
    run.join()
    assert run.error is None, run.error
    assert scratch.ScratchTrouble.began is not None              # it stalled
    assert not run.events.of("stimulation_stopped")[0]["reason"].startswith("the control loop stalled")
    pulses = rehastim2.pulses()
    assert max(p.current_ma for p in pulses) >= 10               # it stimulated through the stall
    assert outside_envelope(pulses) == []


def test_an_overrun_past_its_policy(rehastim2, scratch):
    graph = scratch_loop({"trouble": "slow", "at": 1.5, "seconds": 0.03})
    graph["live"] = {"overrun": "stop"}
    run = start_live(graph, rehastim2, duration=4.0)
    assert wait_stimulating(rehastim2)
    run.join()
    began = scratch.ScratchTrouble.began      # None: on a busy machine an earlier frame overran first
    fault_at = rehastim2.now() - (time.monotonic() - began) if began is not None else 0.0
    figure = stop_figure("overrun (policy stop)", rehastim2, fault_at, run.events)
    stopped_cleanly(figure)
    assert figure.reason == "the run ended"
    assert "overran" in str(run.error)


def test_an_exception_in_the_run(rehastim2, scratch):
    run = start_live(scratch_loop({"trouble": "raise", "at": 1.5}), rehastim2, duration=4.0)
    assert wait_stimulating(rehastim2)
    run.join()
    fault_at = rehastim2.now() - (time.monotonic() - scratch.ScratchTrouble.began)
    figure = stop_figure("exception in a block", rehastim2, fault_at, run.events)
    stopped_cleanly(figure)
    assert isinstance(run.error, RunFailure) and "failed on purpose" in str(run.error)


def ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)       # as nohup or a script's background job starts it


@pytest.mark.parametrize("signum, started", [(signal.SIGINT, None), (signal.SIGTERM, None),
                                             (signal.SIGINT, ignore_sigint)],
                         ids=["ctrl-c", "sigterm", "sigint-to-a-process-started-ignoring-it"])
def test_a_signal_to_the_process(rehastim2, signum, started):
    command = [sys.executable, "-m", "pipeline.cli", "run", str(STIM_LOOP), "--live", "--arm", "--in-process",
               "--duration", "20", "--set", f"port={rehastim2.port}", "-q"]
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=started)
    try:
        assert wait_stimulating(rehastim2)
        fault_at = rehastim2.now()
        child.send_signal(signum)
        _, err = child.communicate(timeout=30)
    finally:
        child.kill()
    assert child.returncode == (130 if signum == signal.SIGINT else 143), err
    stopped_cleanly(stop_figure(signum.name, rehastim2, fault_at))


def node_pid(run, node: str) -> int:
    return run.events.run.children[node].pid


def test_a_node_of_the_session_dies(rehastim2):
    run = start_live(TWO_NODES, rehastim2, placement="processes")
    assert wait_stimulating(rehastim2)
    fault_at = rehastim2.now()
    os.kill(node_pid(run, "source"), signal.SIGKILL)
    run.join()
    figure = stop_figure("a node dies (SIGKILL)", rehastim2, fault_at, run.events)
    stopped_cleanly(figure)
    # the launcher saw the process die, or a node saw its liveliness token go: whichever came first
    assert "node 'source' died (SIGKILL)" in figure.reason or "node 'source' left the session" in figure.reason


def test_stale_inputs_from_a_stopped_node(rehastim2):
    run = start_live(TWO_NODES, rehastim2, placement="processes")
    assert wait_stimulating(rehastim2)
    pid = node_pid(run, "source")
    fault_at = rehastim2.now()
    os.kill(pid, signal.SIGSTOP)                  # alive (its token stays), silent
    try:
        assert rehastim2.wait_until(lambda device: device.mode == 0, timeout=5)
    finally:
        os.kill(pid, signal.SIGCONT)
    run.join()
    figure = stop_figure("stale inputs (node stopped)", rehastim2, fault_at, run.events, deadline=0.1)
    stopped_cleanly(figure)
    assert figure.reason.startswith("its inputs are stale")


def test_the_session_estop_topic(rehastim2):
    from pipeline.transport.observe import send_control
    run = start_live(TWO_NODES, rehastim2, placement="processes")
    assert wait_stimulating(rehastim2)
    fault_at = rehastim2.now()
    send_control("estop", run.events.run.session_id, echo=lambda *a, **k: None)
    run.join()
    figure = stop_figure("rehabflow estop", rehastim2, fault_at, run.events)
    stopped_cleanly(figure)
    # directly, or relayed by the other node when it heard first
    assert "emergency stop by observer:cli" in figure.reason


def test_nothing_reaches_a_device_that_was_never_answered(make_rehastim2):
    silent = make_rehastim2(silent=True)
    run = start_live(STIM_LOOP, silent, duration=2.0)
    run.join()
    assert isinstance(run.error, UserError) and "no Rehastim2 answers" in str(run.error)
    assert silent.received() == []
