"""Bad input on the wire or on the command line gets a clear message and never crashes a node:
malformed and foreign messages are counted and logged, a graph hash mismatch and a taken node
name are refused, unreachable endpoints and ports in use are explained."""
import json
import socket
import time

import numpy as np
import pytest

from pipeline.frames import encode, signal_key
from pipeline.loopback import free_port
from pipeline.transport.config import zenoh_config

GRAPH = """\
graph: pair
rate: 100
frame: 10
blocks:
  src: {type: sine_wave, frequency: 2.0}
  g:   {type: gain, gain: GAIN}
wires:
  - src -> g
nodes:
  acq: [src]
  work: [g]
"""


@pytest.fixture
def pair(tmp_path):
    def write(gain=2.0, name="pair.yaml"):
        path = tmp_path / name
        path.write_text(GRAPH.replace("GAIN", repr(gain)), encoding="utf-8")
        return path
    return write


def wait_member(session_id, kind_name, endpoint, timeout=120.0):
    """Block until the member's liveliness token is visible through `endpoint`."""
    import zenoh
    from pipeline.transport.observe import alive_tokens
    z = zenoh.open(zenoh_config(connect=[endpoint], connect_timeout=60))
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if kind_name in alive_tokens(z, session_id, timeout=0.5):
                return
            time.sleep(0.2)
    finally:
        z.close()
    raise AssertionError(f"{kind_name} did not join {session_id}")


def test_malformed_and_foreign_messages_are_counted_and_logged_and_the_run_goes_on(tx, pair, tmp_path):
    import zenoh
    path = pair()
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    report = tmp_path / "work.json"
    work = tx.start_cli("node", path, "--node", "work", "--session", "bad1", "--listen", endpoint,
                        "--duration", 2.0, "--report", report)
    wait_member("bad1", ("node", "work"), endpoint)
    key = signal_key("bad1", "src", "out")
    good_shape = np.zeros((10, 1))
    z = zenoh.open(zenoh_config(connect=[endpoint]))
    try:
        time.sleep(0.5)
        z.put(key, b"not a frame at all", attachment=b"rf1 bad1 acq")             # no header
        z.put(key, encode(0, 0, 100.0, good_shape), attachment=b"rf1 other acq")   # another session
        z.put(key, encode(0, 0, 100.0, good_shape), attachment=b"rf1 bad1 intruder")  # wrong producer
        z.put(key, encode(0, 0, 100.0, good_shape))                              # no attachment
        z.put(key, encode(0, 0, 100.0, np.zeros((10, 3))), attachment=b"rf1 bad1 acq")  # wrong width
        z.put(key, encode(7, 1234, 100.0, good_shape), attachment=b"rf1 bad1 acq")  # not its window
        z.put(key, encode(0, 0, 100.0, good_shape)[:-5], attachment=b"rf1 bad1 acq")  # truncated
        time.sleep(1.0)
    finally:
        z.close()
    acq = tx.cli("node", path, "--node", "acq", "--session", "bad1", "--connect", endpoint,
                 "--duration", 2.0)
    assert acq.returncode == 0, acq.stderr
    out, err = work.communicate(timeout=120)
    assert work.returncode == 0, err
    body = json.loads(report.read_text())
    assert body["outcome"]["state"] == "complete"
    assert body["status"]["rejected"] == 7
    assert body["status"]["windows"] == 20 and body["status"]["frames_in"] == 20
    for reason in ("too short for a frame header", "session 'other'", "node 'intruder'",
                   "no sender attachment", "width 3", "window 7 with samples 1234"):
        assert reason in err, (reason, err)
    assert "Traceback" not in err


def test_a_node_with_another_graph_hash_is_refused_naming_both(tx, pair, tmp_path):
    first, second = pair(2.0, "v1.yaml"), pair(3.0, "v2.yaml")
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    acq = tx.start_cli("node", first, "--node", "acq", "--session", "bad2", "--listen", endpoint,
                       "--duration", 2.0)
    wait_member("bad2", ("node", "acq"), endpoint)
    work = tx.cli("node", second, "--node", "work", "--session", "bad2", "--connect", endpoint,
                  "--duration", 2.0, timeout=120)
    assert work.returncode == 1
    err = work.stderr
    assert "node 'work' refused" in err and "node 'acq' runs graph hash" in err, err
    from pipeline.validation import load_model
    from pipeline.transport.plan import RunPlan
    h1 = RunPlan(load_model(first), "bad2", 10, 200).hash
    h2 = RunPlan(load_model(second), "bad2", 10, 200).hash
    assert h1 in err and h2 in err and h1 != h2
    # the newcomer refused itself before joining: the first node is still there, waiting for a
    # node with its own hash
    assert acq.poll() is None
    ok = tx.cli("node", first, "--node", "work", "--session", "bad2", "--connect", endpoint,
                "--duration", 2.0, timeout=120)
    assert ok.returncode == 0, ok.stderr
    out, acq_err = acq.communicate(timeout=60)
    assert acq.returncode == 0, acq_err


def test_a_node_name_already_taken_is_refused(tx, pair):
    path = pair()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    tx.start_cli("node", path, "--node", "acq", "--session", "bad3", "--listen", endpoint, "--duration", 2.0)
    wait_member("bad3", ("node", "acq"), endpoint)
    twin = tx.cli("node", path, "--node", "acq", "--session", "bad3", "--connect", endpoint,
                  "--duration", 2.0, timeout=120)
    assert twin.returncode == 1
    assert "node 'acq' already runs in session 'bad3'" in twin.stderr, twin.stderr


def test_an_unreachable_endpoint_is_a_clear_error_after_the_retries(tx, pair):
    port = free_port()
    start = time.monotonic()
    proc = tx.cli("node", pair(), "--node", "work", "--connect", f"tcp/127.0.0.1:{port}",
                  "--connect-timeout", 1, "--duration", 1.0, timeout=120)
    assert proc.returncode == 1
    assert f"cannot reach tcp/127.0.0.1:{port}" in proc.stderr, proc.stderr
    assert "--connect-timeout" in proc.stderr and "Traceback" not in proc.stderr
    assert time.monotonic() - start < 60


def test_a_port_in_use_is_a_clear_error(tx, pair):
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    port = holder.getsockname()[1]
    try:
        proc = tx.cli("node", pair(), "--node", "acq", "--listen", f"tcp/127.0.0.1:{port}",
                      "--duration", 1.0, timeout=120)
    finally:
        holder.close()
    assert proc.returncode == 1
    assert f"cannot listen on tcp/127.0.0.1:{port}: the port is already in use" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("args, message", [
    (["--connect", "127.0.0.1:7447"], "not an endpoint"),
    (["--connect", "tcp/127.0.0.1:99999"], "port 99999 is out of range"),
    (["--listen", "tls/127.0.0.1:7447"], "tls/ endpoints need --tls-root-ca"),
    (["--node", "nope"], "has no node 'nope'"),
    (["--session", "a/b"], "not a session id"),
])
def test_bad_node_options_are_explained(tx, pair, args, message):
    argv = ["node", pair(), "--duration", 1.0] + (args if "--node" in args else ["--node", "acq"] + args)
    proc = tx.cli(*argv, timeout=120)
    assert proc.returncode != 0
    assert message in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
