"""The layout of a rehabflow recording: the names, encodings and versions every file carries.

A recording (format RECORDING_FORMAT) is an MCAP file:

- profile "rehabflow"; one schema "rehabflow.Frame" (encoding "rehabflow-frame-layout", its
  data the JSON description of the frame header in pipeline/frames.py, FRAME_LAYOUT below);
- one channel per signal, topic `rehabflow/<session>/<block>/<port>`, message encoding
  "rehabflow-frame": every message is one frame's bytes exactly as pipeline.frames.encode gives
  them (as sent on the wire). Channel metadata: block, port, rate, width, dtype. Message
  log_time = wall clock (ns since the epoch), publish_time = sample clock (ns since sample 0),
  sequence = the frame's sequence number (low 32 bits);
- a channel `rehabflow/<session>/@events` (JSON messages): what the I/O blocks reported — limit
  hits, arming, device errors — each with its block and sample; a live run's frame timing per node
  on `@timing/<node>` (frames) and its devices' state on `@devices/<node>` (JSON);
- a channel `rehabflow/<session>/@params/changes` (JSON messages): parameter changes, each with
  the sample index at which it took effect;
- metadata "rehabflow.recording" (format version, session id, graph, start time, host,
  run options, seeds, versions of the project, numpy, scipy, numba, llvmlite, python),
  "rehabflow.blocks" (a hash of each block type's code), "rehabflow.parameters" (every block's
  resolved parameters), and "rehabflow.end" (samples run, how the run ended);
- attachments: every graph, subsystem and profile file as written (names relative to their
  common folder; "rehabflow.recording" says which is the graph and which the profile) and
  "resolved.yaml", the graph after expansion and ${} resolution.

Chunks are zstd-compressed: EMG-like signals compress little with either codec, but the slow
and piecewise-constant signals most graphs carry (α, intent, commands, trial phase) compress
many times better with zstd than with lz4, at a write cost that stays small next to the graph.
The recorder closes its chunk at least every `flush_seconds` (0.5 s) of wall time, so a
recorder killed with SIGKILL loses at most that much; `load` reads such a file (warning what it
recovered) and `repair` rewrites it whole, with an index.
"""
from __future__ import annotations

import functools
import platform
from importlib import metadata as importlib_metadata

from ..frames import FORMAT_VERSION, HEADER_SIZE

RECORDING_FORMAT = 1
PROFILE = "rehabflow"
SCHEMA_NAME = "rehabflow.Frame"
SCHEMA_ENCODING = "rehabflow-frame-layout"
MESSAGE_ENCODING = "rehabflow-frame"
PARAMS_TOPIC = "@params/changes"
EVENTS_TOPIC = "@events"          # JSON: what I/O blocks reported (limit hits, arming, device errors)
DEVICES_TOPIC = "@devices/"       # JSON: a live node's devices' state when it changed
FRAME_LAYOUT = {
    "header_bytes": HEADER_SIZE, "byte_order": "little", "frame_format": FORMAT_VERSION,
    "fields": [["magic", "4s", "RFfr"], ["version", "u16"], ["flags", "u16"], ["seq", "u64"],
               ["first_sample", "i64"], ["count", "u32"], ["width", "u32"], ["rate_hz", "f64"],
               ["dtype", "u8", {"1": "float64", "2": "int64", "3": "bool"}], ["reserved", "7x"]],
    "payload": "count × width samples of dtype, C order",
}


@functools.lru_cache(maxsize=1)
def versions() -> dict:
    """The versions of python and of the packages a recording's numbers depend on."""
    out = {"python": platform.python_version()}
    for dist in ("rehabflow", "numpy", "scipy", "numba", "llvmlite", "mcap"):
        try:
            out[dist] = importlib_metadata.version(dist)
        except importlib_metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out
