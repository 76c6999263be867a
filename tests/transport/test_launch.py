"""`rehabflow run` over zenoh: one process per node, clean shutdown, no orphans, failures named,
sessions that never mix, sockets only on loopback."""
import json
import os
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

CHAIN = """\
graph: chain3
rate: 1000
frame: 10
duration: 2.0
blocks:
  src:   {type: sine_wave, amplitude: 1.0, frequency: ${hz}}
  noise: {type: white_noise, seed: 3}
  mix:   {type: sum, signs: "++"}
  lp:    {type: butter_lowpass, cutoff: 40.0, order: 3}
  g:     {type: gain, gain: 2.5}
  out:   {type: butter_lowpass, cutoff: 10.0, order: 2}
wires:
  - src -> mix.in1
  - noise -> mix.in2
  - mix -> lp -> g -> out
nodes:
  acquire: [src, noise, mix]
  filter:  [lp]
  control: [g, out]
"""


@pytest.fixture
def chain(tmp_path):
    """A copy of the 3-node chain at a path unique to this test (to find its processes)."""
    path = tmp_path / f"chain-{os.getpid()}-{time.monotonic_ns()}.yaml"
    path.write_text(CHAIN, encoding="utf-8")
    return path


def session_of(graph_path, timeout=120.0):
    """(session id, session file body) of the running session of this graph file."""
    from pipeline.transport import sessions
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for info in sessions.running():
            if info.graph == str(graph_path):
                return info
        time.sleep(0.1)
    raise AssertionError(f"no session of {graph_path} started")


def running_nodes(tx, info, count, timeout=180.0):
    """Status of the session once `count` nodes run (their pids among it)."""
    def ask():
        proc = tx.cli("status", "--session", info.session, "--json", timeout=60)
        if proc.returncode != 0:
            return None
        body = json.loads(proc.stdout)
        nodes = {k.split(":", 1)[1]: v for k, v in body["members"].items() if k.startswith("node:")}
        if len(nodes) == count and all(v["state"] == "running" for v in nodes.values()):
            return nodes
        return None
    nodes = tx.wait_for(ask, timeout, step=0.5)
    assert nodes, f"the nodes of {info.session} did not all start"
    return nodes


def test_ctrl_c_stops_every_node_and_leaves_no_process(tx, chain):
    proc = tx.start_cli("run", chain, "--set", "hz=5", "--duration", 3600, "--speed", 1)
    info = session_of(chain)
    nodes = running_nodes(tx, info, 3)
    assert len(tx.processes_with(str(chain))) == 4           # the launcher and three nodes
    os.killpg(proc.pid, signal.SIGINT)                       # what a terminal's Ctrl-C does
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert tx.wait_for(lambda: not tx.processes_with(str(chain)), 20), tx.processes_with(str(chain))
    assert all(not _alive(n["pid"]) for n in nodes.values())
    from pipeline.transport import sessions
    assert info.session not in [s.session for s in sessions.running()]   # session file removed


def test_sigterm_to_the_launcher_alone_stops_the_session(tx, chain):
    proc = tx.start_cli("run", chain, "--set", "hz=5", "--duration", 3600, "--speed", 1)
    info = session_of(chain)
    running_nodes(tx, info, 3)
    proc.send_signal(signal.SIGTERM)                          # only the launcher gets it
    proc.communicate(timeout=60)
    assert tx.wait_for(lambda: not tx.processes_with(str(chain)), 20), tx.processes_with(str(chain))


def test_a_killed_launcher_leaves_no_orphans(tx, chain):
    proc = tx.start_cli("run", chain, "--set", "hz=5", "--duration", 3600, "--speed", 1)
    info = session_of(chain)
    nodes = running_nodes(tx, info, 3)
    proc.kill()                                               # SIGKILL: it cannot clean up
    proc.communicate(timeout=30)
    # the kernel ends the nodes (PR_SET_PDEATHSIG)
    assert tx.wait_for(lambda: not any(_alive(n["pid"]) for n in nodes.values()), 20)
    assert tx.wait_for(lambda: not tx.processes_with(str(chain)), 10)


def test_a_killed_node_stops_the_session_and_is_named(tx, chain):
    proc = tx.start_cli("run", chain, "--set", "hz=5", "--duration", 3600, "--speed", 1)
    info = session_of(chain)
    nodes = running_nodes(tx, info, 3)
    os.kill(nodes["filter"]["pid"], signal.SIGKILL)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "node 'filter'" in err and ("died (SIGKILL)" in err or "was lost" in err), err
    assert tx.wait_for(lambda: not tx.processes_with(str(chain)), 20), tx.processes_with(str(chain))


def test_a_failing_node_stops_the_session_with_its_error(tx, tmp_path):
    small = tmp_path / "small.yaml"
    small.write_text("graph: small\nrate: 100\nframe: 10\nblocks:\n  x: {type: sine_wave, frequency: 2.0}\n"
                     "  g: {type: gain}\nwires:\n  - x -> g\n", encoding="utf-8")
    rec = tmp_path / "short.mcap"
    made = tx.cli("run", small, "--duration", 0.5, "--record", rec, "-q", "--in-process")
    assert made.returncode == 0, made.stderr
    failing = tmp_path / "failing.yaml"
    failing.write_text(f"""graph: failing
rate: 100
frame: 10
blocks:
  src: {{type: recorded_signal, recording: {rec}, signals: {{out: x.out}}}}
  g: {{type: gain, gain: 2.0}}
  lp: {{type: butter_lowpass, cutoff: 10.0}}
wires:
  - src.out -> g -> lp
nodes:
  acq: [src]
  work: [g, lp]
""", encoding="utf-8")
    proc = tx.cli("run", failing, "--duration", 2.0)
    assert proc.returncode == 1
    assert "error: block 'src' in node 'acq' failed" in proc.stderr
    assert "the recording ends at sample 50" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert tx.wait_for(lambda: not tx.processes_with(str(failing)), 20)


def test_the_nodes_of_a_session_refused_before_it_ran_leave_without_waiting_out_their_linger(scratch, tmp_path):
    """A device refusing the live run as its node starts: the launcher collected nothing, so
    collect() never said it finished; it says so once every node has ended, and no node waits
    its linger's limit for it (2 s a failed node, 10 s the others)."""
    from pipeline.transport.control import Stop
    from pipeline.transport.launcher import Launcher
    from pipeline.validation import load_model
    model = load_model({"graph": "refused", "rate": 1000, "frame": 10,
                        "blocks": {"wave": {"type": "sine_wave", "frequency": 2.0},
                                   "valve": {"type": "scratch_actuator", "journal": str(tmp_path / "j"),
                                             "refuse_live": True}},
                        "wires": ["wave -> valve"], "nodes": {"source": ["wave"], "device": ["valve"]}})
    launcher = Launcher(model, graph=None, samples=1000, taps=model.signals(), threads=True, speed=1.0)
    try:
        with pytest.raises(Stop):
            launcher.prepare()
    finally:                       # its node threads end with the close, whatever prepare() did
        launcher.close()
    assert launcher.outcomes["device"].state == "failed", launcher.outcomes
    assert "cannot run live" in launcher.outcomes["device"].message
    for name, runner in launcher.runners.items():
        notes = [text for _, text in runner.journal.events]
        assert not [text for text in notes if "without the end of" in text], (name, notes)


def test_two_sessions_on_one_machine_never_mix(tx, chain, tmp_path):
    from pipeline.testing import run_graph
    from pipeline.transport import sessions
    runs = {}
    seconds = 40.0     # a simulation long enough for the two to run at the same time
    for hz in (3, 11):
        out = tmp_path / f"hz{hz}.npz"
        runs[hz] = (out, tx.start_cli("run", chain, "--set", f"hz={hz}", "--duration", seconds,
                                      "--save", out))
    both = tx.wait_for(lambda: len([s for s in sessions.running() if s.graph == str(chain)]) == 2, 120, 0.02)
    assert both, "the two sessions did not run at the same time"
    for hz, (out, proc) in runs.items():
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, stderr
        assert "gaps 0, late frames 0, rejected messages 0" in stdout, stdout
        expected = run_graph(chain, int(seconds * 1000), set_args=[f"hz={hz}"])
        saved = np.load(out)
        assert tx.same_signals({k: saved[k] for k in saved.files if "@" not in k}, expected) == ""


@pytest.mark.skipif(shutil.which("ss") is None, reason="needs ss (iproute2) to list sockets")
def test_a_session_listens_only_on_loopback_and_never_scouts(tx, chain):
    proc = tx.start_cli("run", chain, "--set", "hz=5", "--duration", 3600, "--speed", 1)
    try:
        info = session_of(chain)
        running_nodes(tx, info, 3)
        pids = tx.processes_with(str(chain))
        table = subprocess.run(["ss", "-Htulpn"], capture_output=True, text=True).stdout
        mine = [line for line in table.splitlines() if any(f"pid={p}," in line for p in pids)]
        assert len(mine) >= 4, table                            # a listener per process
        for line in mine:
            local = line.split()[4]
            assert local.startswith(("127.", "[::1]", "[::ffff:127.")), line
            assert ":7446" not in line and "224.0.0.224" not in line, line
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.communicate(timeout=60)
    assert tx.wait_for(lambda: not tx.processes_with(str(chain)), 20)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:       # a zombie is as good as gone
            return f.read().split()[2] != "Z"
    except OSError:
        return False
    return True
