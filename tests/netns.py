"""A network namespace of a test's own, with only its loopback interface up.

For processes that must not open sockets on this machine's interfaces: liblsl listens on
0.0.0.0 whatever its configuration (stack notes §7), so every LSL process of the tests runs
inside one of these. Needs root and iproute2 (`ip netns`); `why_unavailable()` says why not,
for a skip. The namespace, and every process still in it, is removed on leaving the `with`
block, also when the test fails.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def why_unavailable() -> str:
    """'' where a namespace can be made here, else the reason."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if os.geteuid() != 0:
        return "`ip netns add` needs root"
    trial = f"rfnscheck{os.getpid()}"
    made = _ip("netns", "add", trial, check=False)
    if made.returncode != 0:
        return f"`ip netns add` fails here: {made.stderr.strip()}"
    _ip("netns", "del", trial, check=False)
    return ""


class Namespace:
    """`with Namespace("tag") as ns:` a fresh namespace (lo up); ns.start / ns.run run a
    command inside it, from the project root, with this interpreter for `python`."""

    def __init__(self, tag: str):
        self.name = f"rf{tag}{os.getpid() % 100000}"

    def __enter__(self) -> "Namespace":
        _ip("netns", "add", self.name)
        try:
            _ip("-n", self.name, "link", "set", "lo", "up")
        except subprocess.CalledProcessError:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        for pid in _ip("netns", "pids", self.name, check=False).stdout.split():
            try:
                os.kill(int(pid), signal.SIGKILL)
            except (ProcessLookupError, ValueError):
                pass
        _ip("netns", "del", self.name, check=False)

    def command(self, args) -> list[str]:
        args = [sys.executable if a == "python" else str(a) for a in args]
        return ["ip", "netns", "exec", self.name, *args]

    def start(self, *args, **kw) -> subprocess.Popen:
        """A process in the namespace (stdout and stderr piped, text)."""
        return subprocess.Popen(self.command(args), cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, **kw)

    def run(self, *args, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
        """Run a command in the namespace to its end (output captured, text)."""
        return subprocess.run(self.command(args), cwd=ROOT, capture_output=True, text=True,
                              timeout=timeout, **kw)
