"""Commands that tune a running session: set, get (the work: pipeline/transport/tuning_client.py)."""
from __future__ import annotations

import sys

import click

from ..errors import Loc, UserError
from .app import cli
from .options import observer_options, tls_options

# Commands import the engine's modules when they run, not when the CLI starts (see sessions.py).


@cli.command("set", help="Change tunable parameters of a running session: the node that owns each "
                         "block checks the value and applies it from a sample it names (printed, with "
                         "its time); the recording keeps it and replay applies it again there. "
                         "SESSION (or --session): default the newest on this machine.")
@click.argument("arguments", nargs=-1, required=True, metavar="[SESSION] BLOCK.PARAM=VALUE...")
@observer_options
@click.option("--timeout", type=float, default=5.0, show_default=True, metavar="SECONDS",
              help="how long a node may take to answer")
def set_values(arguments, session, connect, mode, timeout, tls_root_ca, tls_certificate, tls_key, tls_mtls,
               tls_no_verify_name):
    from ..transport.tuning_client import set_values as run_set
    named, assignments = split_set_arguments(arguments)
    tls = tls_options(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    run_set(assignments, one_session(named, session), connect, tls=tls, mode=mode, timeout=timeout,
            echo=lambda t, file=None: click.echo(t, err=file is sys.stderr))


@cli.command("get", help="Show the parameter values in force in a running session, read from its "
                         "nodes: every block's, one block's or one parameter's; tunable ones are marked. "
                         "With one argument: a session if one of that id runs here, else a block.")
@click.argument("arguments", nargs=-1, metavar="[SESSION] [BLOCK[.PARAM]]")
@observer_options
@click.option("--json", "as_json", is_flag=True, help="machine-readable")
def get_values(arguments, session, connect, mode, as_json, tls_root_ca, tls_certificate, tls_key, tls_mtls,
               tls_no_verify_name):
    from ..transport.tuning_client import get_values as run_get
    named, target = split_get_arguments(arguments, bool(connect))
    tls = tls_options(tls_root_ca, tls_certificate, tls_key, tls_mtls, tls_no_verify_name)
    run_get(target, one_session(named, session), connect, tls=tls, mode=mode, as_json=as_json,
            echo=lambda t, file=None: click.echo(t, err=file is sys.stderr))


def split_set_arguments(arguments) -> tuple[str | None, list[str]]:
    """(session or None, assignments): the first argument is a session id when it has no '='."""
    named = arguments[0] if "=" not in arguments[0] else None
    assignments = list(arguments[1:] if named is not None else arguments)
    for text in assignments:
        if "=" not in text:
            raise UserError(f"set {text!r}: expected BLOCK.PARAM=VALUE (only the first argument may be a "
                            "session id)", loc=Loc("set"), allowed="e.g. rehabflow set law.k1=20")
    if not assignments:
        raise UserError(f"set {named!r}: expected BLOCK.PARAM=VALUE after the session", loc=Loc("set"),
                        allowed="[SESSION] BLOCK.PARAM=VALUE …, e.g. rehabflow set law.k1=20")
    return named, assignments


def split_get_arguments(arguments, remote: bool) -> tuple[str | None, str | None]:
    """(session or None, target or None) of `get [SESSION] [BLOCK[.PARAM]]`. One argument is the
    session when a session of that id runs on this machine (never with --connect)."""
    if len(arguments) > 2:
        raise UserError(f"get: too many arguments ({' '.join(arguments)})", loc=Loc("get"),
                        allowed="[SESSION] [BLOCK[.PARAM]]")
    if len(arguments) == 2:
        return arguments[0], arguments[1]
    if not arguments:
        return None, None
    from ..transport import sessions        # (engine modules load when a command runs)
    running = {info.session for info in sessions.running()} if not remote else set()
    return (arguments[0], None) if arguments[0] in running else (None, arguments[0])


def one_session(named: str | None, option: str | None) -> str | None:
    """The session named by the argument or by --session (not two different ones)."""
    if named is not None and option is not None and named != option:
        raise UserError(f"two sessions named: {named} and --session {option}", loc=Loc("--session"))
    return named if named is not None else option
