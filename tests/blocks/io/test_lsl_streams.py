"""lsl_in and lsl_out with real LSL outlets and inlets (liblsl, through pylsl), each test in a
network namespace of its own with only `lo` up: liblsl opens servers on 0.0.0.0 whatever its
configuration, so no LSL process of these tests ever runs outside one (tests/netns.py). The
programs run there are tests/blocks/io/lsl_processes.py; the graph runs in its own process too.

Skipped, saying why, where `ip netns` is not available (not root, no iproute2)."""
import json
import selectors

import numpy as np
import pytest
import yaml

from blocks.io.lsl_config import CONFINED
from pipeline.paths import cache_dir
from tests.netns import Namespace, why_unavailable

WHY = why_unavailable()
pytestmark = pytest.mark.skipif(bool(WHY), reason=f"LSL tests need a network namespace: {WHY}")
PROGRAMS = ("python", "-m", "tests.blocks.io.lsl_processes")


@pytest.fixture
def lab():
    """A namespace of the test's own; whatever runs in it is killed at the end."""
    with Namespace("lsl") as ns:
        yield ns


def graph_file(tmp_path, blocks: dict, wires=(), rate=1000.0, frame=20, name="lsl"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"graph": name, "rate": rate, "frame": frame, "blocks": blocks,
                                    "wires": list(wires)}, sort_keys=False), encoding="utf-8")
    return path


def first_line(proc, timeout=60.0) -> str:
    """The first line a program prints (it prints 'ready …' once its stream is up)."""
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stdout, selectors.EVENT_READ)
        if not selector.select(timeout):
            proc.kill()
            raise AssertionError(f"no output within {timeout} s: {proc.communicate()[1]}")
    line = proc.stdout.readline()
    assert line, f"the program ended: {proc.communicate()[1]}"
    return line.strip()


def start_outlet(lab, tmp_path, name, **options):
    """An outlet program in the namespace, up; returns (process, the samples it pushes)."""
    record = tmp_path / f"{name}-pushed.npy"
    args = [f"--name={name}", f"--record={record}"]
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        args += [flag] if value is True else [f"{flag}={value}"]
    proc = lab.start(*PROGRAMS, "outlet", *args)
    line = first_line(proc)
    assert line.startswith("ready"), line
    return proc, np.load(record)


def run_in(lab, tmp_path, graph, samples, speed=None):
    """Run a graph in the namespace; its signals and the I/O blocks' status."""
    out, status = tmp_path / "signals.npz", tmp_path / "status.json"
    extra = [f"--speed={speed}"] if speed else []
    done = lab.run(*PROGRAMS, "run", graph, f"--samples={samples}", f"--out={out}",
                   f"--status={status}", *extra, timeout=240)
    assert done.returncode == 0, done.stderr
    signals = dict(np.load(out))
    return signals, json.loads(status.read_text()), done.stderr


def cli_in(lab, graph, *args):
    """`rehabflow run GRAPH ARGS` in the namespace, as a user runs it."""
    return lab.run("python", "-m", "pipeline.cli", "run", graph, *args, timeout=240)


def index_column(out: np.ndarray, column: int) -> int:
    """The stream index of the block's first sample (the outlet's channel 1 counts samples)."""
    return int(out[0, column])


# ------------------------------------------------------------------------ samples arrive
CASES = {
    "float32-all": dict(fmt="float32", channels=3, select=[], column=0, rate=1000.0, block_rate=None,
                        frame=20),
    "double64-labels": dict(fmt="double64", channels=4, select=["c3", "c1"], column=1, rate=1000.0,
                            block_rate=None, frame=7),
    "int16-index-slow-block": dict(fmt="int16", channels=2, select=[2, 1], column=1, rate=250.0,
                                   block_rate=250.0, frame=13),
}


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_samples_arrive_bit_exact(lab, tmp_path, case):
    c = CASES[case]
    labels = ",".join(f"c{i + 1}" for i in range(c["channels"]))
    _, pushed = start_outlet(lab, tmp_path, "amp", format=c["fmt"], channels=c["channels"],
                             rate=c["rate"], labels=labels, source_id="amp-1", samples=int(c["rate"] * 30))
    block = {"type": "lsl_in", "name": "amp", "stream_type": "EMG", "channels": c["channels"],
             "select": c["select"]}
    if c["block_rate"]:
        block["rate"] = c["block_rate"]
    graph = graph_file(tmp_path, {"emg": block}, frame=c["frame"])
    rows = 600
    ratio = 1000.0 / c["rate"]
    signals, status, _ = run_in(lab, tmp_path, graph, int(rows * ratio))
    out = signals["emg.out"]
    assert out.shape == (rows, len(c["select"]) or c["channels"])
    first = index_column(out, c["column"])
    picks = [(int(s) - 1 if isinstance(s, int) else int(s[1:]) - 1) for s in c["select"]] or \
        list(range(c["channels"]))
    expect = pushed[first:first + rows][:, picks].astype(np.float64)
    assert out.tobytes() == expect.tobytes()          # bit for bit, in float64
    emg = status["blocks"]["emg"]
    assert (emg["missing"], emg["dropped"], emg["losses"]) == (0, 0, 0), emg
    assert emg["received"] >= rows
    assert status["LSLAPICFG"] == str(cache_dir() / "lsl" / "lsl_api-default.cfg")


# ------------------------------------------------------------- errors before the run starts
MISMATCHES = {
    "rate": (dict(rate=500.0, channels=3), dict(channels=3),
             "runs at 500 Hz, the block at 1000 Hz"),
    "channels": (dict(channels=3), dict(channels=4),
                 "has 3 channels, the block declares channels: 4"),
    "label": (dict(channels=2, labels="x,y"), dict(channels=2, select=["z"]),
              "has no channel labelled 'z'"),
}


@pytest.mark.parametrize("case", MISMATCHES, ids=list(MISMATCHES))
def test_a_stream_that_does_not_fit_the_block_stops_the_run_before_it_starts(lab, tmp_path, case):
    stream, params, message = MISMATCHES[case]
    start_outlet(lab, tmp_path, "amp", **stream)
    graph = graph_file(tmp_path, {"emg": {"type": "lsl_in", "name": "amp", **params}})
    done = cli_in(lab, graph, "--duration", "1")
    assert done.returncode == 1, done.stderr
    assert message in done.stderr and "'amp' (type 'EMG'" in done.stderr
    assert "= block: emg" in done.stderr and "Traceback" not in done.stderr
    if case == "label":
        assert "= allowed: 'x', 'y'" in done.stderr


def test_a_stream_never_found_is_a_clear_error_naming_what_was_seen(lab, tmp_path):
    start_outlet(lab, tmp_path, "glove", type="Glove", channels=5, rate=100.0, source_id="g-7")
    graph = graph_file(tmp_path, {"emg": {"type": "lsl_in", "name": "amp", "stream_type": "EMG",
                                          "channels": 8, "resolve_timeout": 1.0}})
    done = cli_in(lab, graph, "--duration", "1")
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    assert "no LSL stream with name 'amp' and type 'EMG' appeared within 1 s" in done.stderr
    assert "streams seen: 'glove' (type 'Glove', 5 ch float32 at 100 Hz, source_id 'g-7'" in done.stderr
    assert "rehabflow's confined configuration (session 'default'" in done.stderr
    assert "streams of this machine only" in done.stderr


def test_a_stream_of_another_lsl_session_is_invisible(lab, tmp_path):
    """SessionID keeps sessions apart: the same stream name in session labA is not seen from labB."""
    start_outlet(lab, tmp_path, "amp", session_id="labA")
    graph = graph_file(tmp_path, {"emg": {"type": "lsl_in", "name": "amp", "channels": 3,
                                          "session_id": "labB", "resolve_timeout": 1.0}})
    done = cli_in(lab, graph, "--duration", "1")
    assert done.returncode == 1
    assert "no LSL stream with name 'amp' appeared within 1 s (streams seen: none)" in done.stderr
    assert "session 'labB'" in done.stderr


# ---------------------------------------------------------- a stream that disappears mid-run
LOSSES = {
    # the outlet stays up but stops pushing: seen by lost_after (a source_id: liblsl would reconnect)
    "silent-hold": dict(outlet=dict(end="stall", source_id="amp-1"), late="hold"),
    # the outlet's process ends: liblsl reports the source gone (no source_id: no recovery)
    "gone-zeros": dict(outlet=dict(end="exit"), late="zeros"),
}


@pytest.mark.parametrize("case", LOSSES, ids=list(LOSSES))
def test_a_stream_that_disappears_is_detected_counted_and_filled(lab, tmp_path, case):
    c = LOSSES[case]
    pushed_count = 1500
    _, pushed = start_outlet(lab, tmp_path, "amp", samples=pushed_count, wait_for_consumer=True,
                             **c["outlet"])
    graph = graph_file(tmp_path, {"emg": {"type": "lsl_in", "name": "amp", "channels": 3,
                                          "late": c["late"], "deadline": 0.5, "lost_after": 0.3,
                                          "on_lost": "continue"}})
    rows = pushed_count + 1000
    signals, status, stderr = run_in(lab, tmp_path, graph, rows)
    out, emg = signals["emg.out"], status["blocks"]["emg"]
    start = int(np.flatnonzero(out.any(axis=1))[0])   # rows before the stream's first: filled
    assert not out[:start].any()
    first = index_column(out[start:], 0)
    real = pushed_count - first                        # rows that came from the stream
    assert out[start:start + real].tobytes() == pushed[first:].astype(np.float64).tobytes()
    filled = out[start + real:]
    held = pushed[-1].astype(np.float64) if c["late"] == "hold" else np.zeros(3)
    assert len(filled) and (filled == held).all()
    assert emg["state"] == "lost" and emg["losses"] == 1, emg
    assert emg["missing"] == rows - real and emg["received"] == pushed_count
    assert "rehabflow: block 'emg' (lsl_in): LSL stream 'amp'" in stderr and " lost at sample " in stderr


def test_a_lost_stream_stops_the_run_when_the_policy_says_so(lab, tmp_path):
    start_outlet(lab, tmp_path, "amp", samples=500, wait_for_consumer=True, end="exit")
    graph = graph_file(tmp_path, {"emg": {"type": "lsl_in", "name": "amp", "channels": 3,
                                          "lost_after": 0.3, "on_lost": "stop"}})
    done = cli_in(lab, graph, "--duration", "30")
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    assert "block 'emg': LSL stream 'amp' (type 'EMG'" in done.stderr and "was lost at sample" in done.stderr
    assert "on_lost: continue" in done.stderr


def test_a_lost_stream_with_a_source_id_is_taken_again_when_it_comes_back(lab, tmp_path):
    """The amplifier's program is restarted: liblsl reconnects the inlet by source_id, and the
    block delivers the new outlet's samples (paced run: a lost stream is not waited for)."""
    first, _ = start_outlet(lab, tmp_path, "amp", samples=1000, wait_for_consumer=True,
                            source_id="amp-1")
    graph = graph_file(tmp_path, {"emg": {"type": "lsl_in", "name": "amp", "channels": 3,
                                          "deadline": 0, "lost_after": 0.3, "on_lost": "continue"}})
    out, status = tmp_path / "signals.npz", tmp_path / "status.json"
    run = lab.start(*PROGRAMS, "run", graph, "--samples=6000", f"--out={out}", f"--status={status}",
                    "--speed=1")
    assert first.wait(timeout=120) == 0
    _, pushed = start_outlet(lab, tmp_path, "amp", source_id="amp-1", seed=5)   # other values
    _, stderr = run.communicate(timeout=240)
    assert run.returncode == 0, stderr
    emg = json.loads(status.read_text())["blocks"]["emg"]
    assert emg["losses"] == 1 and emg["received"] > 1000, emg
    assert " lost at sample " in stderr and "is back" in stderr
    tail = dict(np.load(out))["emg.out"][-100:]     # the last rows: the second outlet's samples
    index = tail[:, 0].astype(int)                  # (each a real one, held or not), in order
    assert np.all(np.diff(index) >= 0)
    assert tail.tobytes() == pushed[index].astype(np.float64).tobytes()


# ------------------------------------------------------- a source whose clock is fast or slow
def test_a_source_that_runs_fast_has_its_surplus_dropped_and_counted(lab, tmp_path):
    start_outlet(lab, tmp_path, "amp", speed=1.25, wait_for_consumer=True)
    graph = graph_file(tmp_path, {"emg": {"type": "lsl_in", "name": "amp", "channels": 3,
                                          "deadline": 0, "max_backlog": 0.05}})
    signals, status, _ = run_in(lab, tmp_path, graph, 2000, speed=1)
    emg = status["blocks"]["emg"]
    assert emg["dropped"] > 0 and emg["backlog"] <= 50, emg
    index = signals["emg.out"][:, 0]
    assert np.all(np.diff(index) >= 0)                 # stream order is kept (dropping skips ahead)


def test_a_source_that_runs_slow_has_its_missing_samples_filled_and_counted(lab, tmp_path):
    start_outlet(lab, tmp_path, "amp", speed=0.8, wait_for_consumer=True)
    graph = graph_file(tmp_path, {"emg": {"type": "lsl_in", "name": "amp", "channels": 3,
                                          "late": "zeros", "deadline": 0}})
    signals, status, _ = run_in(lab, tmp_path, graph, 2000, speed=1)
    emg = status["blocks"]["emg"]
    zero_rows = int((signals["emg.out"] == 0).all(axis=1).sum())
    assert emg["missing"] > 0 and zero_rows == emg["missing"], emg
    assert emg["losses"] == 0


# ---------------------------------------------------------------------------------- lsl_out
def test_lsl_out_is_read_back_by_a_real_inlet(lab, tmp_path):
    rows = 800
    rng = np.random.default_rng(11)
    data = rng.standard_normal((rows, 2))
    graph = graph_file(tmp_path, {
        "intent": {"type": "from_workspace", "data": data.tolist()},
        "level": {"type": "sine_wave", "frequency": 3.0},
        "pub": {"type": "lsl_out", "name": "rf-alpha", "stream_type": "Control", "inputs": 2,
                "labels": ["alpha", "grasp", "level"], "units": ["1", "1", "V"],
                "wait_for_consumer": 60.0},
    }, wires=["intent -> pub.in1", "level -> pub.in2"], rate=500.0)
    received = tmp_path / "received.npz"
    inlet = lab.start(*PROGRAMS, "inlet", "--name=rf-alpha", f"--samples={rows}", f"--out={received}")
    signals, status, _ = run_in(lab, tmp_path, graph, rows)
    assert inlet.wait(timeout=120) == 0, inlet.communicate()[1]
    got = np.load(received)
    sent = np.c_[signals["intent.out"], signals["level.out"]]
    assert got["samples"].dtype == np.float64
    assert got["samples"].tobytes() == sent.tobytes()
    meta = json.loads(str(got["meta"]))
    assert meta == {"name": "rf-alpha", "type": "Control", "source_id": "rehabflow:pub:rf-alpha",
                    "rate": 500.0, "channels": 3, "format": 2, "labels": ["alpha", "grasp", "level"],
                    "units": ["1", "1", "V"], "manufacturer": "rehabflow", "block": "pub"}
    stamps = got["timestamps"]                     # the sample clock: exactly 1/rate apart
    assert np.allclose(np.diff(stamps), 1 / 500.0, rtol=0, atol=1e-9)
    assert status["blocks"]["pub"]["sent"] == rows


# ----------------------------------------------------------------------------- confinement
def test_the_confined_configuration_is_what_liblsl_runs_with(lab, tmp_path):
    """What rehabflow writes, and what an outlet then opens (ss in the namespace): discovery
    answers only on 127.0.0.1 and nothing on IPv6; the TCP data server and one UDP socket
    still listen on 0.0.0.0 (liblsl 1.18: why LSL tests run in a namespace)."""
    proc, _ = start_outlet(lab, tmp_path, "amp")
    written = (cache_dir() / "lsl" / "lsl_api-default.cfg").read_text(encoding="utf-8")
    assert written == CONFINED.format(session="default")
    sockets = lab.run("ss", "-H", "-lnut", timeout=30).stdout.split("\n")
    listening = [line.split() for line in sockets if line.strip()]
    local = [(kind, address) for kind, _, _, _, address, *_ in listening]
    print("\n".join(f"{kind} {address}" for kind, address in local))
    assert ("udp", "127.0.0.1:16571") in local                 # the discovery (multicast) port
    assert not [a for _, a in local if a.endswith(":16571") and not a.startswith("127.0.0.1")]
    assert not [a for _, a in local if a.startswith("[")]     # IPv6 disabled
    assert any(kind == "tcp" and address.startswith("0.0.0.0:") for kind, address in local)


def test_a_users_own_lsl_configuration_is_used_as_it_is(lab, tmp_path):
    mine = tmp_path / "my_lsl_api.cfg"
    mine.write_text("[multicast]\nResolveScope = machine\n[ports]\nIPv6 = disable\n"
                    "[lab]\nSessionID = mine\n", encoding="utf-8")
    record = tmp_path / "pushed.npy"
    proc = lab.start("env", f"LSLAPICFG={mine}", *PROGRAMS, "outlet", "--name=amp", f"--record={record}")
    assert first_line(proc) == "ready mine"
