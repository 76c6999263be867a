"""The `rehabflow` command line: a click group (`app`) and its commands, one module per kind —
graphs (validate, blocks, schema), running (run), recordings (inspect, export, repair, diff,
replay), calibrate, sessions (node, router, status, tap). The commands parse arguments and print;
the work is done by library functions of the engine.
"""
from . import calibrate, emulate, graphs, recordings, running, sessions   # each adds its commands to the group
from .app import cli, entry_point, main

__all__ = ["calibrate", "cli", "emulate", "entry_point", "graphs", "main", "recordings", "running", "sessions"]
