"""Node processes forked from a warm interpreter (the zygote), not started from scratch.

A node started as a fresh `python -m pipeline.cli node …` spent about 0.8 s of CPU before its
first frame even with every kernel cached: importing numpy, numba and zenoh, and numba's
registries (whose BLAS check imports scipy.linalg). A session's nodes and its launcher shared the
machine's CPUs, so a warm 3-node start took about 2 s. The zygote pays that once per session:

- the launcher starts it first (`python -m pipeline.transport.zygote PARENT FD`: a fresh
  interpreter, never a fork of a process that may hold a zenoh session or threads, which hangs);
- it imports what a node needs and readies numba's compiler, opening nothing and starting no
  thread (forking a process with threads is unsafe);
- per request from the launcher (its argv, a JSON line on the control socket FD) it forks a
  child that runs `rehabflow node …` as the command line would, titled with that command line
  (`ps`, `top` and `pgrep -f` show each node as before), and reports its pid;
- it reports each child's exit status as `subprocess` gives it (a negative signal number).

Lifetimes are those of nodes the launcher started itself: the zygote dies with the launcher and
the nodes with the zygote (PR_SET_PDEATHSIG, `die_with_parent`), so a launcher killed by SIGKILL
still takes every node with it. The zygote ignores SIGINT and SIGTERM: a Ctrl-C reaches the
terminal's whole process group, and the nodes stop gracefully on it (a stimulator stops its
stimulation); the zygote dying on it would kill them instead. It leaves when the launcher
closes the control socket. The launcher signals a node through a pidfd, never a reused pid.
"""
from __future__ import annotations

import importlib
import json
import os
import runpy
import select
import signal
import socket
import subprocess
import sys
import threading
import traceback

import setproctitle

from ..errors import UserError
from ..graph import load_graph
from ..signals import die_with_parent

#: the signals the zygote ignores; each node gets them back as the zygote's own interpreter had
#: them at its start (Python keeps SIGINT ignored if it started ignored, else raises KeyboardInterrupt)
HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: the command line a node runs (`python -m pipeline.cli node …`): named, not imported (it is the
#: layer above the transport)
NODE_COMMAND = "pipeline.cli"
#: what the node command imports (itself, the engine, numba, zenoh, numpy): imported once, in the zygote
WARM_MODULES = (NODE_COMMAND, "pipeline.transport.standalone")
CLOSE_WAIT = 5.0     # s the launcher waits for the zygote to leave before killing it


def available() -> bool:
    """Whether nodes can be forked here (Linux: fork and pidfds)."""
    return hasattr(os, "fork") and hasattr(os, "pidfd_open") and hasattr(signal, "pidfd_send_signal")


# ------------------------------------------------------------------ the launcher's side
class ForkedNode:
    """A node process the zygote forked: what the launcher uses of a `subprocess.Popen`."""

    def __init__(self):
        self.pid: int | None = None
        self.returncode: int | None = None
        self._pidfd: int | None = None

    def poll(self) -> int | None:
        return self.returncode

    def send_signal(self, signum: int) -> None:
        pidfd = self._pidfd
        if self.returncode is None and pidfd is not None:
            try:
                signal.pidfd_send_signal(pidfd, signum)
            except OSError:          # gone already (ProcessLookupError)
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def _started(self, pid: int) -> None:
        try:
            self._pidfd = os.pidfd_open(pid)
        except OSError:          # already gone (and reaped): its exit report follows
            self._pidfd = None
        self.pid = pid

    def _exited(self, code: int) -> None:
        self.returncode = code
        if self._pidfd is not None:
            os.close(self._pidfd)
            self._pidfd = None


class Zygote:
    """The launcher's end: starts the zygote, asks it for nodes, follows their exits."""

    def __init__(self):
        ours, theirs = socket.socketpair()
        self.process = subprocess.Popen(
            [sys.executable, "-m", "pipeline.transport.zygote", str(os.getpid()), str(theirs.fileno())],
            stdin=subprocess.DEVNULL, pass_fds=(theirs.fileno(),))
        theirs.close()
        self._socket = ours
        self._lock = threading.Lock()
        self._asked: list[ForkedNode] = []         # asked for, pid not yet reported (in order)
        self._running: dict[int, ForkedNode] = {}
        self._reader = threading.Thread(target=self._read, name="rehabflow-zygote", daemon=True)
        self._reader.start()

    def start(self, argv: list[str]) -> ForkedNode:
        """A node running `python -m pipeline.cli` with these arguments (it starts as soon as
        the zygote is ready: it answers in the order asked)."""
        node = ForkedNode()
        with self._lock:
            self._asked.append(node)
            self._socket.sendall(json.dumps({"argv": argv}).encode() + b"\n")
        return node

    def close(self) -> None:
        """The zygote leaves (a node still running would die with it: close after the nodes)."""
        try:
            self._socket.shutdown(socket.SHUT_WR)
        except OSError:
            pass
        try:
            self.process.wait(CLOSE_WAIT)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self._reader.join(CLOSE_WAIT)
        self._socket.close()

    def _read(self) -> None:
        with self._socket.makefile("rb") as reports:
            for line in reports:
                report = json.loads(line)
                with self._lock:
                    if "started" in report:
                        node = self._asked.pop(0)
                        node._started(report["started"])
                        self._running[node.pid] = node
                    else:
                        self._running.pop(report["exited"])._exited(report["code"])
        with self._lock:        # the zygote is gone: its nodes died with it, the others never started
            for node in self._running.values():
                node._exited(-signal.SIGKILL)
            for node in self._asked:
                node._exited(1)
            self._running.clear()
            self._asked.clear()


class EarlyZygote:
    """The zygote takes ~0.8 s to warm up: a run whose graph file has several nodes (or that is
    live, or asked for processes) starts it as soon as the file is read (`graph_read`), even
    before the engine is imported (`read`, from the command line), and it warms up meanwhile.
    The launcher then forks the nodes from it."""

    def __init__(self, placement: str, live: bool):
        self.placement, self.live = placement, live
        self.zygote: Zygote | None = None
        self.flat = None        # the graph `read` read, which the run then validates

    def read(self, graph, set_args=(), profile=None) -> None:
        """Read the graph file ahead of the run; a file the run will refuse starts nothing (the
        run reads it again, and says why)."""
        try:
            self.flat = load_graph(graph, set_args=list(set_args), profile=profile)
        except (UserError, OSError, ValueError):
            return
        self.graph_read(self.flat)

    def graph_read(self, flat) -> None:
        over_zenoh = self.placement == "processes" or (
            self.placement == "auto" and (self.live or len(flat.nodes or {}) > 1))
        if over_zenoh and self.zygote is None and available():
            self.zygote = Zygote()

    def close(self) -> None:
        """Close it, whether the launcher used it (it closes it too) or the run never started."""
        if self.zygote is not None:
            self.zygote.close()


# ------------------------------------------------------------------ the zygote itself
def _warm() -> None:
    """Import what a node imports, the block library included (each node validating its graph
    imported all of it: 0.2 s of CPU a node), and have numba ready its compiler and registries:
    what every node forked from here then has (these imports are this function's purpose)."""
    for module in WARM_MODULES:
        importlib.import_module(module)
    from ..registry import load_library       # here: the launcher's side imports no engine
    load_library()
    import numba

    @numba.njit(cache=False)
    def ready(x):
        return x + 1
    ready(1)


def serve(parent: int, control: socket.socket) -> None:
    """Fork a node per request until the launcher closes the control socket."""
    dispositions = {signum: signal.getsignal(signum) for signum in HANDLED_SIGNALS}
    for signum in HANDLED_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    die_with_parent(parent)
    _warm()
    children: dict[int, int] = {}       # pidfd -> pid
    pending = b""
    while True:
        readable, _, _ = select.select([control, *children], [], [])
        for ready in readable:
            if ready is control:
                data = control.recv(65536)
                if not data:
                    return                       # the launcher closed: leave
                pending += data
                while b"\n" in pending:
                    line, pending = pending.split(b"\n", 1)
                    pid = _fork(json.loads(line)["argv"], control, children, dispositions)
                    children[os.pidfd_open(pid)] = pid
                    _report(control, {"started": pid})
            else:
                pid = children.pop(ready)
                _, status = os.waitpid(pid, 0)
                os.close(ready)
                _report(control, {"exited": pid, "code": os.waitstatus_to_exitcode(status)})


def _report(control: socket.socket, report: dict) -> None:
    control.sendall(json.dumps(report).encode() + b"\n")


def _fork(argv: list[str], control: socket.socket, children: dict, dispositions: dict) -> int:
    """Fork a node; in the child, never return: its interpreter exits as a node's started from
    the command line does (atexit handlers run: a device's outputs go to their safe state)."""
    zygote = os.getpid()
    pid = os.fork()
    if pid:
        return pid
    try:
        code = _run_node(argv, zygote, control, children, dispositions)
    except BaseException:            # whatever happens, never back into the zygote's loop
        traceback.print_exc()
        code = 1
    raise SystemExit(code)


def _run_node(argv: list[str], zygote: int, control: socket.socket, children: dict, dispositions: dict) -> int:
    control.close()
    for pidfd in children:
        os.close(pidfd)
    for signum, disposition in dispositions.items():
        signal.signal(signum, disposition)
    die_with_parent(zygote)
    setproctitle.setproctitle(" ".join([sys.executable, "-m", NODE_COMMAND, *argv]))
    sys.argv = [NODE_COMMAND, *argv]
    try:
        runpy.run_module(NODE_COMMAND, run_name="__main__", alter_sys=True)    # as `python -m` runs it
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return 0


if __name__ == "__main__":
    serve(int(sys.argv[1]), socket.socket(fileno=int(sys.argv[2])))
    # nothing of the zygote's own needs tidying (it opened no session, no device: its nodes
    # did, and they exit as nodes do), and an interpreter that loaded numba and zenoh takes
    # 0.2 s to tear down, which every split run's end waited for
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
