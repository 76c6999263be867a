"""Commands about graphs and the block library: validate, blocks, blocks show, draw, schema."""
from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import UserError
from .app import cli
from .options import graph_options

# Commands import the engine's modules when they run, not when the CLI starts: `rehabflow
# --help`, `status` or `tap` need neither numpy, numba nor mcap.


@cli.command(help="Check graph files; print 'ok' or every error found.")
@click.argument("graphs", nargs=-1, required=True, type=click.Path())
@graph_options
@click.option("--live", is_flag=True, help="also the rules of a live run (a stimulator's port and envelope, "
              "its frame), without opening any device")
@click.option("--frame", type=click.IntRange(min=1), help="the frame the run will use (samples; default the file's)")
def validate(graphs, set_args, profile, live, frame):
    from ..validation import check_live, load_model
    failed = 0
    for graph in graphs:
        try:
            model = load_model(graph, set_args=list(set_args), profile=profile, frame=frame)
            if live:
                check_live(model.blocks.values(), model.frame)
        except UserError as exc:
            click.echo(exc.render(), err=True)
            failed += 1
            continue
        nodes = ", ".join(f"{n} ({len(b)})" for n, b in model.nodes.items())
        click.echo(f"ok: {graph}: {len(model.blocks)} blocks, {len(model.connections)} wires, "
                   f"{model.base_rate:g} Hz, frame {model.frame}; nodes: {nodes}" + ("; live: ok" if live else ""))
    if failed:
        raise click.exceptions.Exit(1)



@cli.group(invoke_without_command=True, help="List block types by domain; 'blocks show TYPE' documents one.")
@click.option("--domain", help="only this domain")
@click.pass_context
def blocks(ctx, domain):
    if ctx.invoked_subcommand is not None:
        return
    from ..registry import by_domain
    groups = by_domain()
    if domain and domain not in groups:
        from ..errors import did_you_mean, one_of
        raise UserError(f"unknown domain '{domain}'", allowed=one_of(groups), hint=did_you_mean(domain, groups))
    for name, classes in groups.items():
        if domain and name != domain:
            continue
        click.echo(f"{name}:")
        for cls in classes:
            click.echo(f"  {cls.type:<22} {cls.summary()}")


@blocks.command("show", help="Print one block type's documentation.")
@click.argument("type_name", metavar="TYPE")
def blocks_show(type_name):
    from ..block.docs import render_documentation
    from ..registry import block_types
    types = block_types()
    if type_name not in types:
        from ..errors import did_you_mean, one_of
        raise UserError(f"unknown block type '{type_name}'", allowed=one_of(types),
                        hint=did_you_mean(type_name, types))
    click.echo(render_documentation(types[type_name]))


@cli.command(help="Draw a graph as a picture like the paper's block diagrams (SVG or PNG): blocks with "
                   "their ports, wires, subsystems (--expand to open them), rates by colour, nodes as "
                   "bands, zenoh hops dashed, algebraic loops and errors in red.")
@click.argument("graph", type=click.Path())
@click.option("-o", "--output", required=True, type=click.Path(), metavar="FILE.svg|FILE.png")
@click.option("--expand", multiple=True, metavar="INSTANCE|all", help="draw this subsystem instance opened (repeatable)")
@graph_options
def draw(graph, output, expand, set_args, profile):
    from ..draw import draw as draw_graph
    diagram = draw_graph(graph, output, expand=expand, set_args=set_args, profile=profile)
    click.echo(f"drew {diagram.name} to {output}" + (f" with {len(diagram.errors)} error(s) highlighted"
                                                    if diagram.errors else ""))
    if diagram.errors:
        raise UserError(diagram.errors)


@cli.command(help="Print the JSON Schema of graph files (for editor completion).")
@click.option("-o", "--output", type=click.Path(), help="write to this file instead of stdout")
def schema(output):
    from ..schema import graph_schema
    text = json.dumps(graph_schema(), indent=2)
    if output:
        Path(output).write_text(text + "\n", encoding="utf-8")
    else:
        click.echo(text)
