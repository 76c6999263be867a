"""Viewing benchmark (issue 13): what --rrd costs a run, and what `view` of a long recording
costs to start and in memory.

    python bench/view_bench.py [--seconds 60] [--live-seconds 20] [--hours 1] [--repeats 3]

1. Viewing overhead, the same 2 kHz session of 16 signals (bench/view_16_signals.yaml, every
   signal in its views) with and without `--rrd`, in-process:
   - as fast as possible: throughput (× real time) of each, their ratio (median of repeats,
     interleaved); and rerun's own ceiling: how many scalars a FileSink takes per second,
     against how many the run makes;
   - live, as a user types it (`rehabflow run bench/view_16_signals.yaml --live`, with and
     without `--rrd`; over zenoh, a process for the node and the launcher's collector): the CPU
     of every process of the run (all threads: kernels, zenoh's, the viewer's, rerun's own)
     while it runs, read from /proc between two instants after the start-up; the difference in
     % of one core.
2. `view` of a long recording: a session of `--hours` at 2 kHz with 16 signals is recorded
   once (as fast as possible), then converted in a fresh process as `rehabflow view --web`
   does (a loopback gRPC server sink) and as `--rrd` does (a file): the time from the start of
   the process (imports included) to the first data handed to rerun (what a connected viewer
   draws first; the viewer's own start-up is not included),
   the whole conversion, and the process's peak memory (ru_maxrss).

Prints the figures beside the targets: live overhead < 5% of one core; as fast as possible
with viewing ≥ 25% of without; first picture < 5 s; memory < 1 GB.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipeline.runner import run                    # noqa: E402
from pipeline.view.sinks import Targets            # noqa: E402

GRAPH = ROOT / "bench" / "view_16_signals.yaml"

CONVERT = """
import json, resource, sys, time
start = time.perf_counter()
from pipeline.view.convert import convert
from pipeline.view.sinks import Targets
target = Targets(serve_port=0) if sys.argv[2] == "serve" else Targets(rrd=sys.argv[3])
before = time.perf_counter() - start
done = convert(sys.argv[1], target)
total = time.perf_counter() - start
done.close()
print(json.dumps({"first": before + done.first_sent, "total": total,
                  "bucket": done.bucket_seconds, "scalars": done.scalars, "seconds": done.duration,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def fast(seconds: float, repeats: int, folder: Path) -> dict:
    run(GRAPH, duration=1.0)                       # compile / load the kernel first
    plain, viewed = [], []
    for i in range(repeats):
        t0 = time.perf_counter()
        run(GRAPH, duration=seconds)
        plain.append(seconds / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        run(GRAPH, duration=seconds, view=Targets(rrd=folder / f"fast-{i}.rrd"))
        viewed.append(seconds / (time.perf_counter() - t0))
    ratios = [v / p for v, p in zip(viewed, plain)]
    return {"plain": statistics.median(plain), "viewed": statistics.median(viewed),
            "ratio": statistics.median(ratios), "rrd_mb": (folder / "fast-0.rrd").stat().st_size / 1e6}


def sink_rate(folder: Path) -> float:
    """rerun's own ceiling: scalars per second that one thread gets into a FileSink, in sends
    of 32,000 rows (the size the viewer's thread sends when it falls behind), each column made
    as the viewer makes it (pipeline/view/logger.py: arrow values, no copy; one time column for
    the signals of a batch)."""
    import numpy as np
    import pyarrow as pa
    import rerun as rr
    rows = 32_000
    stream = rr.RecordingStream("bench")
    stream.set_sinks(rr.FileSink(str(folder / "sink.rrd")))
    values = np.random.default_rng(0).normal(size=rows)
    offsets = np.arange(rows + 1, dtype=np.int32)
    start = time.perf_counter()
    for i in range(4):
        times = ((np.arange(rows) + i * rows) * 500_000).astype(np.int64).view("timedelta64[ns]")
        index = rr.TimeColumn("t", duration=times)
        for signal in range(16):
            column = rr.ComponentColumn(rr.Scalars.descriptor_scalars(), rr.components.ScalarBatch(pa.array(values)),
                                        offsets=offsets)
            stream.send_columns(f"/s{signal}", indexes=[index], columns=[column])
    stream.flush()
    stream.disconnect()
    return 64 * rows / (time.perf_counter() - start)


#: s: the live runs' start-up (zenoh, the node's process, its kernel from the cache) is over by then
SETTLED = 10.0


def tree_cpu(root: int) -> float:
    """CPU seconds (user + system) used so far by process `root` and every descendant alive."""
    tick = os.sysconf("SC_CLK_TCK")
    parent_of, used = {}, {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent_of[int(entry)] = int(fields[1])
        used[int(entry)] = (int(fields[11]) + int(fields[12])) / tick
    total, members = 0.0, {root}
    for pid in sorted(parent_of):       # children after their parents: pids grow
        if pid == root or parent_of[pid] in members:
            members.add(pid)
            total += used[pid]
    return total


def live_cpu(seconds: float, rrd: Path | None) -> float:
    """% of one core the whole `rehabflow run --live` uses during `seconds` of its run."""
    argv = [sys.executable, "-m", "pipeline.cli", "run", str(GRAPH), "--live", "--duration",
            str(seconds + SETTLED + 3.0), "-q"] + (["--rrd", str(rrd)] if rrd else [])
    child = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(SETTLED)
    cpu0, t0 = tree_cpu(child.pid), time.perf_counter()
    time.sleep(seconds)
    used = tree_cpu(child.pid) - cpu0
    wall = time.perf_counter() - t0
    if child.wait() != 0:
        raise SystemExit(child.stderr.read().decode())
    return 100.0 * used / wall


def live(seconds: float, folder: Path) -> dict:
    out = {"plain": [], "viewed": []}
    for i in range(2):                  # interleaved: the machine is shared
        out["plain"].append(live_cpu(seconds, None))
        out["viewed"].append(live_cpu(seconds, folder / f"live-{i}.rrd"))
    out = {label: statistics.median(values) for label, values in out.items()}
    out["overhead"] = out["viewed"] - out["plain"]
    return out


def long_recording(hours: float, folder: Path) -> Path:
    path = folder / "long.mcap"
    t0 = time.perf_counter()
    run(GRAPH, duration=hours * 3600.0, record=path)
    print(f"  recorded {hours:g} h of 16 signals at 2 kHz in {time.perf_counter() - t0:.0f} s: "
          f"{path.stat().st_size / 1e6:.0f} MB", flush=True)
    return path


def view_long(path: Path, how: str, folder: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", CONVERT, str(path), how, str(folder / "long.rrd")],
                         capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    if out.returncode:
        raise SystemExit(out.stderr)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="sample-clock length of the fast runs")
    parser.add_argument("--live-seconds", type=float, default=20.0, help="wall seconds measured of each live run")
    parser.add_argument("--hours", type=float, default=1.0, help="length of the long recording")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    with tempfile.TemporaryDirectory(prefix="rehabflow-view-bench-") as scratch:
        folder = Path(scratch)
        f = fast(args.seconds, args.repeats, folder)
        print(f"as fast as possible ({args.seconds:g} s, median of {args.repeats}): without {f['plain']:,.0f}× real "
              f"time, with --rrd {f['viewed']:,.0f}× ({100 * f['ratio']:.0f}% of without; .rrd {f['rrd_mb']:.1f} MB)",
              flush=True)
        sink = sink_rate(folder)
        made = 16 * 2000 * f["plain"]
        print(f"  rerun's file sink alone takes {sink / 1e6:.1f} M scalars/s; the run makes {made / 1e6:.1f} M/s: "
              f"viewing everything can reach at most {100 * sink / (sink + made):.0f}% of the run's speed", flush=True)
        p = live(args.live_seconds, folder)
        print(f"live, `rehabflow run --live` ({args.live_seconds:g} s measured, median of 2): CPU of all its processes "
              f"{p['plain']:.1f}% of a core without, {p['viewed']:.1f}% with --rrd: +{p['overhead']:.1f} points",
              flush=True)
        path = long_recording(args.hours, folder)
        served = view_long(path, "serve", folder)
        saved = view_long(path, "rrd", folder)
        for label, v in (("view --web (gRPC server sink)", served), ("view --rrd (file)", saved)):
            bucket = f"{v['bucket'] * 1000:.3g} ms min/max buckets" if v["bucket"] else "every sample"
            print(f"{label}: first data after {v['first']:.2f} s, all {v['seconds']:.0f} s in {v['total']:.1f} s "
                  f"({bucket}, {v['scalars'] / 1e6:.1f} M scalars), peak memory {v['rss_mb']:.0f} MB", flush=True)
    print()
    print("| target | measured | |")
    print("| --- | --- | --- |")
    rows = [("live overhead < 5% of one core", f"+{p['overhead']:.1f} points", p["overhead"] < 5),
            ("as fast as possible with viewing ≥ 25% of without", f"{100 * f['ratio']:.0f}%", f["ratio"] >= 0.25),
            ("view of 1 h: first picture < 5 s", f"{served['first']:.2f} s (web) / {saved['first']:.2f} s (rrd)",
             max(served["first"], saved["first"]) < 5),
            ("view of 1 h: memory < 1 GB", f"{served['rss_mb']:.0f} MB (web) / {saved['rss_mb']:.0f} MB (rrd)",
             max(served["rss_mb"], saved["rss_mb"]) < 1024)]
    for target, measured, ok in rows:
        print(f"| {target} | {measured} | {'PASS' if ok else 'MISS'} |")


if __name__ == "__main__":
    main()
