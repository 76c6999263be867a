"""Where a rerun recording stream goes: a viewer spawned on this machine, a gRPC server for
viewers that connect (the web viewer among them), an .rrd file, or several at once.

Every server binds 127.0.0.1 unless told otherwise. rerun's own helpers do not: `rr.spawn`
starts a viewer whose gRPC server listens on every interface, and `rr.serve_grpc` too. So the
viewer is spawned here as `rerun --bind 127.0.0.1 --port P` (its CLI has the option), and the
server is a `GrpcServerSink(bind_ip=...)`.
"""
from __future__ import annotations

import importlib.util
import os
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import Loc, UserError
from ..loopback import free_port

LOOPBACK = "127.0.0.1"
#: how long a spawned viewer may take to open its port, and how long it must then stay up
SPAWN_TIMEOUT = 15.0
SPAWN_SETTLE = 1.5


@dataclass
class Targets:
    """Where to send a session: any of a spawned viewer, a gRPC server, an .rrd file."""

    spawn: bool = False
    rrd: Path | None = None
    serve_port: int | None = None      # a gRPC server for viewers to connect to (0: a free port)
    bind: str = LOOPBACK               # where that server listens
    memory_limit: str = "25%"          # the spawned viewer drops its oldest data beyond this
    server_memory_limit: str = "512MiB"   # the gRPC server keeps this much for late viewers

    @property
    def any(self) -> bool:
        return self.spawn or self.rrd is not None or self.serve_port is not None


def open_stream(targets: Targets, application: str, recording_id: str, blueprint):
    """A RecordingStream that sends to every target, with `blueprint` as its default layout.
    Returns (stream, the gRPC url viewers connect to or None)."""
    import rerun as rr        # here: rerun costs ~0.5 s to import, and only viewing needs it
    sinks, url = [], None
    if targets.rrd is not None:
        path = Path(targets.rrd)       # a view, like --save's arrays: written anew each time
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create {path.parent}: {exc.strerror}", loc=Loc(str(path))) from None
        sinks.append(rr.FileSink(str(path)))
    if targets.serve_port is not None:
        if not targets.serve_port:
            targets.serve_port = free_port()
        sinks.append(rr.GrpcServerSink(bind_ip=targets.bind, port=targets.serve_port,
                                       server_memory_limit=targets.server_memory_limit))
        url = grpc_url(targets)
    if targets.spawn:
        sinks.append(rr.GrpcSink(spawn_viewer(targets.memory_limit)))
    stream = rr.RecordingStream(application, recording_id=recording_id)
    stream.set_sinks(*sinks, default_blueprint=blueprint)
    return stream, url


def spawn_viewer(memory_limit: str = "25%") -> str:
    """Start the rerun viewer bundled with rerun-sdk, its server on loopback; its gRPC url.
    The viewer outlives the run (the user closes it)."""
    exe = _viewer_executable()
    port = free_port()
    command = [str(exe), "--bind", LOOPBACK, "--port", str(port), "--memory-limit", memory_limit,
               "--expect-data-soon"]
    child = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + SPAWN_TIMEOUT
    while time.monotonic() < deadline:
        _check_alive(child)
        if _accepts(LOOPBACK, port):
            # it opens its port before its window: one that cannot open a window (no display)
            # exits just after, so wait a moment for that before handing the port out
            settled = time.monotonic() + SPAWN_SETTLE
            while time.monotonic() < settled:
                _check_alive(child)
                time.sleep(0.05)
            child.stderr.close()
            return f"rerun+http://{LOOPBACK}:{port}/proxy"
        time.sleep(0.05)
    child.kill()
    raise UserError(f"the rerun viewer did not open its port within {SPAWN_TIMEOUT:g} s")


def _check_alive(child) -> None:
    """A UserError saying why, if the spawned viewer has exited."""
    if child.poll() is None:
        return
    why = (child.stderr.read() or b"").decode(errors="replace").strip().splitlines()
    raise UserError("the rerun viewer could not start: " + (why[-1] if why else f"exit status {child.returncode}"),
                    hint="without a display, save the session with --rrd FILE, or view it in a "
                         "browser with 'rehabflow view REC.mcap --web'")


def _viewer_executable() -> Path:
    """The `rerun` program of the installed rerun-sdk (its rerun_cli package)."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.submodule_search_locations:
        exe = Path(list(spec.submodule_search_locations)[0]) / ("rerun.exe" if os.name == "nt" else "rerun")
        if exe.exists():
            return exe
    raise UserError("the rerun viewer is not installed (the rerun-sdk package brings it)",
                    hint="pip install 'rerun-sdk>=0.41,<0.42'")


def _accepts(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


def grpc_url(targets: Targets) -> str:
    """The url a viewer on this machine connects to for the gRPC server of `targets`."""
    return f"rerun+http://{_host(targets.bind)}:{targets.serve_port}/proxy"


def _host(bind: str) -> str:
    """The address a viewer on this machine connects to for a server bound to `bind`."""
    return LOOPBACK if bind in ("0.0.0.0", "::", "") else bind
