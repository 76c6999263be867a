"""Graph files: a graph file (and the subsystem and profile files it names) read into a
`FlatGraph`, subsystems expanded, `${name}` resolved, `--set` overrides applied.

The result is every block with its namespaced name, type and parameter values (each with the
file location it came from), and every wire between two block ports. It knows nothing of block
types beyond telling a subsystem file from a registered type; ports, widths and rates are
checked afterwards by `pipeline.validation`.

Format (see README "Graph files"):

    graph: NAME            rate: HZ            frame: SAMPLES        duration: SECONDS (optional)
    profile: FILE          (values `${name}` refers to)
    blocks:   NAME: {type: TYPE or FILE.yaml, rate: HZ, doc: TEXT, PARAM: VALUE, ...}
    wires:    - "a -> b.port -> c"
    nodes:    NODE: [block, ...]
    live:     {deadline_ms: MS, missing: hold | zeros, reconnect_s: S}
    views:    NAME: {plot: lines | points | events | text | trials, signals: [block.port, ...]}
    # a graph used as a subsystem also declares:
    params:   NAME: DEFAULT          inputs: [PORT, ...]          outputs: [PORT, ...]

Inside a subsystem file its input and output port names are used in `wires` like blocks
(Simulink's Inport/Outport). An instance's blocks are named `instance.block`.

The package, in the order a graph is read (`loader` runs the steps):

- `yamlsource`: YAML with the file, line and column of every value; `${name}` kept as Ref
- `flat`: the result, FlatGraph and its blocks, wires, endpoints and values
- `assembly`: the graph being assembled, which every step adds to; `files`: reading files
- `loader`: load_graph, and the top file's own keys (graph, rate, frame, duration)
- `toplevel`: a graph file's top-level keys, and its params, inputs and outputs
- `live`: the live: mapping
- `profile`: the profile file
- `references`: scopes and `${name}` resolution
- `subsystems`: blocks, and subsystem files expanded in place of a block
- `wires`: chains `a -> b.port -> c` into wires, each end located in its columns
- `subsystem_ports`: a subsystem's ports replaced by direct wires
- `overrides`: `--set` parsed and applied
- `nodes`: which blocks run in which node
- `views`: the panels a viewer shows, each a set of signals and a kind of plot
- `syntax`: the words of the format (top-level keys, live keys, what a name is)
"""
from .flat import UNRESOLVED, FlatBlock, FlatGraph, Value
from .loader import load_graph
from .overrides import parse_overrides
from .syntax import LIVE_KEYS, TOP_KEYS
from .yamlsource import (Ref, Template, load_file, load_text, parse_plain_scalar, parse_value_text,
                         plain_data)

__all__ = ["LIVE_KEYS", "TOP_KEYS", "UNRESOLVED", "FlatBlock", "FlatGraph", "Ref", "Template", "Value",
           "load_file", "load_graph", "load_text", "parse_overrides", "parse_plain_scalar",
           "parse_value_text", "plain_data"]
