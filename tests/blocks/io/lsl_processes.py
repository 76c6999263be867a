"""The programs the LSL tests run inside their network namespace (tests/netns.py), as
`python -m tests.blocks.io.lsl_processes outlet|inlet|run ...` from the project root:

- outlet: a real LSL outlet (another lab tool) pushing known samples at its nominal rate (or
  faster or slower, --speed), saved beforehand to --record so the test can compare; channel 0
  is the sample's index in the stream, the others seeded random values of the stream's format.
  After --samples it exits (--end exit, its TCP connection closes) or stops pushing (stall).
- inlet: a real LSL inlet (a recorder) that saves what it receives and the stream's description.
- run: a graph run to its end; saves every signal and the I/O blocks' status().

Every one loads pylsl through blocks.io.lsl_config, with rehabflow's confined configuration.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from blocks.io import lsl_config

#: after its last sample an outlet lets liblsl deliver what it still queues (see lsl_out.LINGER_S)
LINGER_S = 0.5
DTYPES = {"float32": np.float32, "double64": np.float64, "int32": np.int32, "int16": np.int16}


def stream_samples(count: int, channels: int, fmt: str, seed: int) -> np.ndarray:
    """The samples an outlet pushes: channel 0 = index, the others seeded random values."""
    rng = np.random.default_rng(seed)
    dtype = DTYPES[fmt]
    if fmt in ("float32", "double64"):
        data = rng.standard_normal((count, channels)).astype(dtype)
    else:
        info = np.iinfo(dtype)
        data = rng.integers(info.min, info.max, size=(count, channels), endpoint=True, dtype=dtype)
    data[:, 0] = np.arange(count) % (2 ** 15)      # exact in every format used here
    return data


def outlet(args) -> None:
    pylsl = lsl_config.pylsl(args.session_id, "test outlet")
    count = args.samples or int(args.rate * 120)
    data = stream_samples(count, args.channels, args.format, args.seed)
    np.save(args.record, data)
    info = pylsl.StreamInfo(args.name, args.type, args.channels, args.rate, args.format, args.source_id)
    if args.labels:
        info.set_channel_labels(args.labels.split(","))
    stream = pylsl.StreamOutlet(info)
    print("ready", stream.get_info().session_id(), flush=True)
    if args.wait_for_consumer:
        stream.wait_for_consumers(30.0)
    period = args.chunk / (args.rate * args.speed)
    start = time.monotonic()
    for i, first in enumerate(range(0, count, args.chunk)):
        delay = start + i * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        stream.push_chunk(data[first:first + args.chunk])
    time.sleep(LINGER_S)
    print("pushed", count, flush=True)
    if args.end == "stall":
        time.sleep(3600)
    os._exit(0)


def inlet(args) -> None:
    pylsl = lsl_config.pylsl(args.session_id, "test inlet")
    found = pylsl.resolve_byprop("name", args.name, timeout=args.timeout)
    if not found:
        sys.exit(f"inlet: no stream named {args.name!r}")
    stream = pylsl.StreamInlet(found[0], recover=False)
    info = stream.info(timeout=args.timeout)
    stream.open_stream(timeout=args.timeout)
    print("ready", flush=True)
    parts, stamps, got = [], [], 0
    end = time.monotonic() + args.timeout
    while got < args.samples and time.monotonic() < end:
        try:
            samples, times = stream.pull_chunk(timeout=0.2, max_samples=4096, as_numpy=True)
        except pylsl.util.LostError:
            break
        parts.append(samples.copy())
        stamps.append(np.asarray(times))
        got += len(times)
    acquisition = info.desc().child("acquisition")
    meta = {"name": info.name(), "type": info.type(), "source_id": info.source_id(),
            "rate": info.nominal_srate(), "channels": info.channel_count(),
            "format": info.channel_format(), "labels": info.get_channel_labels(),
            "units": info.get_channel_units(),
            "manufacturer": acquisition.child_value("manufacturer"),
            "block": acquisition.child_value("block")}
    np.savez(args.out, samples=np.concatenate(parts) if parts else np.zeros((0, info.channel_count())),
             timestamps=np.concatenate(stamps) if stamps else np.zeros(0), meta=json.dumps(meta))


def run(args) -> None:
    from pipeline.runtime import Session      # here: the outlet and inlet need no engine
    from pipeline.runtime.pacing import LiveOptions
    from pipeline.validation import load_model
    session = Session(load_model(args.graph))
    result = session.run(args.samples, live=LiveOptions(speed=args.speed) if args.speed else None)
    status = {name: state for node in session.nodes.values() for name, state in node.io_status().items()}
    np.savez(args.out, **result.signals)
    with open(args.status, "w", encoding="utf-8") as file:
        json.dump({"blocks": status, "LSLAPICFG": os.environ.get("LSLAPICFG"),
                   "config": lsl_config.config_in_effect()}, file)


def main() -> None:
    parser = argparse.ArgumentParser(prog="lsl_processes")
    sub = parser.add_subparsers(dest="program", required=True)
    out = sub.add_parser("outlet")
    out.add_argument("--name", required=True)
    out.add_argument("--type", default="EMG")
    out.add_argument("--rate", type=float, default=1000.0)
    out.add_argument("--channels", type=int, default=3)
    out.add_argument("--format", default="float32", choices=sorted(DTYPES))
    out.add_argument("--source-id", default="")
    out.add_argument("--labels", default="")
    out.add_argument("--samples", type=int, default=0, help="0: push for two minutes")
    out.add_argument("--chunk", type=int, default=10)
    out.add_argument("--speed", type=float, default=1.0, help="pushing rate / nominal rate")
    out.add_argument("--seed", type=int, default=0)
    out.add_argument("--end", default="exit", choices=("exit", "stall"))
    out.add_argument("--wait-for-consumer", action="store_true")
    out.add_argument("--record", required=True)
    inl = sub.add_parser("inlet")
    inl.add_argument("--name", required=True)
    inl.add_argument("--samples", type=int, required=True)
    inl.add_argument("--timeout", type=float, default=60.0)
    inl.add_argument("--out", required=True)
    graph = sub.add_parser("run")
    graph.add_argument("graph")
    graph.add_argument("--samples", type=int, required=True)
    graph.add_argument("--speed", type=float, default=None)
    graph.add_argument("--out", required=True)
    graph.add_argument("--status", required=True)
    for program in (out, inl):
        program.add_argument("--session-id", default="")
    args = parser.parse_args()
    {"outlet": outlet, "inlet": inlet, "run": run}[args.program](args)


if __name__ == "__main__":
    main()
