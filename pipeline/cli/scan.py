"""`rehabflow scan`: the matrix scan of an electrode array (pipeline/scan/)."""
from __future__ import annotations

import sys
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
                  "sets the safety envelope; an interrupted scan resumes from its state file. "
                  "With --live each trial is a live run: a Rehastim2 (--set stimulator.port=PORT) "
                  "stimulates and a data glove measures the posture.")
@click.option("--subject", required=True, metavar="PROFILE", type=click.Path(), help="the subject profile")
@click.option("--posture", required=True, type=click.Choice(["grasp", "release"]), help="the posture to find")
@click.option("--seed", type=int, default=0, show_default=True, help="seeds the scan's choices and the hand's noise")
@click.option("--max-trials", type=int, default=60, show_default=True, help="stop after this many trials")
@click.option("--state", metavar="FILE", type=click.Path(), help="state file (default: beside the profile)")
@click.option("--restart", is_flag=True, help="discard an unfinished scan's state and start again")
@click.option("--trial-graph", type=click.Path(),
              help="the graph of one trial  [default: graphs/scan_trial.yaml; --live: graphs/scan_trial_live.yaml]")
@click.option("--live", is_flag=True, help="each trial live: the Rehastim2 stimulates, the glove measures")
@click.option("--glove", type=click.Choice(["lsl", "simulated"]), default="lsl", show_default=True,
              help="--live: the profile's glove over LSL, or the simulated hand (a rehearsal on an emulator)")
@click.option("--arm", is_flag=True,
              help="--live: stimulate each trial without asking the operator first (pads switched by other means)")
@click.option("--dry-run", is_flag=True, help="scan, but do not write the profile")
@click.option("--set", "set_args", multiple=True, metavar="ASSIGNMENT", help=SET_HELP)
def scan_command(subject, posture, seed, max_trials, state, restart, trial_graph, live, glove, arm, dry_run,
                 set_args):
    from ..scan import describe_trial, scan
    from ..scan.subject import check_profile, state_path_of
    if not live and (arm or glove != "lsl"):
        raise click.UsageError("--arm and --glove are options of a live scan (--live)")
    world = None
    if live:
        world = _live_trials(check_profile(subject), posture, trial_graph, glove, arm, seed, set_args)
    try:
        report = scan(subject, posture, seed=seed, max_trials=max_trials, graph=trial_graph or "graphs/scan_trial.yaml",
                      state=state, restart=restart, write=not dry_run, trials=world,
                      on_trial=lambda trial: click.echo(describe_trial(trial)), set_args=list(set_args))
    except (KeyboardInterrupt, click.Abort):      # click.prompt turns Ctrl-C into Abort
        kept = state or state_path_of(Path(subject), posture, "live" if live else "simulated")
        click.echo(f"interrupted: stimulation is off; the trials so far are in {kept}: run the same "
                   "command again to resume", err=True)
        raise
    click.echo(report.render())
    if not report.outcome.within:
        raise click.exceptions.Exit(1)


def _live_trials(profile, posture, trial_graph, glove, arm, seed, set_args):
    """The live world: LiveTrials, asking the operator before each trial unless --arm."""
    from ..scan.live import LIVE_TRIAL_GRAPH, LiveTrials
    if not arm and not sys.stdin.isatty():
        raise click.UsageError("a live scan asks the operator before each trial (to connect its pads and "
                               "consent): run it in a terminal, or give --arm")
    if glove == "simulated":
        click.echo("the glove is simulated: the subject's simulated hand measures the posture, whatever "
                   "the stimulation does to a real one (a rehearsal on an emulator)", err=True)
    world = LiveTrials(profile, posture, graph=trial_graph or LIVE_TRIAL_GRAPH, glove=glove, seed=seed,
                       set_args=list(set_args), warn=lambda text: click.echo(text, err=True))
    if not arm:
        world.before_trial = lambda candidate: _ask_operator(candidate, world.channel)
    return world


def _ask_operator(candidate, channel: str) -> None:
    """Before a trial: the pads to connect (no block drives the relay matrix), and the consent."""
    if candidate.is_rest:
        click.prompt("next: the hand at rest, no stimulation; Enter to measure (Ctrl-C stops the scan)",
                     default="", show_default=False, prompt_suffix=" ")
        return
    click.prompt(f"next: connect pads {' '.join(candidate.pads)} to {channel}, then Enter to stimulate at "
                 f"{candidate.current:g} mA (Ctrl-C stops the scan)", default="", show_default=False,
                 prompt_suffix=" ")
