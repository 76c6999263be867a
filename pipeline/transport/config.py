"""The one place a zenoh configuration is built: safe by default.

zenoh's own defaults listen on every interface (`tcp/[::]:0`) and scout by multicast
(224.0.0.224:7446), so a stray peer on a clinic network could see a session and publish into
it. Every session rehabflow opens (nodes, the launcher, `tap`, `status`, the router, tests)
gets its configuration from `zenoh_config`, which sets everything explicitly:

- multicast scouting off, always; gossip scouting off unless asked for (`gossip=True`);
- listen and connect only on the endpoints given. Nothing given means: a router listens on
  `tcp/127.0.0.1:7447`, a peer or client listens on nothing. Endpoints with another host are
  allowed only because someone wrote them (`--listen tcp/10.0.0.1:7447`);
- a short lease (1 s, 4 keep-alives per lease), so a hung or unplugged node is declared lost
  within about a second instead of zenoh's 10 s (a killed one is seen at once: its TCP link
  closes);
- connect retries: every `connect` endpoint is tried at once, then again after 0.1 s, 0.2 s,
  0.4 s … (at most 2 s apart) for `connect_timeout` seconds; then opening fails with a
  `UserError` naming the endpoints. A link lost later is re-established by zenoh with the same
  back-off for as long as the session lives;
- TLS (optional): `tls/HOST:PORT` endpoints with `TlsOptions` — the CA that signed the peers'
  certificates (`root_ca`), this side's certificate and private key (`certificate`, `key`,
  PEM files), `mtls=True` to require client certificates, `verify_name=False` to accept a
  certificate whose name is not the host connected to (only for tests with IP endpoints).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass

import zenoh

from ..errors import Loc, UserError

ROUTER_DEFAULT = "tcp/127.0.0.1:7447"
PROTOCOLS = ("tcp", "tls", "udp", "quic")
LEASE_MS = 1000
KEEP_ALIVE = 4
CONNECT_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class TlsOptions:
    """The PEM files and choices of a TLS link (see the module docstring)."""

    root_ca: str                     # PEM: the CA that signed the other side's certificate
    certificate: str | None = None   # PEM: this side's certificate (listeners; clients with mTLS)
    key: str | None = None           # PEM: its private key
    mtls: bool = False               # listeners require a client certificate signed by root_ca
    verify_name: bool = True         # the certificate must name the host connected to

    def check(self) -> None:
        for what, path in (("--tls-root-ca", self.root_ca), ("--tls-certificate", self.certificate),
                           ("--tls-key", self.key)):
            if path is not None and not os.path.isfile(path):
                raise UserError(f"{what} {path}: no such file", loc=Loc(what),
                                allowed="a PEM file")
        if (self.certificate is None) != (self.key is None):
            raise UserError("TLS needs both --tls-certificate and --tls-key (or neither)",
                            loc=Loc("--tls-certificate"))


def parse_endpoint(text: str, option: str = "--connect") -> tuple[str, str, int]:
    """(protocol, host, port) of 'tcp/127.0.0.1:7447' (an IPv6 host in brackets), or UserError."""
    protocol, slash, rest = str(text).partition("/")
    host, colon, port = rest.rpartition(":")
    bad = UserError(f"{option} {text}: not an endpoint", loc=Loc(option),
                    allowed="PROTOCOL/HOST:PORT, e.g. tcp/127.0.0.1:7447 or tls/10.0.0.2:7447",
                    hint="PROTOCOL is one of " + ", ".join(PROTOCOLS))
    if not slash or not colon or protocol not in PROTOCOLS or not host or "#" in rest or "?" in rest:
        raise bad
    try:
        number = int(port)
    except ValueError:
        raise bad from None
    if not 0 <= number <= 65535:
        raise UserError(f"{option} {text}: port {number} is out of range", loc=Loc(option),
                        allowed="a port in [0, 65535]")
    return protocol, host.strip("[]"), number


def zenoh_config(mode: str = "peer", listen=(), connect=(), *, gossip: bool = False,
                 tls: TlsOptions | None = None, lease_ms: int = LEASE_MS,
                 keep_alive: int = KEEP_ALIVE, connect_timeout: float = CONNECT_TIMEOUT_S):
    """A zenoh.Config with nothing left to zenoh's (unsafe) defaults; see the module docstring."""
    if mode not in ("peer", "client", "router"):
        raise UserError(f"zenoh mode {mode!r}", allowed="peer, client, router")
    listen = list(listen) or ([ROUTER_DEFAULT] if mode == "router" else [])
    connect = list(connect)
    if mode == "client" and listen:
        raise UserError("a client does not listen; give --connect only", loc=Loc("--listen"))
    endpoints = [(endpoint, parse_endpoint(endpoint, "--listen")) for endpoint in listen] + \
                [(endpoint, parse_endpoint(endpoint, "--connect")) for endpoint in connect]
    if any(protocol == "tls" for _, (protocol, _, _) in endpoints):
        if tls is None:
            raise UserError("tls/ endpoints need --tls-root-ca (and --tls-certificate/--tls-key "
                            "where this side listens)", loc=Loc("--tls-root-ca"))
        tls.check()
        if any(endpoint in listen and protocol == "tls" for endpoint, (protocol, _, _) in endpoints) \
                and tls.certificate is None:
            raise UserError("listening on a tls/ endpoint needs --tls-certificate and --tls-key",
                            loc=Loc("--tls-certificate"))
    conf = zenoh.Config()
    settings = {
        "mode": mode,
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": bool(gossip),
        "listen/endpoints": listen,
        "listen/exit_on_failure": True,
        "connect/endpoints": connect,
        "connect/timeout_ms": int(connect_timeout * 1000) if connect else 0,
        "connect/exit_on_failure": True,
        "connect/retry": {"period_init_ms": 100, "period_max_ms": 2000, "period_increase_factor": 2.0},
        "transport/link/tx/lease": int(lease_ms),
        "transport/link/tx/keep_alive": int(keep_alive),
        "adminspace/enabled": False,
        "timestamping/enabled": False,
        # frames over 3 KiB between local processes go through shared memory; zenoh's default
        # (lazy) sets its pool up at the first such put, and one put of a simulation then
        # stalled 8-17 ms mid-run (bench/speed_bench.py's 600 s split: 52% -> 56-59% of one process)
        "transport/shared_memory/mode": "init",
    }
    if gossip:
        # peers learn each other's locators from the router; they only ever learn what they
        # listen on, so with loopback listeners they stay on loopback
        settings["scouting/gossip/multihop"] = False
    if tls is not None:
        prefix = "transport/link/tls/"
        settings[prefix + "root_ca_certificate"] = os.path.abspath(tls.root_ca)
        if tls.certificate:
            settings[prefix + "listen_certificate"] = os.path.abspath(tls.certificate)
            settings[prefix + "listen_private_key"] = os.path.abspath(tls.key)
            settings[prefix + "connect_certificate"] = os.path.abspath(tls.certificate)
            settings[prefix + "connect_private_key"] = os.path.abspath(tls.key)
        settings[prefix + "enable_mtls"] = bool(tls.mtls)
        settings[prefix + "verify_name_on_connect"] = bool(tls.verify_name)
    for key, value in settings.items():
        conf.insert_json5(key, json.dumps(value))
    return conf


def open_session(conf, listen=(), connect=()):
    """zenoh.open(conf), with zenoh's errors turned into UserErrors that say what to do."""
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise explain_open_error(str(exc), list(listen), list(connect)) from None


def explain_open_error(text: str, listen: list, connect: list) -> UserError:
    low = text.lower()
    named = [endpoint for endpoint in listen if endpoint in text] or listen    # the one zenoh complains about
    if "address already in use" in low or "addrinuse" in low or "address in use" in low:
        return UserError(f"cannot listen on {', '.join(named) or 'the endpoint'}: the port is already "
                         "in use (another rehabflow node, session or router?)", loc=Loc("--listen"),
                         hint="choose another port with --listen tcp/127.0.0.1:PORT, or stop what "
                              "holds it (ss -ltnp shows it)", notes=[f"zenoh: {text.strip()}"])
    if "cannot assign requested address" in low or "addrnotavail" in low:
        return UserError(f"cannot listen on {', '.join(named)}: no interface of this machine has that "
                         "address", loc=Loc("--listen"), notes=[f"zenoh: {text.strip()}"])
    if connect and ("connect" in low or "timeout" in low or "unable" in low or "refused" in low):
        return UserError(f"cannot reach {', '.join(connect)} (retried for the connect timeout)",
                         loc=Loc("--connect"),
                         hint="is the other node or `rehabflow router` running there, and is the "
                              "address right? rehabflow retries every 0.1-2 s for --connect-timeout "
                              "seconds (default 30)", notes=[f"zenoh: {text.strip()}"])
    return UserError(f"cannot open the zenoh session: {text.strip()}")
