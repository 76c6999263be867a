"""Seeing a session in rerun: a run as it happens (`rehabflow run --view / --rrd`, the
`rerun_view` block) and a recording (`rehabflow view REC.mcap`, `rehabflow export --format rrd`),
both with the layout made for the graph.

One job per module: `facts` (what a viewer knows of a graph: blocks, wires, signals, declared
views), `layout` (the panels: the graph's views or the default layout), `entities` (where each
signal is logged), `blueprint` (the layout as a rerun blueprint), `logger` (batches of samples
sent as columns), `worker` (the viewer's own thread and its bounded queue), `sinks` (a spawned
viewer, a gRPC server, an .rrd file; every server on loopback unless told otherwise),
`listener` (--view for any run), `decimate` (min/max overviews of long recordings), `convert`
(a recording streamed chunk by chunk into rerun), `webviewer` (the web viewer the rerun wheel
bundles, served on 127.0.0.1).

rerun is imported only inside the functions that use it: it costs about half a second.
"""
