"""`rehabflow calibrate`: EMG_0 and EMG_Max of eq. 17 into a subject profile."""
from __future__ import annotations

import click

from .app import cli
from .options import SET_HELP

# Commands import the engine's modules when they run, not when the CLI starts: `rehabflow
# --help`, `status` or `tap` need neither numpy, numba nor mcap.


@cli.command(short_help="Measure EMG_0 and EMG_Max into a subject profile (eq. 17).",
             help="Calibrate α (eq. 17): measure the EMG envelope at rest and in maximum "
                  "contraction with GRAPH, and write EMG_0 and EMG_Max (emg_rest, emg_max) into "
                  "the subject profile. Without --rest/--max the graph's synthetic subject "
                  "performs the two phases. Both phases can come from one recording: "
                  "--rest FILE --rest-range 0:5 --max FILE --max-range 12:18.")
@click.argument("graph", type=click.Path())
@click.option("--subject", required=True, metavar="PROFILE", type=click.Path(),
              help="the subject profile to calibrate (also the graph's profile)")
@click.option("--rest", metavar="FILE",
              help="recording of the rest phase (.npz, .npy, .csv, .edf, .bdf, .xdf, .h5, .mcap)")
@click.option("--max", "maximum", metavar="FILE", help="recording of the maximum-contraction phase")
@click.option("--rest-range", metavar="START:END", help="the seconds of the --rest recording to use (e.g. 0:5)")
@click.option("--max-range", metavar="START:END", help="the seconds of the --max recording to use (e.g. 12:18)")
@click.option("--channel", metavar="NAME|INDEX", help="the EMG channel in the recordings: a name or a "
              "1-based index (several: separated by commas)")
@click.option("--stream", metavar="NAME", help="the XDF stream (name or type) or OpenSignals device in the "
              "recordings, when a file holds several")
@click.option("--fs", type=float, metavar="HZ", help="sample rate of .npy/.csv recordings")
@click.option("--resample", is_flag=True, help="resample recordings to the graph's EMG rate")
@click.option("--signal", metavar="BLOCK.PORT", help="the EMG signal in an .mcap recording")
@click.option("--seconds", type=float, default=5.0, show_default=True, help="length of each simulated phase")
@click.option("--settle", type=float, default=1.0, show_default=True, help="seconds discarded at the start of each phase")
@click.option("--min-ratio", type=float, default=3.0, show_default=True, help="refuse unless EMG_Max ≥ ratio × EMG_0")
@click.option("--with-stim", is_flag=True, help="keep the graph's stimulation on while measuring")
@click.option("--noise", is_flag=True, help="also write emg_noise: α's noise in maximum contraction, "
              "sd(EMG_f) / (EMG_Max − EMG_0), which sizes intent_threshold's release band")
@click.option("--dry-run", is_flag=True, help="show the measurement; do not write the profile")
@click.option("--set", "set_args", multiple=True, metavar="ASSIGNMENT", help=SET_HELP)
@click.option("-q", "--quiet", is_flag=True, help="no progress bar")
def calibrate(graph, subject, rest, maximum, rest_range, max_range, channel, stream, fs, resample, signal,
              seconds, settle, min_ratio, with_stim, noise, dry_run, set_args, quiet):
    from ..calibration import calibrate as measure, parse_channel, parse_range
    from ..progress import progress_bar
    with progress_bar("calibrating (rest, then maximum)", quiet, total=None) as advance:
        result = measure(graph, subject, rest=rest, maximum=maximum, fs=fs, resample=resample,
                         signal=signal, seconds=seconds, settle=settle, min_ratio=min_ratio,
                         with_stim=with_stim, write=not dry_run, set_args=list(set_args),
                         channel=parse_channel(channel) if channel else None, stream=stream,
                         rest_range=parse_range(rest_range, "--rest-range") if rest_range else None,
                         max_range=parse_range(max_range, "--max-range") if max_range else None,
                         noise=noise, progress=advance)
    click.echo(result.render())
