"""What several commands share: option groups, parsing --speed and TLS options, printing values,
loading a recording with its warnings shown."""
from __future__ import annotations

import warnings

import click

from ..errors import UserError

# Commands import the engine's modules when they run, not when the CLI starts: `rehabflow
# --help`, `status` or `tap` need neither numpy, numba nor mcap.

SET_HELP = ("NAME=VALUE sets a ${NAME} variable; BLOCK.PARAM=VALUE overrides a block parameter "
            "(repeatable; VALUE is YAML: 3, 0.5, [1, 2], text)")



def graph_options(f):
    f = click.option("--profile", metavar="FILE", help="subject profile (overrides the graph's profile:)")(f)
    f = click.option("--set", "set_args", multiple=True, metavar="ASSIGNMENT", help=SET_HELP)(f)
    return f



def parse_speed(text) -> float | None:
    """--speed: "max" (or nothing) = as fast as possible, else a positive multiple of real time."""
    if text is None or str(text).lower() == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0:
        raise UserError(f"--speed {text}: expected a positive number or 'max'", allowed="max, 1, 0.5, 10, …")
    return value


def format_values(x) -> str:
    import numpy as np
    arr = np.atleast_1d(x)
    text = ", ".join(f"{v:.6g}" for v in arr[:8]) + (", …" if arr.size > 8 else "")
    return text if arr.size == 1 else f"[{text}]"



def load_recording(path):
    from ..recording import load
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = load(path)
    for w in caught:
        click.echo(f"warning: {w.message}", err=True)
    return rec



def zenoh_options(f):
    f = click.option("--tls-no-verify-name", is_flag=True,
                     help="accept a certificate that does not name the host (tests with IP endpoints)")(f)
    f = click.option("--tls-mtls", is_flag=True, help="require client certificates (mutual TLS)")(f)
    f = click.option("--tls-key", metavar="PEM", help="this side's private key")(f)
    f = click.option("--tls-certificate", metavar="PEM", help="this side's certificate")(f)
    f = click.option("--tls-root-ca", metavar="PEM", help="CA certificate for tls/ endpoints")(f)
    return f


def tls_options(root_ca, certificate, key, mtls, no_verify):
    if not (root_ca or certificate or key):
        return None
    from ..transport.config import TlsOptions
    if not root_ca:
        raise UserError("TLS needs --tls-root-ca (the CA that signed the certificates)", loc=None)
    return TlsOptions(root_ca, certificate, key, mtls, not no_verify)



def observer_options(f):
    f = zenoh_options(f)
    f = click.option("--mode", type=click.Choice(["peer", "client"]), default="peer", show_default=True)(f)
    f = click.option("--connect", multiple=True, metavar="ENDPOINT",
                     help="a node or router of a session elsewhere (then --session is needed)")(f)
    f = click.option("--session", metavar="ID", help="which session (default: the newest on this machine)")(f)
    return f

