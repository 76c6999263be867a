"""A member's zenoh session, and everything it declares there.

It opens the session (only through `config`: loopback unless told otherwise), subscribes to the
session's service traffic — every member's progress and events, the liveliness tokens, the
control messages — and posts what arrives into the member's event loop; it declares this
member's own progress and event publishers, its status queryable and, once everything it
listens to exists, its liveliness token. What the messages mean is the control protocol's and
the membership's business; this module only knows where they go and how they are sent.
"""
from __future__ import annotations

import json
import socket

import zenoh

from . import keys
from .config import open_session, zenoh_config
from .event_loop import Channel, Tag

MEMBER_KINDS = ("node", "observer")

# credits, events and control steer the session: like the signals, they are never dropped
# (zenoh's default congestion control drops under load, and a lost stop or credit leaves a
# member waiting for ever)
NEVER_DROP = {"congestion_control": zenoh.CongestionControl.BLOCK, "reliability": zenoh.Reliability.RELIABLE}


class Connection:
    """The zenoh session of one member (kind, name) of a session, with its declarations.

    `post` puts a message into the member's event loop; `status` gives the JSON-able status
    a `rehabflow status` query is answered with; `log` reports what went wrong on the way."""

    def __init__(self, plan, kind: str, name: str, *, post, status, log, listen=(), connect=(),
                 mode: str = "peer", tls=None, connect_timeout: float = 30.0, urgent=None):
        self.plan, self.kind, self.name = plan, kind, name
        self.session_id = plan.session
        self.listen, self.connect, self.mode = list(listen), list(connect), mode
        self.tls, self.connect_timeout = tls, connect_timeout
        self._post, self._status, self._log = post, status, log
        #: urgent(tag, key, detail), in zenoh's thread: an estop, a token gone (Control.urgent)
        self._urgent = urgent or (lambda tag, key, detail: None)
        self.zenoh_session = None
        self._declared: list = []      # zenoh objects that must live as long as the session
        self._progress_publisher = None
        self._event_publisher = None

    @property
    def is_open(self) -> bool:
        return self.zenoh_session is not None

    def open(self) -> None:
        """Open the session; subscribe to the service traffic; declare this member's publishers
        and its status queryable."""
        conf = zenoh_config(self.mode, self.listen, self.connect, tls=self.tls,
                            connect_timeout=self.connect_timeout)
        self.zenoh_session = open_session(conf, self.listen, self.connect)
        session_id, post = self.session_id, self._post
        for kind in MEMBER_KINDS:
            self.subscribe(keys.members_key(session_id, kind, "progress"),
                           lambda sample: post((Tag.PROGRESS, str(sample.key_expr), sample.payload.to_bytes())))
            self.subscribe(keys.members_key(session_id, kind, "event"),
                           lambda sample: post((Tag.EVENT, str(sample.key_expr), sample.payload.to_bytes())))
            self.keep(self.zenoh_session.liveliness().declare_subscriber(
                keys.members_key(session_id, kind), self._on_token, history=True))
        self.subscribe(keys.control_key(session_id, "*"), self._on_control)
        self._progress_publisher = self.declare_publisher(self._own_key("progress"), **NEVER_DROP)
        self._event_publisher = self.declare_publisher(self._own_key("event"), **NEVER_DROP)
        self.keep(self.zenoh_session.declare_queryable(self._own_key("status"), self._on_status_query))

    def _on_token(self, sample) -> None:
        key, kind = str(sample.key_expr), str(sample.kind)
        if not kind.endswith("PUT"):
            self._urgent(Tag.ALIVE, key, kind)
        self._post((Tag.ALIVE, key, kind))

    def _on_control(self, sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        if key.endswith("/estop"):
            self._urgent(Tag.CONTROL, key, payload)
        self._post((Tag.CONTROL, key, payload))

    def _own_key(self, what: str) -> str:
        return keys.service_key(self.session_id, self.kind, self.name, what)

    # ------------------------------------------------------------------ declarations
    def keep(self, *declared) -> None:
        """Keep zenoh objects alive (undeclared when dropped) until the session closes."""
        self._declared.extend(declared)

    def subscribe(self, key: str, callback):
        """A subscriber calling callback(sample) on zenoh's callback thread, kept."""
        subscriber = self.zenoh_session.declare_subscriber(key, callback)
        self.keep(subscriber)
        return subscriber

    def declare_publisher(self, key: str, **options):
        publisher = self.zenoh_session.declare_publisher(key, **options)
        self.keep(publisher)
        return publisher

    def channel(self, key: str, on_frame, capacity: int) -> Channel:
        """The frames of `key` queued in zenoh (a FifoChannel of `capacity`), and the bell that
        wakes a member sleeping in it."""
        subscriber = self.zenoh_session.declare_subscriber(key, zenoh.handlers.FifoChannel(capacity))
        wake = self.zenoh_session.declare_publisher(key, allowed_destination=zenoh.Locality.SESSION_LOCAL)
        self.keep(subscriber, wake)
        return Channel(subscriber, wake, on_frame)

    def declare_token(self, token: keys.Token) -> None:
        self.keep(self.zenoh_session.liveliness().declare_token(keys.token_key(self.session_id, token)))

    # ------------------------------------------------------------------ liveliness queries
    def member_tokens(self) -> list[str]:
        """The keys of the liveliness tokens of the session's members now."""
        found = []
        for kind in MEMBER_KINDS:     # `**` never matches the verbatim @ chunks
            for reply in self.zenoh_session.liveliness().get(keys.members_key(self.session_id, kind),
                                                              timeout=0.5):
                if reply.ok is not None:
                    found.append(str(reply.ok.key_expr))
        return found

    def token_present(self, token: keys.Token) -> bool:
        replies = self.zenoh_session.liveliness().get(keys.token_key(self.session_id, token), timeout=0.5)
        return any(reply.ok is not None for reply in replies)

    # ------------------------------------------------------------------ what this member sends
    def publish_progress(self, payload: bytes) -> None:
        self._progress_publisher.put(payload)

    def publish_event(self, kind: str, **fields) -> None:
        """A JSON event of this member: {kind, hash, node, host, **fields}."""
        if not self.is_open:
            return
        body = {"kind": kind, "hash": self.plan.hash, "node": self.name, "host": socket.gethostname(),
                **fields}
        try:
            self._event_publisher.put(json.dumps(body, default=str).encode())
        except Exception as exc:
            self._log(f"could not publish event {kind}: {exc}")

    def publish_control(self, what: str, **fields) -> None:
        """A JSON control message (stop, start) to every member: {hash, by, **fields}."""
        if not self.is_open:
            return
        body = {"hash": self.plan.hash, "by": f"{self.kind}:{self.name}", **fields}
        self.zenoh_session.put(keys.control_key(self.session_id, what), json.dumps(body).encode(),
                               congestion_control=zenoh.CongestionControl.BLOCK)     # a stop is never dropped

    def _on_status_query(self, query) -> None:
        try:
            query.reply(query.key_expr, json.dumps(self._status()).encode())
        except Exception as exc:   # a status query must never disturb the run
            self._log(f"status query failed: {exc}")

    def close(self) -> None:
        if self.zenoh_session is None:
            return
        self._declared.clear()
        try:
            self.zenoh_session.close()
        except Exception:
            pass
        self.zenoh_session = None
