"""Looking at a running session: `rehabflow status` and `rehabflow tap` (a node publishes a
signal only another node reads while nobody taps it), recording over zenoh, a router."""
import json
import os
import re
import shutil
import time

import numpy as np
import pytest

CHAIN = (os.path.join(os.path.dirname(__file__), "graphs", "chain3.yaml"))


@pytest.fixture
def live_chain(tx, tmp_path):
    """chain3 running live (an hour at real time) under a unique path; its session info."""
    from pipeline.transport import sessions
    path = tmp_path / f"chain-{time.monotonic_ns()}.yaml"
    path.write_text(open(CHAIN).read(), encoding="utf-8")
    proc = tx.start_cli("run", path, "--duration", 3600, "--speed", 1)
    info = tx.wait_for(lambda: next((s for s in sessions.running() if s.graph == str(path)), None), 120)
    assert info, "the session did not start"

    def nodes():
        got = tx.cli("status", "--session", info.session, "--json", timeout=60)
        if got.returncode:
            return None
        members = json.loads(got.stdout)["members"]
        states = {k: v for k, v in members.items() if k.startswith("node:")}
        return states if len(states) == 3 and all(v["state"] == "running" for v in states.values()) else None
    assert tx.wait_for(nodes, 180, 0.5), "the nodes did not all start"
    yield info, nodes, proc


def test_status_lists_the_nodes_their_health_and_counters(tx, live_chain, tmp_path):
    info, nodes, _ = live_chain
    proc = tx.cli("status", "--session", info.session)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith(f"session {info.session}: 3 nodes, graph hash ")
    assert "gaps" in lines[1] and "late" in lines[1] and "frames in" in lines[1]
    for name in ("acquire", "filter", "control"):
        row = next(line for line in lines if line.startswith(name))
        assert re.search(r"\brunning\s+yes\b", row), row
    # without --session: the newest session running on this machine. Other tests' sessions may
    # run beside this one, so it looks in a cache folder holding only this session's files
    from pipeline.transport import sessions
    alone = tmp_path / "cache"
    shutil.copytree(sessions.folder() / info.session, alone / "sessions" / info.session)
    proc = tx.cli("status", env={"REHABFLOW_CACHE_DIR": str(alone)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"session {info.session}: 3 nodes"), proc.stdout


def test_tap_shows_a_signal_and_a_node_publishes_it_only_while_tapped(tx, live_chain):
    info, nodes, _ = live_chain
    # g.out is read by no other node: control neither encodes nor publishes it untapped
    before = nodes()["node:control"]["frames_out"]
    time.sleep(0.5)
    assert nodes()["node:control"]["frames_out"] == before == 0
    proc = tx.cli("tap", "--session", info.session, "g.out", "--frames", 40, "--interval", 0.2)
    assert proc.returncode == 0, proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith("g.out  t=") and "samples/s" in last and "(40 frames)" in last, last
    assert any(c in last for c in "▁▂▃▄▅▆▇█")                 # the sparkline
    during = nodes()["node:control"]["frames_out"]
    assert during >= 40
    time.sleep(1.0)                                              # the tap has left: publishing stops
    settled = nodes()["node:control"]["frames_out"]
    time.sleep(1.0)
    assert nodes()["node:control"]["frames_out"] == settled
    # every sample: time and value, at the signal's own clock; the values are g.out's
    proc = tx.cli("tap", "--session", info.session, "mix.out", "--frames", 3, "--values")
    assert proc.returncode == 0, proc.stderr
    rows = [line.split() for line in proc.stdout.splitlines() if line and line[0].isdigit()]
    assert len(rows) == 30
    times = np.array([float(r[0]) for r in rows])
    assert np.allclose(np.diff(times), 0.001)


def test_tap_of_an_unknown_signal_names_what_exists(tx, live_chain):
    info, _, _ = live_chain
    proc = tx.cli("tap", "--session", info.session, "g.outt", "--frames", 1)
    assert proc.returncode == 1
    assert "no such block output" in proc.stderr and "g.out" in proc.stderr


def test_status_without_a_session_says_how_to_start_one(tx, tmp_path):
    proc = tx.cli("status", env={"REHABFLOW_CACHE_DIR": str(tmp_path / "empty-cache")})
    assert proc.returncode == 1
    assert "no rehabflow session is running on this machine" in proc.stderr


def test_a_recording_over_zenoh_has_one_message_per_frame_as_sent(tx, tmp_path):
    from pipeline.frames import FLAG_LAST, decode
    from pipeline.recording import load
    from pipeline.testing import run_graph
    out = tmp_path / "chain.mcap"
    proc = tx.cli("run", CHAIN, "--duration", 1.0, "--frame", 7, "--record", out)
    assert proc.returncode == 0, proc.stderr
    rec = load(out)
    expected = run_graph(CHAIN, 1000, frame=7)
    for name, data in expected.items():
        assert rec[name].data.tobytes() == data.tobytes(), name
        assert rec[name].frames == 143 and not rec[name].gaps        # ceil(1000 / 7) frames
    from mcap.reader import make_reader
    with open(out, "rb") as f:
        messages = [(c.topic, m) for _, c, m in make_reader(f).iter_messages()
                    if c.topic.endswith("/lp/out")]
    frames = [decode(m.data) for _, m in messages]
    assert [f.seq for f in frames] == list(range(143))               # window index
    assert [f.first for f in frames] == [7 * i for i in range(143)]
    assert frames[-1].flags & FLAG_LAST and not frames[0].flags


def test_nodes_run_through_a_router_as_clients(tx, tmp_path):
    from pipeline.loopback import free_port
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = tx.start_cli("router", "--listen", endpoint)
    reports = {n: tmp_path / f"{n}.json" for n in ("acquire", "filter", "control")}
    nodes = {n: tx.start_cli("node", CHAIN, "--node", n, "--session", "routed", "--mode", "client",
                             "--connect", endpoint, "--duration", 1.0, "--report", reports[n])
             for n in reports}
    for name, proc in nodes.items():
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        body = json.loads(reports[name].read_text())
        assert body["outcome"]["state"] == "complete" and body["status"]["windows"] == 100
    assert router.poll() is None
    router.send_signal(2)
    router.communicate(timeout=30)
    assert router.returncode == 0


def stops_at_78():
    """Node 'watch' stops the session at sample 78 (in window 9: samples 72–79); node 'work' is
    not downstream of it, so it may run on past the stop."""
    k = np.arange(300)
    return {"graph": "stops", "rate": 100, "frame": 8,
            "blocks": {"x": {"type": "from_workspace", "data": k.astype(float)},
                       "lp": {"type": "butter_lowpass", "cutoff": 10.0},
                       "flag": {"type": "from_workspace", "data": (k == 77).astype(float)},
                       "halt": {"type": "stop_simulation"}},
            "wires": ["x -> lp", "flag -> halt"],
            "nodes": {"watch": ["flag", "halt"], "work": ["x", "lp"]}}


def test_a_recording_over_zenoh_ends_at_the_stop_sample_of_another_node(tx, graph_file, tmp_path):
    from pipeline.recording import load
    path = graph_file(stops_at_78())
    out, ref = tmp_path / "zenoh.mcap", tmp_path / "local.mcap"
    proc = tx.cli("run", path, "--duration", 3.0, "--record", out)
    assert proc.returncode == 0, proc.stderr
    assert "stopped by the graph at sample 78" in proc.stdout
    assert tx.cli("run", path, "--duration", 3.0, "--record", ref, "--in-process").returncode == 0
    a, b = load(out), load(ref)
    for name in ("x.out", "lp.out", "flag.out"):
        assert len(a[name].data) == 78 and a[name].data.tobytes() == b[name].data.tobytes(), name


class FrameList:
    """Stands in for the recorder: keeps the frames the collector writes."""

    def __init__(self):
        self.frames = []

    def write_frame(self, signal, payload, first, rate):
        from pipeline.frames import decode
        self.frames.append(decode(payload))

    def param_change(self, change):
        pass

    def frame(self, *position):
        pass


def said_to_itself(member, count: int) -> dict:
    """tag -> message of the first `count` messages a lone member hears (its own, through zenoh)."""
    from pipeline.transport.event_loop import BELL
    heard = {}
    while len(heard) < count:
        message = member.loop.inbox.get(timeout=30)
        if message is not BELL:              # a bell of the member's own waits before
            heard[message[0]] = message
    return heard


@pytest.mark.parametrize("overtaking", ["progress", "finished event"])
def test_a_stopping_nodes_progress_handled_before_its_stop_still_cuts_the_recording(graph_file, overtaking):
    """The collector's subscribers for control, progress and events run on different threads:
    what node 'watch' sends just after its stop at sample 78 (its progress, its "finished") may
    be handled before the stop. Delivered in that order here: window 9 is still cut at 78."""
    from pipeline.frames import encode
    from pipeline.transport import keys
    from pipeline.transport.bundle import encode_bundle, entry_prefix
    from pipeline.transport.collector import Collector
    from pipeline.transport.event_loop import Tag
    from pipeline.transport.participant import Participant
    from pipeline.transport.plan import RunPlan
    from pipeline.validation import load_model
    plan = RunPlan(load_model(graph_file(stops_at_78())), "race", 8, 300)
    recorder = FrameList()
    quiet = {"managed": True, "log": lambda text: None}
    collector = Collector(plan, [("x", "out")], recorder, **quiet)
    watch, work = Participant(plan, "watch", **quiet), Participant(plan, "work", **quiet)
    try:
        for member in (collector, watch, work):
            member.open()          # each on its own (loopback, listening nowhere): it hears only itself
        collector.declare()
        x = collector.inputs[0]

        def frame_of_work(window):
            start, length = plan.windows[window]
            data = np.arange(start, start + length, dtype=x.dtype).reshape(-1, 1)
            frame = encode(window, start, x.rate, data)
            return (Tag.BUNDLE, "work", encode_bundle(window, [(entry_prefix("x.out"), [frame])]),
                    keys.attachment(plan.session, "work"))
        # what 'watch' sends when its kernel stops at sample 78 in window 9 (NodeRunner._loop, .run)
        watch.control.completed = 10
        watch.control.stop_session(78, "stop_simulation", "a stop_simulation block in node 'watch'")
        watch.control.flush_progress()
        watch.control.publish_finished(state="stopped", sample=78)
        sent = said_to_itself(watch, 3)
        work.control.completed = 11
        work.control.publish_finished(state="stopped", sample=88)
        work_finished = said_to_itself(work, 1)[Tag.EVENT]

        for window in range(10):
            collector.handle(frame_of_work(window))      # held back: 'watch' may stop in any of them
        first, then = (Tag.PROGRESS, Tag.EVENT) if overtaking == "progress" else (Tag.EVENT, Tag.PROGRESS)
        collector.handle(sent[first])
        collector.handle(frame_of_work(10))              # 'work' ran on past the stop
        collector.handle(sent[Tag.CONTROL])              # the stop, at last
        collector.handle(sent[then])
        collector.handle(work_finished)
        outcome = collector.collect()
    finally:
        for member in (collector, watch, work):
            member.close()
    assert outcome.state == "stopped" and collector.control.stop_at == 78
    written = np.concatenate([frame.data[:, 0] for frame in recorder.frames])
    assert written.tolist() == list(range(78))

def test_a_parameter_change_over_processes_matches_in_process(tx, tmp_path):
    out, ref = tmp_path / "zenoh.npz", tmp_path / "local.npz"
    args = ["--duration", 1.5, "--change", "0.73:g.gain=-1.5", "--change", "1.1:lp.cutoff=15.0"]
    assert tx.cli("run", CHAIN, *args, "--save", out).returncode == 0
    assert tx.cli("run", CHAIN, *args, "--save", ref, "--in-process").returncode == 0
    a, b = np.load(out), np.load(ref)
    assert tx.same_signals({k: a[k] for k in a.files if "@" not in k},
                           {k: b[k] for k in b.files if "@" not in k}) == ""
    assert np.all(a["g.out"][730:] == -1.5 * a["lp.out"][730:])
