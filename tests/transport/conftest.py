"""Helpers for the transport tests: graph files, CLI runs, runs over zenoh in threads.

Every zenoh session these tests open is built by pipeline.transport.config.zenoh_config
(loopback only, no scouting). Timeouts are generous: the machine is small and shared.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
GRAPHS = Path(__file__).resolve().parent / "graphs"


def plain(value):
    """A graph dict with numpy arrays turned into lists (for YAML)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


@pytest.fixture
def graph_file(tmp_path):
    def write(graph: dict, name: str = "graph.yaml") -> Path:
        path = tmp_path / name
        path.write_text(yaml.safe_dump(plain(graph), sort_keys=False), encoding="utf-8")
        return path
    return write


def cli(*args, timeout=300, env=None, **kw):
    """`rehabflow ARGS` in a subprocess (as a user runs it)."""
    return subprocess.run([sys.executable, "-m", "pipeline.cli", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})}, **kw)


def start_cli(*args, **kw):
    """`rehabflow ARGS` started in its own process group (so a test can Ctrl-C all of it)."""
    return subprocess.Popen([sys.executable, "-m", "pipeline.cli", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kw)


def processes_with(text: str) -> list[int]:
    """Pids of the processes whose command line contains `text` (not this test's own)."""
    out = subprocess.run(["pgrep", "-f", text], capture_output=True, text=True).stdout
    return [int(p) for p in out.split() if int(p) != os.getpid()]


def wait_for(predicate, timeout: float, step: float = 0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(step)
    return predicate()


def run_threads(graph, samples, *, frame=None, taps=None, changes=(), speed=None, live=None,
                set_args=None):
    """Run a graph over zenoh, every node in a thread with its own zenoh session; the Result."""
    from pipeline.validation import load_model
    from pipeline.transport.launcher import run_over_zenoh
    model = load_model(graph, frame=frame, set_args=set_args)
    wanted = model.signals() if taps is None else taps
    result, _ = run_over_zenoh(model, graph=None, samples=samples, taps=wanted, threads=True,
                               frame_option=frame, changes=list(changes), speed=speed, live=live)
    return result


def same_signals(a: dict, b: dict) -> str:
    """'' when both dicts of arrays are bit-identical, else the first difference."""
    if set(a) != set(b):
        return f"signals differ: {sorted(set(a) ^ set(b))}"
    for name in a:
        if a[name].shape != b[name].shape:
            return f"{name}: shape {a[name].shape} vs {b[name].shape}"
        if a[name].tobytes() != b[name].tobytes():
            first = np.flatnonzero((a[name] != b[name]).reshape(len(a[name]), -1).any(axis=1))
            return f"{name}: first differs at sample {first[:1]}"
    return ""


def _helpers():
    """The helpers above as one namespace, and the list of what its start_cli started."""
    from types import SimpleNamespace
    started = []

    def start(*args, **kw):
        proc = start_cli(*args, **kw)
        started.append(proc)
        return proc
    return SimpleNamespace(cli=cli, start_cli=start, processes_with=processes_with,
                           wait_for=wait_for, run_threads=run_threads, same_signals=same_signals,
                           root=ROOT, graphs=GRAPHS), started


def _kill(started) -> None:
    """Each process started (its whole process group) killed, if it still runs."""
    for proc in started:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.communicate(timeout=30)


@pytest.fixture
def tx():
    """The helpers above, for test modules (conftest is not importable under importlib mode).
    Whatever a test started with tx.start_cli is killed (its whole process group) at the end."""
    helpers, started = _helpers()
    yield helpers
    _kill(started)


@pytest.fixture(scope="module")
def tx_module():
    """The same helpers for a module's own fixtures (a session several tests share): what they
    started is killed once the module's tests are done."""
    helpers, started = _helpers()
    yield helpers
    _kill(started)
