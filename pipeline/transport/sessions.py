"""Session files: how `tap` and `status` find a session on this machine without scouting.

Every local member of a session writes one small JSON file under the rehabflow cache folder,
`sessions/<session>/<member>.json`: the session id, the graph and its hash, the node names, its
process id and the loopback endpoints it listens on. `find` reads them, keeps those whose
process is alive (and deletes the others), and gives the endpoints to connect to. `--connect`
bypasses all this for a session on another machine.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from ..paths import cache_dir
from ..errors import Loc, UserError


def folder() -> Path:
    return cache_dir() / "sessions"


@dataclass
class SessionInfo:
    """A session running on this machine, as its members' session files describe it."""

    session: str
    graph: str
    hash: str
    nodes: list
    endpoints: list
    members: list          # member file names
    created: float


def write(session: str, member: str, *, graph: str, digest: str, nodes, endpoints) -> Path:
    path = folder() / session / f"{member}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    body = {"session": session, "graph": graph, "hash": digest, "nodes": list(nodes),
            "endpoints": list(endpoints), "pid": os.getpid(), "created": time.time()}
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(body), encoding="utf-8")
    os.replace(tmp, path)
    return path


def remove(path: Path | None) -> None:
    if path is None:
        return
    try:
        path.unlink()
        path.parent.rmdir()          # only when it was the last member
    except OSError:
        pass


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def running() -> list[SessionInfo]:
    """The sessions with a live local member, newest first (stale files are removed)."""
    out = []
    root = folder()
    if not root.is_dir():
        return out
    for directory in root.iterdir():
        files = []
        for path in directory.glob("*.json"):
            try:
                body = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if _alive(int(body.get("pid", -1))):
                files.append((path, body))
            else:
                remove(path)
        if not files:
            continue
        newest = max(files, key=lambda found: found[1]["created"])[1]
        endpoints = sorted({endpoint for _, body in files for endpoint in body.get("endpoints", [])})
        out.append(SessionInfo(newest["session"], newest.get("graph", "?"), newest.get("hash", "?"),
                               newest.get("nodes", []), endpoints, [path.stem for path, _ in files],
                               min(body["created"] for _, body in files)))
    return sorted(out, key=lambda info: -info.created)


def find(session: str | None, note=None) -> SessionInfo:
    """The session to talk to: the one named, or the newest running one (said so)."""
    found = running()
    if session is not None:
        for info in found:
            if info.session == session:
                return info
        raise UserError(f"no session '{session}' is running on this machine",
                        loc=Loc("--session"),
                        allowed=", ".join(info.session for info in found) or "none is running",
                        hint="for a session on another machine give --connect tcp/HOST:PORT "
                             "and --session ID")
    if not found:
        raise UserError("no rehabflow session is running on this machine",
                        hint="start one with `rehabflow run GRAPH` (graphs with several nodes run "
                             "over zenoh; add --zenoh for a single-node graph), or give --connect "
                             "and --session for one elsewhere")
    if len(found) > 1 and note is not None:
        others = ", ".join(info.session for info in found[1:])
        note(f"session {found[0].session} (the newest; also running: {others}; choose with --session)")
    return found[0]
