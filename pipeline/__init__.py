"""rehabflow's engine. Its library API, for notebooks and scripts (README "The library API"
shows each in use, and tests/engine/test_api_examples.py runs those examples):

    load_graph(path, set_args=(), profile=None) -> FlatGraph   a graph file read: ${} resolved,
                                                                subsystems expanded, not checked
    validate(flat) -> Model                                     every rule checked (a UserError
                                                                lists every problem)
    load_model(path, set_args=(), profile=None, frame=None)     both at once
    run(graph or model, duration=, taps=, save=, record=, …)    what `rehabflow run` does:
        -> RunReport                                            .result.signals["block.port"]
    load_recording(path) -> Recording                           a mapping "block.port" -> Signal
    replay_recording(path, graph=None, …) -> ReplayResult       a recording's sources through a
                                                                graph, compared with the recording

The engine's folders, in the order a graph goes through them: graph/ (parsed), validation.py
(checked into a Model), compiler/ (one numba kernel per node), runtime/ (run in one process),
transport/ (nodes over zenoh), recording/ (MCAP files written and read), replay.py; runner.py
is what `rehabflow run` does, cli/ the command line. block/ is the contract every block type in
blocks/ follows. Each layer imports only those below it (tests/engine/test_layers.py).

The names above are imported when first used, so `import pipeline` stays cheap (the command
line imports the package for every command, most of which need no numba).
"""
import importlib

_API = {
    "load_graph": ("pipeline.graph", "load_graph"),
    "validate": ("pipeline.validation", "validate"),
    "load_model": ("pipeline.validation", "load_model"),
    "run": ("pipeline.runner", "run"),
    "load_recording": ("pipeline.recording", "load"),
    "replay_recording": ("pipeline.replay", "replay"),   # (pipeline.replay is the module)
}

__all__ = list(_API)


def __getattr__(name: str):
    if name not in _API:
        raise AttributeError(f"module 'pipeline' has no attribute {name!r}")
    module, attribute = _API[name]
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value
