"""Commands about recordings: inspect, export (npz, csv, foxglove, rrd), repair, diff, replay."""
from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import UserError
from .app import cli
from .options import SET_HELP, load_recording, parse_speed

# Commands import the engine's modules when they run, not when the CLI starts: `rehabflow
# --help`, `status` or `tap` need neither numpy, numba nor mcap.


@cli.command(help="Summarise a recording: duration, channels, metadata, the graph.")
@click.argument("recording", type=click.Path())
@click.option("--no-graph", is_flag=True, help="do not print the graph file")
def inspect(recording, no_graph):
    rec = load_recording(recording)
    info = rec.info
    state = "truncated" if rec.truncated else rec.metadata.get("rehabflow.end", {}).get("outcome", "complete")
    click.echo(f"{rec.path}  (rehabflow recording, format {info.get('format')}, {state})")
    click.echo(f"graph: {rec.graph_name} ({info.get('graph_file')}), session {rec.session}, "
               f"started {info.get('start_time')} on {info.get('host')}")
    click.echo(f"duration: {rec.duration:.3f} s of sample clock at base rate {rec.base_rate:g} Hz; "
               f"{len(rec.signals)} channels, {rec.messages} messages, {rec.chunks} chunks")
    opts = rec.run_options
    shown = {k: v for k, v in opts.items() if v not in (None, [], "") and k != "argv"}
    click.echo(f"run options: {json.dumps(shown)}")
    if info.get("profile_file"):
        click.echo(f"profile: {info['profile_file']}")
    seeds = json.loads(info.get("seeds") or "{}")
    if seeds:
        click.echo("seeds: " + ", ".join(f"{k}={v}" for k, v in seeds.items()))
    vers = json.loads(info.get("versions") or "{}")
    click.echo("versions: " + ", ".join(f"{k} {v}" for k, v in vers.items()))
    if rec.changes:
        click.echo(f"parameter changes: {len(rec.changes)}")
        for c in rec.changes:
            click.echo(f"  {c.sample / rec.base_rate:.3f} s (sample {c.sample}): {c.block}.{c.param} = {c.value!r}")
    click.echo(f"{'channel':<28} {'rate Hz':>9} {'width':>5} {'dtype':>7} {'samples':>9} {'frames':>7} {'gaps':>5}")
    for name, sig in rec.signals.items():
        click.echo(f"{name:<28} {sig.rate:>9g} {sig.width:>5} {sig.dtype:>7} {len(sig.index):>9} "
                   f"{sig.frames:>7} {len(sig.gaps):>5}")
    graph_file = info.get("graph_file")
    if not no_graph and graph_file in rec.attachments:
        click.echo(f"\n--- {graph_file} ---")
        click.echo(rec.attachments[graph_file].decode().rstrip())


@cli.command(help="Export a recording's signals as .npz or CSV files, as an MCAP file of channels "
                   "Foxglove and other MCAP viewers plot (foxglove), or as a rerun file (rrd).")
@click.argument("recording", type=click.Path())
@click.option("--format", "fmt", type=click.Choice(["npz", "csv", "foxglove", "rrd"]), default="npz",
              show_default=True)
@click.option("--tap", "taps", multiple=True, metavar="BLOCK.PORT", help="only these signals")
@click.option("-o", "--output", type=click.Path(), help="output file (npz, foxglove, rrd) or folder (csv)")
@click.option("--max-rate", type=float, metavar="HZ", help="foxglove: at most this many samples per second per signal")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar")
def export(recording, fmt, taps, output, max_rate, quiet):
    from ..recording.export import default_output, selected, write_csv, write_npz
    if fmt in ("foxglove", "rrd"):
        _export_streamed(recording, fmt, taps, output, max_rate, quiet)
        return
    rec = load_recording(recording)
    names = selected(rec, taps)
    out = Path(output) if output else default_output(recording, fmt)
    if out.exists() and fmt == "npz":
        raise UserError(f"{out} exists; choose another name with -o")
    if fmt == "npz":
        write_npz(rec, out, names)
        click.echo(f"wrote {len(names)} signals to {out}")
        return
    write_csv(rec, out, names)
    click.echo(f"wrote {len(names)} CSV files to {out}/")


def _export_streamed(recording, fmt, taps, output, max_rate, quiet):
    """export --format foxglove / rrd: the recording read chunk by chunk, never whole."""
    from ..progress import progress_bar
    stem = Path(recording).with_suffix("")
    out = Path(output) if output else Path(f"{stem}-foxglove.mcap" if fmt == "foxglove" else f"{stem}.rrd")
    with progress_bar(f"exporting {Path(recording).name}", quiet) as advance:
        if fmt == "foxglove":
            from ..recording.foxglove import export_foxglove
            messages, scan = export_foxglove(recording, out, taps, max_rate=max_rate, progress=advance)
            warning = f"{recording}: {scan.describe()}; exported as far as it goes" if scan.damaged else ""
            what = f"{messages} JSON messages (one per sample)"
        else:
            if taps or max_rate:
                raise UserError("--format rrd writes the recording's layout; --tap and --max-rate are for "
                                "the other formats", hint="rehabflow view REC.mcap --rrd FILE --from S --to S")
            from ..view.convert import convert
            from ..view.sinks import Targets
            done = convert(recording, Targets(rrd=out), full=True, progress=advance)
            done.close()
            warning = done.warning
            what = f"{len(done.layout.signals())} signals in {len(done.layout.panels)} panels"
    if warning:
        click.echo(f"warning: {warning}", err=True)
    click.echo(f"wrote {what} to {out}")


@cli.command(help="Rewrite a recording cut short by a crash, whole and with an index.")
@click.argument("recording", type=click.Path())
@click.option("-o", "--output", type=click.Path(), help="output file (default: NAME-repaired.mcap)")
def repair(recording, output):
    from ..recording.repair import repair as repair_file
    out, rec = repair_file(recording, output)
    what = rec.recovered or "the file was complete"
    click.echo(f"{recording}: {what}")
    click.echo(f"wrote {out} ({len(rec.signals)} channels, {rec.duration:.3f} s)")


@cli.command(help="Compare two recordings channel by channel and trace where they diverge.")
@click.argument("a", type=click.Path())
@click.argument("b", type=click.Path())
@click.option("--tolerance", type=float, default=0.0, show_default=True, help="absolute tolerance")
def diff(a, b, tolerance):
    from ..recording.diff import diff as diff_recordings
    ra, rb = load_recording(a), load_recording(b)
    rows, origin = diff_recordings(ra, rb, tolerance)
    same = sum(r.status == "same" for r in rows)
    for r in rows:
        if r.status == "same":
            continue
        if r.status == "differs":
            click.echo(f"{r.name:<28} differs from sample {r.first_sample} (t = {r.first_time:.4f} s), "
                       f"{r.count} samples, max |Δ| {r.max_abs:.6g}")
        else:
            click.echo(f"{r.name:<28} {r.status}")
    click.echo(f"{same} of {len(rows)} channels agree" + ("" if tolerance == 0 else f" within {tolerance:g}"))
    if origin:
        block = origin.rsplit(".", 1)[0]
        click.echo(f"divergence starts in block {block} (at {origin}: the earliest and furthest "
                   "upstream difference)")
        raise click.exceptions.Exit(1)


@cli.command(help="Re-run a recording's source signals through its graph, or an edited GRAPH.")
@click.argument("recording", type=click.Path())
@click.argument("graph", required=False, type=click.Path())
@click.option("--map", "maps", multiple=True, metavar="RECORDED.PORT=BLOCK.PORT",
              help="feed a recorded signal into this block output (repeatable)")
@click.option("--speed", metavar="X|max", default="max", show_default=True, help="pacing, times real time")
@click.option("--set", "set_args", multiple=True, metavar="ASSIGNMENT", help=SET_HELP)
@click.option("--record", is_flag=False, flag_value="auto", default=None, metavar="[OUT.mcap]",
              help="record the replay too")
@click.option("--frame", type=int, metavar="N",
              help="samples per frame (default: the recorded one; at --speed max on one node, 0.5 s)")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar")
def replay(recording, graph, maps, speed, set_args, record, frame, quiet):
    from ..progress import SampleProgress, progress_bar
    from ..recording.writer import default_path
    from ..replay import plan_replay, replay_run_info, run_replay
    pace = parse_speed(speed)
    rec = load_recording(recording)
    plan = plan_replay(rec, graph, maps, set_args)
    model = plan.model
    if frame is not None and frame < 1:
        raise UserError(f"--frame must be ≥ 1, got {frame}")
    for block, ports in plan.substituted.items():
        click.echo(f"source {block}: " + ", ".join(f"{p} <- {n}" for p, n in ports.items()))
    if plan.recovered_samples is not None:
        click.echo(f"the recording ends at sample {plan.samples} ({plan.samples / model.base_rate:g} s of "
                   "sample clock): replaying what was recovered")
    path = None
    if record is not None:
        path = default_path(model.name) if record == "auto" else Path(record)
    with progress_bar(f"replaying {Path(recording).name}", quiet, total=plan.samples) as advance:
        outcome = run_replay(plan, rec, speed=pace, frame=frame, record_to=path,
                             run_info=replay_run_info(recording, rec, graph, maps, set_args, speed),
                             listeners=[SampleProgress(advance)])
    result = outcome.run
    sim = result.samples / model.base_rate
    click.echo(f"replayed {result.samples} samples ({sim:g} s) through {plan.graph_label} in "
               f"{result.seconds:.3f} s = {sim / max(result.seconds, 1e-9):,.0f}× real time")
    for name in outcome.differing:
        click.echo(f"  {name}: differs from the recording")
    click.echo(f"{len(outcome.compared) - len(outcome.differing)} of {len(outcome.compared)} recorded channels "
               "reproduced bit for bit")
    if outcome.recorded_to:
        click.echo(f"recorded the replay to {outcome.recorded_to}")
