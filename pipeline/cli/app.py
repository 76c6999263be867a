"""The `rehabflow` command group and its entry point.

Every user mistake is a `UserError`, printed as file:line:column diagnostics with exit status 1;
a failure inside a running graph names its node and block. No tracebacks for either.
"""
from __future__ import annotations

import sys

import click

from ..errors import UserError
from ..signals import Terminated


def main(argv=None) -> int:
    try:
        status = cli.main(args=argv, prog_name="rehabflow", standalone_mode=False)
        if isinstance(status, int):   # click returns the code of an Exit raised in a command
            return status
    except UserError as exc:
        click.echo(exc.render(), err=True)
        return 1
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        return 130
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        return 130
    except Terminated:
        click.echo("terminated (SIGTERM)", err=True)
        return 143
    except BrokenPipeError:
        return 0
    except Exception as exc:
        from ..runtime import RunFailure     # the engine loads only for a command that runs
        from ..runtime.pacing import Overrun
        if isinstance(exc, (RunFailure, Overrun)):
            click.echo(f"error: {exc}", err=True)
            return 1
        raise
    return 0


def entry_point():
    sys.exit(main())


@click.group(help="rehabflow: dataflow graphs of EMG, FES and PAM exoskeleton blocks.")
@click.version_option(package_name="rehabflow")
def cli():
    pass
