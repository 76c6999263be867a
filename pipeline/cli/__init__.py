"""The `rehabflow` command line: a click group (`app`) and its commands, one module per kind —
graphs (validate, blocks, draw, schema), running (run), recordings (inspect, export, repair, diff,
replay), viewing (view, report), calibrate, scan, emulate (rehastim2), sessions (node, router,
status, tap, estop, arm), tuning (set, get).
The commands parse arguments and print; the work is done by library functions of the engine.
"""
from . import calibrate, emulate, graphs, recordings, running, scan, sessions, tuning, viewing   # each adds its commands
from .app import cli, entry_point, main

__all__ = ["calibrate", "cli", "emulate", "entry_point", "graphs", "main", "recordings", "running", "scan",
           "sessions", "tuning", "viewing"]
