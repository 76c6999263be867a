"""`rehabflow scan`: the matrix scan of an electrode array (pipeline/scan/)."""
from __future__ import annotations

from pathlib import Path

import click

from .app import cli
from .options import SET_HELP

# Commands import the engine's modules when they run, not when the CLI starts: `rehabflow
# --help`, `status` or `tap` need neither numpy, numba nor mcap.


@cli.command("scan", short_help="The matrix scan: pads and amplitude for a posture (eq. 15).",
             help="The matrix scan (paper section 3.1, eq. 15): find the pads and the amplitude "
                  "that give the grasp or release posture in few stimulation trials, on the "
                  "subject's simulated hand, and write them into the profile "
                  "(scan_<posture>_pads, scan_<posture>_current). The profile's scan: section "
                  "sets the safety envelope; an interrupted scan resumes from its state file.")
@click.option("--subject", required=True, metavar="PROFILE", type=click.Path(), help="the subject profile")
@click.option("--posture", required=True, type=click.Choice(["grasp", "release"]), help="the posture to find")
@click.option("--seed", type=int, default=0, show_default=True, help="seeds the scan's choices and the hand's noise")
@click.option("--max-trials", type=int, default=60, show_default=True, help="stop after this many trials")
@click.option("--state", metavar="FILE", type=click.Path(), help="state file (default: beside the profile)")
@click.option("--restart", is_flag=True, help="discard an unfinished scan's state and start again")
@click.option("--trial-graph", default="graphs/scan_trial.yaml", show_default=True, type=click.Path(),
              help="the graph of one simulated trial")
@click.option("--dry-run", is_flag=True, help="scan, but do not write the profile")
@click.option("--set", "set_args", multiple=True, metavar="ASSIGNMENT", help=SET_HELP)
def scan_command(subject, posture, seed, max_trials, state, restart, trial_graph, dry_run, set_args):
    from ..scan import describe_trial, scan
    from ..scan.subject import state_path_of
    try:
        report = scan(subject, posture, seed=seed, max_trials=max_trials, graph=trial_graph, state=state,
                      restart=restart, write=not dry_run, on_trial=lambda trial: click.echo(describe_trial(trial)),
                      set_args=list(set_args))
    except KeyboardInterrupt:
        kept = state or state_path_of(Path(subject), posture)
        click.echo(f"interrupted: stimulation is off; the trials so far are in {kept}: run the same "
                   "command again to resume", err=True)
        raise
    click.echo(report.render())
    if not report.outcome.within:
        raise click.exceptions.Exit(1)
