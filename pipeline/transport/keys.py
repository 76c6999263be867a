"""The key scheme of a session on zenoh, and the small messages beside the frames.

Every key starts with `rehabflow/<session>/`, so two sessions never see each other's traffic.

    rehabflow/<s>/<block>/<port>                 one signal's frames (pipeline.frames.signal_key)
    rehabflow/<s>/@node/<name>/<hash>.<nonce>    liveliness token of a node (health)
    rehabflow/<s>/@node/<name>/progress          windows the node has completed (credits), and
                                                 the stop sample once it knows it: `10 stop=78`
    rehabflow/<s>/@node/<name>/event             JSON: ready, finished (with the stop sample
                                                 once known: `stop`), failed, lost, missing,
                                                 param_change (a tuned value and its sample) …
    rehabflow/<s>/@node/<name>/status            queryable: JSON counters (rehabflow status)
    rehabflow/<s>/@node/<name>/params            queryable: JSON, the values in force of its
                                                 blocks' parameters (rehabflow get)
    rehabflow/<s>/@node/<name>/tune              queryable: JSON changes asked for (rehabflow
                                                 set); the reply says accepted, at which
                                                 sample, or refused and why
    rehabflow/<s>/@observer/<name>/…             the same for observers (the launcher's collector
                                                 and recorder) that the nodes wait for
    rehabflow/<s>/@observer/<name>/taps          queryable: JSON {"signals": ["block.port", …]},
                                                 what the observer collects
    rehabflow/<s>/@bundle/<node>                 the node's tap bundles: one message per up to
                                                 0.25 s of windows with the frames of what its observers collect
                                                 (pipeline/transport/bundle.py)
    rehabflow/<s>/@control/stop                  JSON {sample, by, reason}: end the session
    rehabflow/<s>/@control/start                 JSON: the leader's go in live mode

Chunks that start with `@` are verbatim in zenoh: `rehabflow/<s>/**` (signals) never matches a
service key, and a signal subscriber never sees health or control traffic.

A member that reads how far another got (its progress, its "finished") learns in the same
message where the session stops, if that member knew: zenoh calls each subscriber's callback on
a thread of its own, so the stop message itself may be handled later than a progress message
sent after it (and the collector must not write a window whole that the stop cuts).

Each frame travels with a zenoh attachment `rf1 <session> <node>` naming who sent it; a node
rejects (counts and logs) frames whose attachment names another session or another producer.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from ..frames import KEY_PREFIX

SESSION_ID = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}$")
ATTACHMENT_TAG = b"rf1"
STOP_FIELD = " stop="        # in a progress message, before the stop sample


def service_key(session: str, kind: str, name: str, what: str) -> str:
    """rehabflow/<s>/@<kind>/<name>/<what>; kind is 'node' or 'observer'."""
    return f"{KEY_PREFIX}/{session}/@{kind}/{name}/{what}"


def members_key(session: str, kind: str, what: str = "*") -> str:
    return f"{KEY_PREFIX}/{session}/@{kind}/*/{what}"


def control_key(session: str, what: str) -> str:
    return f"{KEY_PREFIX}/{session}/@control/{what}"


def progress_payload(windows: int, stop_at: int | None = None) -> bytes:
    """A progress message: the windows completed and, once the sender knows, the stop sample."""
    return (str(windows) if stop_at is None else f"{windows}{STOP_FIELD}{stop_at}").encode()


def parse_progress(payload: bytes) -> tuple[int, int | None]:
    """(windows, stop sample or None) of a progress message; ValueError if it is not one."""
    windows, marker, stop_at = bytes(payload).partition(STOP_FIELD.encode())
    return int(windows), int(stop_at) if marker else None


def attachment(session: str, node: str) -> bytes:
    return b" ".join((ATTACHMENT_TAG, session.encode(), node.encode()))


def describe_attachment(raw: bytes | None) -> str:
    """Who a rejected frame claims to come from, for the error message."""
    if not raw:
        return "no sender attachment (not sent by a rehabflow node)"
    parts = bytes(raw).split(b" ")
    if len(parts) == 3 and parts[0] == ATTACHMENT_TAG:
        return f"sent by node '{parts[2].decode(errors='replace')}' of session " \
               f"'{parts[1].decode(errors='replace')}'"
    return f"an unknown attachment {bytes(raw)[:40]!r}"


@dataclass(frozen=True)
class Token:
    """What a member's liveliness token says: who it is, the graph hash it runs, its process."""

    kind: str        # "node" | "observer"
    name: str
    hash: str        # the graph hash it runs
    nonce: str       # per process: two tokens of one name are two processes

    @property
    def member(self) -> tuple[str, str]:
        return (self.kind, self.name)


def token_key(session: str, token: Token) -> str:
    return service_key(session, token.kind, token.name, f"{token.hash}.{token.nonce}")


def parse_token(key: str) -> Token | None:
    parts = str(key).split("/")
    if len(parts) != 5 or parts[0] != KEY_PREFIX or parts[2] not in ("@node", "@observer"):
        return None
    digest, dot, nonce = parts[4].partition(".")
    if not dot:
        return None
    return Token(parts[2][1:], parts[3], digest, nonce)


def member_of(key: str) -> tuple[str, str] | None:
    """(kind, name) of a progress/event/status key."""
    parts = str(key).split("/")
    if len(parts) != 5 or parts[0] != KEY_PREFIX or parts[2] not in ("@node", "@observer"):
        return None
    return parts[2][1:], parts[3]


def label(member: tuple[str, str]) -> str:
    kind, name = member
    return f"node '{name}'" if kind == "node" else f"observer '{name}'"
