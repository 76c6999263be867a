"""The zygote (pipeline/transport/zygote.py): commands forked from a warm interpreter run as
`python -m pipeline.cli` runs them — their exit status as subprocess reports it, a killed one
as its negative signal number, titled with their own command line — and its children die with it.
"""
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from pipeline.transport.zygote import Zygote, available

from .conftest import wait_for

ROOT = Path(__file__).resolve().parents[2]
GRAPH = ROOT / "graphs" / "emg_intent.yaml"

pytestmark = pytest.mark.skipif(not available(), reason="needs fork and pidfds (Linux)")


def command_line(pid: int) -> str:
    return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()


def catches_sigterm(pid: int) -> bool:
    """Whether the process has its own SIGTERM handler (`rehabflow run` sets one when it runs)."""
    status = Path(f"/proc/{pid}/status").read_text()
    caught = int(next(line for line in status.splitlines() if line.startswith("SigCgt:")).split()[1], 16)
    return bool(caught & (1 << (signal.SIGTERM - 1)))


def long_run(graph: Path) -> list[str]:
    """A command that runs until stopped: a live in-process run of an hour."""
    return ["run", str(graph), "--in-process", "--speed", "1", "--duration", "3600", "-q"]


def test_commands_run_as_the_command_line_runs_them_and_their_exits_are_reported(tmp_path):
    zygote = Zygote()
    try:
        valid = zygote.start(["validate", str(GRAPH)])
        missing = zygote.start(["validate", str(tmp_path / "no-such-graph.yaml")])
        running = zygote.start(long_run(GRAPH))
        assert wait_for(lambda: valid.poll() is not None and missing.poll() is not None, 120)
        assert valid.returncode == 0
        assert missing.returncode == 1                       # a user error, as from the shell
        assert wait_for(lambda: running.pid is not None, 60)
        title = f"-m pipeline.cli run {GRAPH} --in-process"          # what ps and pgrep -f show,
        assert wait_for(lambda: title in command_line(running.pid), 30)   # once the child has set it
        assert running.poll() is None
        running.kill()
        assert wait_for(lambda: running.poll() is not None, 30)
        assert running.returncode == -signal.SIGKILL
    finally:
        zygote.close()
    assert zygote.process.returncode == 0


def test_a_sigint_to_the_process_group_reaches_the_commands_not_the_zygote():
    zygote = Zygote()
    try:
        running = zygote.start(long_run(GRAPH))
        assert wait_for(lambda: running.pid is not None and catches_sigterm(running.pid), 120)   # it runs
        os.kill(zygote.process.pid, signal.SIGINT)           # what a terminal's Ctrl-C sends it
        running.send_signal(signal.SIGINT)                   # ... and the command
        assert wait_for(lambda: running.poll() is not None, 60)
        # interrupted: 130, as the command says it; once, in CI, it printed "aborted" (its 130
        # path) and then died of the signal itself (−2): either is a stop by SIGINT
        assert running.returncode in (130, -signal.SIGINT)
        assert zygote.process.poll() is None                  # the zygote ignored it
    finally:
        zygote.close()


def test_the_commands_die_with_the_process_that_started_the_zygote(tmp_path):
    pids = tmp_path / "pids"
    owner = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import time
        from pipeline.transport.zygote import Zygote
        zygote = Zygote()
        node = zygote.start({long_run(GRAPH)!r})
        while node.pid is None:
            time.sleep(0.01)
        open({str(pids)!r}, "w").write(f"{{zygote.process.pid}} {{node.pid}}")
        time.sleep(3600)
    """)], cwd=ROOT)
    try:
        assert wait_for(lambda: pids.exists() and pids.read_text(), 120)
        zygote_pid, node_pid = map(int, pids.read_text().split())
        owner.kill()                                          # SIGKILL: it cannot clean up
        owner.wait(30)
        assert wait_for(lambda: not alive(zygote_pid) and not alive(node_pid), 30)
    finally:
        owner.kill()


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:                  # a zombie is as good as gone
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_split_run_starts_its_zygote_before_validating_and_a_refused_graph_leaves_none_behind(tmp_path, monkeypatch):
    """A run starts the zygote as soon as the graph file says it has several nodes
    (transport.zygote.EarlyZygote, from pipeline.runner or, before it imports the engine, from
    the command line); a graph that validation then refuses must not leave it running."""
    import pipeline.runner as runner
    import pipeline.transport.zygote as zygote_module
    from pipeline.errors import UserError
    started = []

    class Recorded(Zygote):
        def __init__(self):
            super().__init__()
            started.append(self)
    monkeypatch.setattr(zygote_module, "Zygote", Recorded)
    chain3 = (ROOT / "tests" / "transport" / "graphs" / "chain3.yaml").read_text()
    refused = tmp_path / "refused.yaml"
    refused.write_text(chain3.replace("{type: gain, gain: 2.5}", "{type: gain, gain: 2.5, gian: 1}"))
    with pytest.raises(UserError, match="gian"):
        runner.run(str(refused), duration=0.1)
    assert len(started) == 1                          # it was started, before validation refused
    assert started[0].process.poll() is not None      # and it is gone
    one_node = tmp_path / "one_node.yaml"
    one_node.write_text(chain3.split("nodes:")[0])
    runner.run(str(one_node), duration=0.1)
    assert len(started) == 1                          # an in-process run starts none
    # read ahead by the command line: a file that cannot be read starts none (the run says why)
    early = zygote_module.EarlyZygote("auto", live=False)
    early.read(str(tmp_path / "missing.yaml"))
    early.read(str(one_node))
    assert early.zygote is None
    split = tmp_path / "chain3.yaml"
    split.write_text(chain3)
    early.read(str(split))
    assert len(started) == 2
    report = runner.run(str(split), duration=0.1, zygote=early)      # the run forks its nodes from it
    assert report.nodes == 3 and len(started) == 2
    assert early.zygote.process.poll() is not None                     # and closes it
