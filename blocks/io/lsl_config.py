"""How rehabflow loads pylsl: with the most confined LSL configuration, written before liblsl
reads one.

liblsl reads its configuration (`lsl_api.cfg`) once per process, the first time anything needs
it, from the file named by `$LSLAPICFG`, else `lsl_api.cfg` in the working directory, else
`~/lsl_api/lsl_api.cfg`, else `/etc/lsl_api/lsl_api.cfg`, else its defaults (discovery by
multicast on the whole site, servers on every interface, IPv4 and IPv6). `pylsl()` below writes
CONFINED into rehabflow's cache and points `$LSLAPICFG` at it before the first `import pylsl`
of the process (pylsl loads liblsl when imported), so that no LSL call, ours or anyone's, can
run with another configuration — unless the user set `$LSLAPICFG` to a file of their own
before rehabflow started, which is then used as it is.

What confinement cannot do (measured with liblsl 1.18, ../shared/reference/stack-notes.md §7):
with this file an outlet answers discovery queries only on 127.0.0.1, but it still opens its
TCP data server and a UDP (unicast query and time-sync) socket on 0.0.0.0. An inlet opens no
listening socket. README "Lab Streaming Layer" says what that exposes on a lab network.

The file also fixes the LSL session (`SessionID`): streams of other sessions are invisible.
The configuration is per process, so every LSL block of a process must ask for the same one.
"""
from __future__ import annotations

import os
import re
import sys
from importlib.util import find_spec
from pathlib import Path

from pipeline.block import ParamError
from pipeline.errors import UserError
from pipeline.paths import cache_dir

EXTRA_HINT = "pip install 'rehabflow[lsl]'"

#: the most confined configuration liblsl 1.18 accepts; {session} is the LSL SessionID
CONFINED = """\
; written by rehabflow (blocks/io/lsl_config.py); rehabflow points LSLAPICFG here unless you
; set LSLAPICFG yourself. The most confined LSL configuration: discovery on this machine only.
; Even so, an outlet's TCP data server and one UDP socket listen on 0.0.0.0 (liblsl 1.18).
[ports]
IPv6 = disable

[multicast]
ResolveScope = machine
ListenAddress = 127.0.0.1
MachineAddresses = {{127.0.0.1}}
Interfaces = {{127.0.0.1}}
TTLOverride = 0

[lab]
KnownPeers = {{}}
SessionID = {session}

[log]
; errors only: rehabflow's blocks report lost streams themselves
level = -2
"""

DEFAULT_SESSION = "default"          # liblsl's own SessionID when none is configured
_SESSION_NAME = re.compile(r"[A-Za-z0-9_.-]{1,64}")

#: what this process configured: (session, path) once pylsl() has run
_in_effect: tuple[str, str] | None = None


def _users_own_file() -> str | None:
    """$LSLAPICFG as rehabflow found it, unless it names one of rehabflow's own files (a node
    process inherits the variable from the process that started it)."""
    named = os.environ.get("LSLAPICFG")
    if not named or Path(named).parent == cache_dir() / "lsl":
        return None
    return named


#: the user's own LSLAPICFG, read before rehabflow sets the variable
_users_file = _users_own_file()


def check_session_id(session_id: str) -> str | None:
    """Why a session_id parameter is not usable, or None."""
    if session_id and not _SESSION_NAME.fullmatch(session_id):
        return f"session_id {session_id!r} is not a session name"
    return None


def pylsl(session_id: str, block: str):
    """The pylsl module, loaded with rehabflow's confined configuration for this LSL session
    ("" = liblsl's default session), or a UserError naming what to do."""
    global _in_effect
    session = session_id or DEFAULT_SESSION
    if _users_file:
        if session_id:
            raise UserError(f"block '{block}': session_id {session_id!r} cannot apply: LSLAPICFG names "
                            f"your own LSL configuration ({_users_file})", block=block,
                            allowed="session_id: '' (then set SessionID in your file)")
    elif _in_effect is None:
        if "pylsl" in sys.modules:
            raise UserError(f"block '{block}': pylsl was imported before rehabflow could configure it, "
                            "so liblsl may run with its default configuration (discovery on the "
                            "whole site, servers on every interface)", block=block,
                            hint="import pylsl only after rehabflow's LSL blocks have opened, or "
                                 "set LSLAPICFG to your own configuration file")
        path = _write_config(session)
        # Before the import, not after: pylsl loads liblsl when imported, and liblsl reads its
        # configuration once, on first use, from whatever LSLAPICFG names at that moment.
        os.environ["LSLAPICFG"] = path
        _in_effect = (session, path)
    elif _in_effect[0] != session:
        raise UserError(f"block '{block}' asks for LSL session {session!r}, but this process already "
                        f"runs LSL in session {_in_effect[0]!r} (liblsl has one configuration per process)",
                        block=block, allowed=f"session_id: {_in_effect[0]!r} on every LSL block of a node")
    try:
        import pylsl as module   # here: only graphs with LSL blocks need it (and its liblsl)
    except ImportError:
        raise UserError(f"block '{block}' needs pylsl, which is not installed", block=block,
                        hint=EXTRA_HINT) from None
    return module


def check_installed(backend: str) -> None:
    """A live run's check, before anything opens: the lsl backend needs pylsl (looked for
    without loading liblsl)."""
    if backend == "lsl" and find_spec("pylsl") is None:
        raise ParamError("backend", "pylsl is not installed", f"{EXTRA_HINT}, or backend: simulated")


def config_in_effect() -> str:
    """Which configuration this process's LSL uses, in words (for status and errors)."""
    if _users_file:
        return f"your LSLAPICFG ({_users_file})"
    if _in_effect is None:
        return "not loaded yet"
    return (f"rehabflow's confined configuration (session {_in_effect[0]!r}, {_in_effect[1]}): "
            "streams of this machine only; set LSLAPICFG to your own file to reach other hosts")


def _write_config(session: str) -> str:
    """CONFINED for this session, in the cache (rewritten only when its text changes)."""
    folder = cache_dir() / "lsl"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"lsl_api-{session}.cfg"
    text = CONFINED.format(session=session)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        temporary = path.with_suffix(f".{os.getpid()}.tmp")
        temporary.write_text(text, encoding="utf-8")
        temporary.replace(path)        # another process may read it meanwhile: never half a file
    return str(path)
