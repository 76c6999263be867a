"""Looking at a running session from outside: `rehabflow status`, `rehabflow tap`, the router.

Both clients find a local session through its session files (pipeline.transport.sessions) and
connect to its members' loopback endpoints directly; `--connect` and `--session` reach one on
another machine (or behind a router). They declare no liveliness token: the session does not
wait for them, and a tap costs the node nothing until it subscribes (a node encodes and
publishes a signal only another node or an observer reads, or while someone taps it).
"""
from __future__ import annotations

import collections
import json
import signal
import sys
import threading
import time

import numpy as np
import zenoh

from ..errors import Loc, UserError, did_you_mean, one_of
from ..frames import FLAG_GAP, FLAG_HELD, FLAG_LAST, FLAG_ZEROS, FrameError, decode, signal_key, timing_key
from . import keys, sessions
from .config import ROUTER_DEFAULT, open_session, zenoh_config

SPARK = "▁▂▃▄▅▆▇█"


def connect(session: str | None, endpoints=(), mode: str = "peer", tls=None, note=None):
    """(zenoh session, session id, SessionInfo or None) for the session asked for."""
    info = None
    if not endpoints:
        info = sessions.find(session, note=note)
        session, endpoints = info.session, info.endpoints
    elif session is None:
        raise UserError("with --connect, name the session with --session ID", loc=Loc("--session"),
                        hint="`rehabflow status --connect …` without --session lists nothing: "
                             "there is no scouting to discover sessions")
    conf = zenoh_config(mode, (), list(endpoints), tls=tls, connect_timeout=5.0)
    return open_session(conf, (), list(endpoints)), session, info


def json_replies(zenoh_session, key: str, timeout: float = 2.0) -> list[dict]:
    """The JSON answers of every member that answers a query on `key` (not only the "best"
    one); an answer that is an error or not JSON is left out."""
    out = []
    for reply in zenoh_session.get(key, timeout=timeout, target=zenoh.QueryTarget.ALL,
                                   consolidation=zenoh.ConsolidationMode.NONE):
        if reply.ok is None:
            continue
        try:
            out.append(json.loads(reply.ok.payload.to_bytes()))
        except ValueError:
            continue
    return out


def query_status(zenoh_session, session: str, timeout: float = 2.0) -> dict:
    """name -> status dict of every member that answers."""
    out = {}
    for kind in ("node", "observer"):
        for body in json_replies(zenoh_session, keys.members_key(session, kind, "status"), timeout):
            out[(body.get("kind", kind), body.get("name", "?"))] = body
    return out


def alive_tokens(zenoh_session, session: str, timeout: float = 1.0) -> dict:
    """(kind, name) -> Token of every member whose liveliness token is there."""
    out = {}
    for kind in ("node", "observer"):   # `**` never matches the verbatim @ chunks
        for reply in zenoh_session.liveliness().get(keys.members_key(session, kind), timeout=timeout):
            if reply.ok is not None:
                token = keys.parse_token(str(reply.ok.key_expr))
                if token is not None:
                    out[token.member] = token
    return out


def status_table(session: str, statuses: dict, tokens: dict, nodes=()) -> list[str]:
    names = list(dict.fromkeys(list(nodes) + [name for (kind, name) in statuses if kind == "node"]
                               + [name for (kind, name) in tokens if kind == "node"]))
    hashes = {token.hash for token in tokens.values()}
    lines = [f"session {session}: {len(names)} nodes, graph hash {', '.join(sorted(hashes)) or '?'}"]
    head = (f"{'node':<14} {'state':<10} {'alive':<5} {'window':>13} {'sample':>10} {'frames in':>9} "
            f"{'out':>9} {'gaps':>5} {'late':>5} {'held':>5} {'zeros':>5} {'rejected':>8} {'TET µs':>17} "
            f"{'overruns':>8}")
    lines.append(head)
    for name in names:
        member = statuses.get(("node", name), {})
        alive = "yes" if ("node", name) in tokens else "NO"
        window = f"{member.get('window', '-')}/{member.get('windows_total', '-')}" if member else "-"
        lines.append(f"{name:<14} {member.get('state', 'absent'):<10} {alive:<5} {window:>13} "
                     f"{member.get('sample', '-'):>10} {member.get('frames_in', '-'):>9} {member.get('frames_out', '-'):>9} "
                     f"{member.get('gaps', '-'):>5} {member.get('late', '-'):>5} {member.get('held', '-'):>5} "
                     f"{member.get('zeros', '-'):>5} {member.get('rejected', '-'):>8} {_tet(member):>17} "
                     f"{member.get('overruns', '-'):>8}")
        for device, state in (member.get("timing") or {}).get("devices", {}).items():
            lines.append(f"  {device}: " + (" ".join(f"{k} {v}" for k, v in state.items()) or "ok"))
    for (kind, name), member in statuses.items():
        if kind == "observer":
            lines.append(f"observer {name}: {member.get('state')}, {member.get('windows', 0)} windows collected, "
                         f"gaps {member.get('gaps', 0)}, rejected {member.get('rejected', 0)}")
    return lines


def _tet(member: dict) -> str:
    """The TET column: p50/p99/max over the last seconds of a live node, else the kernel's mean/max."""
    if not member:
        return "-"
    timing = member.get("timing")
    if timing:
        tet = timing["tet_us"]
        return f"{tet['p50']:.0f}/{tet['p99']:.0f}/{tet['max']:.0f}"
    return f"{member.get('tet_us_mean', 0):.1f}/{member.get('tet_us_max', 0):.0f}"


def status(session=None, endpoints=(), as_json=False, tls=None, mode="peer", echo=print) -> int:
    zenoh_session, session_id, info = connect(session, endpoints, mode=mode, tls=tls,
                                       note=lambda text: echo(text, file=sys.stderr))
    try:
        statuses = query_status(zenoh_session, session_id)
        tokens = alive_tokens(zenoh_session, session_id)
    finally:
        zenoh_session.close()
    if as_json:
        echo(json.dumps({"session": session_id,
                         "members": {f"{kind}:{name}": body for (kind, name), body in statuses.items()},
                         "alive": sorted(f"{kind}:{name}" for kind, name in tokens)}, indent=2))
        return 0
    for line in status_table(session_id, statuses, tokens, info.nodes if info else ()):
        echo(line)
    return 0


# ------------------------------------------------------------------------------- tap
def sparkline(values: np.ndarray, width: int = 32) -> str:
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return ""
    if values.size > width:      # the mean of each bucket, oldest left
        cut = values[values.size % width:].reshape(width, -1)
        values = cut.mean(axis=1)
    low, high = values.min(), values.max()
    if high == low:
        return SPARK[3] * values.size
    levels = np.round((values - low) / (high - low) * (len(SPARK) - 1)).astype(int)
    return "".join(SPARK[level] for level in levels)


def _fmt(row) -> str:
    row = np.atleast_1d(row)
    text = ", ".join(f"{value:.5g}" if isinstance(value, (float, np.floating)) else str(value)
                     for value in row[:6])
    return text if row.size == 1 else f"[{text}{', …' if row.size > 6 else ''}]"


class TapStats:
    """What a tap has seen: frames, samples, the newest values, a window for the sparkline."""

    def __init__(self, rate: float, keep: int = 400):
        self.rate = rate
        self.frames = self.samples = self.gaps = self.rejected = 0
        self.flags = 0
        self.last = None
        self.last_index = None
        self.history = collections.deque(maxlen=keep)
        self.expected_seq = None
        self.ended = False

    def add(self, frame) -> None:
        self.frames += 1
        if self.expected_seq is not None and frame.seq > self.expected_seq:
            self.gaps += frame.seq - self.expected_seq
        self.expected_seq = frame.seq + 1
        self.flags |= frame.flags
        if frame.flags & FLAG_LAST:
            self.ended = True
        if frame.count:
            self.samples += frame.count
            self.last = frame.data[-1]
            self.last_index = frame.first + frame.count - 1
            self.history.extend(frame.data[:, 0].astype(float))

    def line(self, name: str, seconds: float) -> str:
        if self.last is None:
            return f"{name}: no samples yet ({self.frames} frames)"
        hist = np.fromiter(self.history, float) if self.history else np.zeros(0)
        flags = [name for flag, name in ((FLAG_HELD, "held"), (FLAG_ZEROS, "zeros"), (FLAG_GAP, "gap"))
                 if self.flags & flag]
        rate = self.samples / seconds if seconds > 0 else 0.0
        return (f"{name}  t={self.last_index / self.rate:.3f} s  {_fmt(self.last)}  "
                f"min {np.nanmin(hist):.4g} max {np.nanmax(hist):.4g}  {sparkline(hist)}  "
                f"{rate:,.0f} samples/s ({self.frames} frames)"
                + (f"  gaps {self.gaps}" if self.gaps else "") + (f"  [{', '.join(flags)}]" if flags else ""))


class TimingTapStats:
    """What a tap of a live node's frame timing (@timing/<node>) has seen: the frames timed,
    their TET and start lateness over the last ones, the overruns and inputs missed."""

    def __init__(self, keep: int = 2000):
        self.rate = 1.0
        self.frames = self.timed = self.overruns = self.missed = 0
        self.recent = collections.deque(maxlen=keep)
        self.ended = False

    def add(self, frame) -> None:
        self.frames += 1
        self.rate = frame.rate
        self.timed += frame.count
        self.overruns += int(frame.data[:, 2].sum())
        self.missed += int(frame.data[:, 3].sum())
        self.recent.extend(map(tuple, frame.data[:, :2]))

    def line(self, name: str, seconds: float) -> str:
        if not self.recent:
            return f"{name}: no frames timed yet"
        recent = np.asarray(self.recent) * 1e6
        tet, late = recent[:, 1], recent[:, 0]
        return (f"{name}: {self.timed} frames timed, TET p50 {np.percentile(tet, 50):.0f} p99 "
                f"{np.percentile(tet, 99):.0f} max {tet.max():.0f} µs, start lateness p99 "
                f"{np.percentile(late, 99):.0f} µs (last {len(recent)} frames), overruns {self.overruns}, "
                f"inputs missed {self.missed}")


def tap(target: str, session=None, endpoints=(), frames: int | None = None, seconds: float | None = None,
        interval: float = 0.5, values: bool = False, tls=None, mode="peer", echo=print) -> int:
    zenoh_session, session_id, info = connect(session, endpoints, mode=mode, tls=tls,
                                       note=lambda text: echo(text, file=sys.stderr))
    try:
        return _tap(zenoh_session, session_id, target, frames, seconds, interval, values, echo)
    finally:
        zenoh_session.close()


def _tap(zenoh_session, session_id, target, frames, seconds, interval, values, echo) -> int:
    block, dot, port = target.rpartition(".")
    statuses = query_status(zenoh_session, session_id)
    signals = {}
    for body in statuses.values():
        signals.update(body.get("signals", {}))
        if body.get("timing") is not None:        # a live node's frame timing is tapped too
            signals[f"@timing/{body.get('name')}"] = {"rate": 0.0, "timing": True}
    if not statuses:
        raise UserError(f"session {session_id}: no node answered", hint="is the session still running?")
    if target not in signals or not (dot or signals[target].get("timing")):
        raise UserError(f"tap {target}: no such block output in session {session_id}", loc=Loc("tap"),
                        allowed=one_of(sorted(signals)), hint=did_you_mean(target, signals))
    spec = signals[target]
    timing = bool(spec.get("timing"))
    key = timing_key(session_id, target.split("/", 1)[1]) if timing else signal_key(session_id, block, port)
    stats = TimingTapStats() if timing else TapStats(float(spec["rate"]))
    incoming = collections.deque()
    subscriber = zenoh_session.declare_subscriber(key, lambda sample: incoming.append(sample.payload.to_bytes()))
    ended = threading.Event()
    live = zenoh_session.liveliness().declare_subscriber(
        keys.members_key(session_id, "node"),
        lambda sample: ended.set() if str(sample.kind).endswith("DELETE") else None)
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    start = time.monotonic()
    next_line = start + interval
    status = 0
    try:
        while not stop.is_set():
            while incoming:
                try:
                    frame = decode(incoming.popleft(), copy=False)
                except FrameError as exc:
                    stats.rejected += 1
                    echo(f"rejected a malformed frame: {exc}", file=sys.stderr)
                    continue
                stats.add(frame)
                if values:
                    for offset, row in enumerate(frame.data):
                        echo(f"{(frame.first + offset) / stats.rate:.6f} {_fmt(row)}")
                if frames is not None and stats.frames >= frames:
                    stop.set()
                    break
            now = time.monotonic()
            if not values and now >= next_line:
                echo(stats.line(target, now - start))
                next_line = now + interval
            if seconds is not None and now - start >= seconds:
                break
            if stats.ended or (ended.is_set() and not incoming):
                if not alive_tokens(zenoh_session, session_id, timeout=0.3):
                    echo(f"session {session_id} ended")
                    break
                ended.clear()
            time.sleep(0.01)
    finally:
        signal.signal(signal.SIGINT, previous)
        subscriber.undeclare()
        live.undeclare()
    if not values:
        echo(stats.line(target, time.monotonic() - start))
    return status


# ----------------------------------------------------------------------------- router
def router(listen=(), connect=(), tls=None, echo=print, ready=None) -> int:
    """A zenoh router in this Python process, until Ctrl-C or SIGTERM."""
    listen = list(listen) or [ROUTER_DEFAULT]
    zenoh_session = open_session(zenoh_config("router", listen, connect, tls=tls), listen, connect)
    stop = threading.Event()
    previous = {signum: signal.signal(signum, lambda *_: stop.set())
                for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        echo(f"rehabflow router {zenoh_session.info.zid()} listening on {', '.join(listen)}"
             + (f", connected to {', '.join(connect)}" if connect else ""))
        echo(f"nodes join with: rehabflow node GRAPH --node NAME --mode client --connect {listen[0]} "
             "--session ID   (Ctrl-C stops the router)")
        if ready is not None:
            ready()
        while not stop.wait(0.2):
            pass
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        zenoh_session.close()
    return 0


# ------------------------------------------------------------------- the operator's controls
def send_control(what: str, session=None, endpoints=(), tls=None, mode="peer", reason="", echo=print) -> int:
    """`rehabflow estop` / `rehabflow arm`: the control message to every member of a session
    (estop: every stimulator stops at once; arm: a stimulator waiting for the operator arms)."""
    zenoh_session, session_id, _ = connect(session, endpoints, mode=mode, tls=tls,
                                           note=lambda text: echo(text, file=sys.stderr))
    try:
        if not alive_tokens(zenoh_session, session_id):
            raise UserError(f"session {session_id}: no node is alive", hint="is the session still running?")
        body = {"by": "observer:cli", "reason": reason or f"rehabflow {what}"}
        zenoh_session.put(keys.control_key(session_id, what), json.dumps(body).encode(),
                          congestion_control=zenoh.CongestionControl.BLOCK)
        time.sleep(0.05)             # what was put leaves before the session closes
    finally:
        zenoh_session.close()
    echo(f"{what} sent to session {session_id}")
    return 0
