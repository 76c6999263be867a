"""The words of a graph file: its top-level keys, the keys of `live:`, what a name may be, and
how a block whose type is another graph file (a subsystem) is recognised."""
import re

TOP_KEYS = ("graph", "rate", "frame", "duration", "profile", "doc", "blocks", "wires", "nodes",
            "params", "inputs", "outputs", "live", "views")
#: live: how a run paced by the wall clock treats an input that is late (pipeline/transport)
LIVE_KEYS = ("deadline_ms", "missing", "reconnect_s", "overrun", "priority")
#: views: the keys of one view, and the kinds of plot a view can be (pipeline/graph/views.py)
VIEW_KEYS = ("plot", "signals", "threshold", "window")
PLOT_KINDS = ("lines", "points", "events", "text", "trials")
#: a block, node, port or parameter name
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")
#: a block type ending so names a graph file: the block is an instance of that subsystem
SUBSYSTEM_SUFFIXES = (".yaml", ".yml")
