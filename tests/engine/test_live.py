"""Live runs in one process (pipeline/runtime/pacing.py): frames released when their last sample
is due, timed, overruns handled by the declared policy, and however the run ends (its end, an
overrun, Ctrl-C, SIGTERM) the devices safe first, then the recording closed with an end record
saying how. Wall-clock durations are never asserted; the order of events and the counts are."""
import gc
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import UserError
from pipeline.recording import load
from pipeline.recording.writer import Recorder
from pipeline.runtime import Listener, Session
from pipeline.runtime.pacing import LiveOptions, Overrun
from pipeline.validation import load_model

ROOT = Path(__file__).resolve().parents[2]


def actuated(journal, rate=1000.0, frame=10, delay=0.0, live=None, **actuator) -> dict:
    graph = {"graph": "actuated", "rate": rate, "frame": frame,
             "blocks": {"wave": {"type": "sine_wave", "frequency": 2.0},
                        "valve": {"type": "scratch_actuator", "journal": str(journal), "delay": delay, **actuator}},
             "wires": ["wave -> valve"]}
    if live:
        graph["live"] = live
    return graph


def journal_of(path) -> list[str]:
    return Path(path).read_text(encoding="utf-8").splitlines()


def test_frames_are_released_when_their_last_sample_is_due_never_before(scratch, tmp_path):
    model = load_model(actuated(tmp_path / "j"))
    out = tmp_path / "live.mcap"
    result = Session(model).run(200, listeners=[Recorder(out, model)], live=LiveOptions(speed=20.0))
    rec = load(out)
    timing = rec.timing["session"]
    assert len(timing.index) == 20 and timing.index.tolist() == list(range(20))    # every frame timed
    assert np.all(timing.data[:, 0] >= 0.0)            # lateness: no frame started before its release
    assert np.all(timing.data[:, 1] > 0.0)             # each took some time
    assert result.timing["session"]["frames"] == 20
    assert rec.metadata["rehabflow.end"]["outcome"] == "complete"
    frames = [line for line in journal_of(tmp_path / "j") if line.startswith("frame")]
    assert frames == [f"frame {k} 10" for k in range(0, 200, 10)]


def test_overrun_policy_stop_ends_the_run_devices_safe_before_the_recording_closes(scratch, tmp_path):
    journal = tmp_path / "j"
    model = load_model(actuated(journal, delay=0.03, live={"overrun": "stop"}))    # 30 ms of a 10 ms frame
    out = tmp_path / "overrun.mcap"

    class Order(Listener):
        def end(self, result):
            Path(journal).open("a").write("recording closed\n")
    with pytest.raises(Overrun, match="overran its deadline"):
        Session(model).run(1000, listeners=[Recorder(out, model), Order()], live=LiveOptions(speed=1.0, overrun="stop"))
    lines = journal_of(journal)
    assert lines[0] == "open" and lines[1] == "frame 0 10"
    assert lines[-3:] == ["safe 0", "close", "recording closed"]
    end = load(out).metadata["rehabflow.end"]
    assert end["outcome"] == "overrun" and "overran" in end["message"] and end["samples"] == "10"


@pytest.mark.parametrize("policy", ["count", "warn"])
def test_overruns_are_counted_and_the_run_goes_on(scratch, tmp_path, policy):
    warned = []
    model = load_model(actuated(tmp_path / "j", delay=0.015))      # 15 ms in each 10 ms frame
    result = Session(model).run(100, live=LiveOptions(speed=1.0, overrun=policy), warn=warned.append)
    timing = result.timing["session"]
    assert result.ending.outcome == "complete" and timing["frames"] == 10
    assert timing["overruns"] == 10                     # every frame ended after the next was due
    assert (len(warned) >= 1) == (policy == "warn")
    assert all("overrun at frame" in text for text in warned)


def test_ctrl_c_ends_a_live_run_with_the_devices_safe_and_an_end_record(scratch, tmp_path):
    journal, out = tmp_path / "j", tmp_path / "interrupted.mcap"
    model = load_model(actuated(journal))

    class CtrlC(Listener):
        def frame(self, k0, n, frames):
            if k0 + n >= 250:
                raise KeyboardInterrupt
    session = Session(model)
    session.batch_samples = 50                          # deliver (and so interrupt) early
    with pytest.raises(KeyboardInterrupt):
        session.run(10_000, listeners=[Recorder(out, model), CtrlC()], live=LiveOptions(speed=5.0))
    assert journal_of(journal)[-2:] == ["safe 0", "close"]
    rec = load(out)
    assert not rec.truncated
    assert rec.metadata["rehabflow.end"]["outcome"] == "interrupted"
    assert len(rec["wave.out"].data) == int(rec.metadata["rehabflow.end"]["samples"]) >= 250


def test_a_device_that_refuses_a_live_run_is_an_error_before_anything_opens(scratch, tmp_path):
    journal = tmp_path / "j"
    model = load_model(actuated(journal, refuse_live=True))
    with pytest.raises(UserError) as caught:
        Session(model).run(100, live=LiveOptions(speed=1.0))
    assert caught.value.messages[0] == ("block 'valve' (scratch_actuator) cannot run live: the device is "
                                        "not connected")
    assert "open" not in journal_of(journal)            # only safe() and close() ran
    Session(model).run(100)                             # a simulation does not ask


def run_then_signal(tmp_path, signum, *extra) -> tuple:
    """`rehabflow run --live --record` of the basics demo for a long time; the signal once the
    recording holds data; (exit status, stderr, the recording)."""
    out = tmp_path / "signalled.mcap"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "run", "graphs/basics_demo.yaml", "--live",
                             "--duration", "600", "--record", str(out), *extra],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and out.stat().st_size > 20_000:     # the run has been recording a while
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err, load(out)


@pytest.mark.parametrize("signum, status, outcome", [(signal.SIGTERM, 143, "terminated"),
                                                     (signal.SIGINT, 130, "interrupted")])
def test_a_signal_ends_a_recording_run_with_its_end_record(tmp_path, signum, status, outcome):
    code, err, rec = run_then_signal(tmp_path, signum, "--in-process")
    assert code == status, err
    assert not rec.truncated
    end = rec.metadata["rehabflow.end"]
    assert end["outcome"] == outcome
    assert int(end["samples"]) == len(rec["plant.out"].data) > 0
    assert len(rec.timing["session"].index) > 0


def test_sigterm_ends_a_session_over_zenoh_with_its_end_record(tmp_path):
    code, err, rec = run_then_signal(tmp_path, signal.SIGTERM, "--zenoh")
    assert code == 143, err
    end = rec.metadata["rehabflow.end"]
    assert end["outcome"] == "terminated" and not rec.truncated
    assert len(rec.timing["main"].index) > 0


def two_nodes(journal, delay, overrun) -> dict:
    graph = actuated(journal, delay=delay, live={"overrun": overrun, "deadline_ms": 50})
    graph["nodes"] = {"source": ["wave"], "drive": ["valve"]}
    return graph


def test_a_node_that_overruns_every_frame_is_counted_over_zenoh(scratch, tmp_path):
    from pipeline.transport.launcher import run_over_zenoh
    model = load_model(two_nodes(tmp_path / "j", delay=0.015, overrun="count"))
    result, _ = run_over_zenoh(model, graph=None, samples=200, taps=[], threads=True, speed=1.0,
                               live=LiveOptions.from_graph(model.flat.live, 1.0))
    assert result.ending.outcome == "complete"
    drive = result.timing["drive"]
    assert drive["frames"] == 20 and drive["overruns"] >= 19       # every frame but perhaps the first
    assert journal_of(tmp_path / "j")[-2:] == ["safe 0", "close"]


def test_overrun_policy_stop_ends_a_session_over_zenoh_with_the_devices_safe(scratch, tmp_path):
    from pipeline.transport.launcher import SessionFailed, run_over_zenoh
    journal = tmp_path / "j"
    model = load_model(two_nodes(journal, delay=0.015, overrun="stop"))
    with pytest.raises(SessionFailed, match="overran its deadline"):
        run_over_zenoh(model, graph=None, samples=10_000, taps=[], threads=True, speed=1.0,
                       live=LiveOptions.from_graph(model.flat.live, 1.0))
    lines = journal_of(journal)
    frames = [line for line in lines if line.startswith("frame")]
    assert len(frames) < 100                             # it stopped soon, not after 100 frames
    assert lines[-2:] == ["safe 0", "close"]


def test_while_a_run_is_paced_the_objects_of_its_process_are_out_of_the_garbage_collectors_passes(scratch, tmp_path):
    """A full collection goes over every object of the process and stops every thread meanwhile
    (135-175 ms with the main job's kernels loaded): the objects that exist when a live run starts
    are frozen while it runs (pipeline/heap.py), and given back to the collector when it ends. A
    simulation leaves the collector alone. The actuator notes the heap's state at every frame."""
    for live, heap in ((True, "frozen"), (False, "collected")):
        journal = tmp_path / f"journal-{live}"
        model = load_model(actuated(journal, note_heap=True))
        Session(model).run(50, live=LiveOptions(speed=20.0) if live else None)
        assert [line.split()[-1] for line in journal_of(journal) if line.startswith("frame")] == [heap] * 5
        assert gc.get_freeze_count() == 0                  # everything given back at the end


def test_the_nodes_of_a_live_session_over_zenoh_run_with_the_heap_frozen(scratch, tmp_path):
    from pipeline.transport.launcher import run_over_zenoh
    graph = actuated(tmp_path / "j", note_heap=True, live={"deadline_ms": 50})
    graph["nodes"] = {"source": ["wave"], "drive": ["valve"]}
    model = load_model(graph)
    result, _ = run_over_zenoh(model, graph=None, samples=100, taps=[], threads=True, speed=1.0,
                               live=LiveOptions.from_graph(model.flat.live, 1.0))
    assert result.ending.outcome == "complete"
    heap = [line.split()[-1] for line in journal_of(tmp_path / "j") if line.startswith("frame")]
    assert heap == ["frozen"] * 10
    assert gc.get_freeze_count() == 0                      # the last node to end gave it back
