"""The `rehabflow` command line: a click group (`app`) and its commands, one module per kind —
graphs (validate, blocks, draw, schema), running (run), recordings (inspect, export, repair, diff,
replay), viewing (view, report), calibrate, scan, sessions (node, router, status, tap, estop, arm),
tuning (set, get).
The commands parse arguments and print; the work is done by library functions of the engine.
"""
from . import calibrate, graphs, recordings, running, scan, sessions, tuning, viewing   # each adds its commands
from .app import cli, entry_point, main

__all__ = ["calibrate", "cli", "entry_point", "graphs", "main", "recordings", "running", "scan", "sessions", "tuning",
           "viewing"]
