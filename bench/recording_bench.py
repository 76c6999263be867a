"""Recording benchmark (issue 5): recording overhead, replay speed, bytes per hour per channel.

    python bench/recording_bench.py [--minutes 10] [--repeats 3]

1. Recording overhead: the same graph run in-process as fast as possible, with and without
   recording every block output (interleaved repeats; ratio of medians); and a real-time
   session's CPU time with and without recording; and `rehabflow run` of emg_intent, with and
   without `--record`, end to end (fresh processes, warm kernel cache).
2. Replay speed: a 10-minute 2 kHz emg_intent session is recorded once, then replayed through
   its graph (`rehabflow replay` at --speed max): the run alone, and with loading the file.
3. Bytes per hour per 2 kHz channel: one float64 channel (the EMG) recorded with zstd, lz4 and
   no compression, and a slow, piecewise-constant channel (α) with each.
"""
import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipeline.validation import load_model          # noqa: E402
from pipeline.recording import load            # noqa: E402
from pipeline.recording.writer import Recorder  # noqa: E402
from pipeline.replay import plan_replay        # noqa: E402
from pipeline.runtime import Session           # noqa: E402
from pipeline.runtime.pacing import LiveOptions  # noqa: E402

EMG = ROOT / "graphs" / "emg_intent.yaml"


def timed_run(model, samples, out=None):
    session = Session(model)
    listeners = [Recorder(out, model, {}, taps=session.taps)] if out else []
    start = time.perf_counter()
    session.run(samples, listeners=listeners, keep=False)
    return time.perf_counter() - start


def overhead(graph, seconds, repeats, folder):
    model = load_model(graph)
    samples = int(seconds * model.base_rate)
    timed_run(model, samples)                       # warm the kernel
    plain, recorded = [], []
    for i in range(repeats):
        plain.append(timed_run(model, samples))
        recorded.append(timed_run(model, samples, folder / f"{model.name}-{i}.mcap"))
    p, r = statistics.median(plain), statistics.median(recorded)
    size = (folder / f"{model.name}-0.mcap").stat().st_size
    print(f"   {model.name:<16} {seconds:>5g} s of signal, {len(model.signals())} signals: "
          f"run {p * 1e3:8.1f} ms, with --record {r * 1e3:8.1f} ms  -> {100 * (r / p - 1):+7.1f} %"
          f"   ({size / 1e6:.1f} MB)")


def paced(graph, seconds, folder):
    """A real-time session (--speed 1): the wall time is the session's; what recording costs is
    CPU time, and the longest frame (a stall there would be an overrun in a live loop)."""
    model = load_model(graph)
    samples = int(seconds * model.base_rate)
    out = {}
    for label, path in (("without", None), ("with", folder / f"{model.name}-paced.mcap")):
        session = Session(model)
        listeners = [Recorder(path, model, {}, taps=session.taps)] if path else []
        cpu0 = time.process_time()
        session.run(samples, listeners=listeners, keep=False, live=LiveOptions(1.0))
        out[label] = time.process_time() - cpu0
    print(f"   {model.name:<16} {seconds:g} s in real time: CPU {out['without']:.2f} s without, "
          f"{out['with']:.2f} s with --record = {100 * out['with'] / seconds:.1f} % of one core "
          f"(+{100 * (out['with'] - out['without']) / seconds:.1f} points)")


def command(graph, repeats, folder):
    """What a user runs: `rehabflow run GRAPH` for the graph's own duration, with and without
    `--record`, each a fresh process from a warm kernel cache (interleaved; medians)."""
    base = [sys.executable, "-m", "pipeline.cli", "run", str(graph)]
    subprocess.run(base, capture_output=True, check=True, cwd=folder)        # warm the cache
    plain, recorded = [], []
    for i in range(repeats):
        out = folder / f"cli-{graph.stem}-{time.time_ns()}.mcap"       # never an existing file
        for times, extra in ((plain, []), (recorded, ["--record", str(out)])):
            start = time.perf_counter()
            subprocess.run(base + extra, capture_output=True, check=True, cwd=folder)
            times.append(time.perf_counter() - start)
    p, r = statistics.median(plain), statistics.median(recorded)
    print(f"   rehabflow run {graph.name} [--record]: {p:.2f} s without, {r:.2f} s with "
          f"-> {100 * (r / p - 1):+.1f} % (wall, process start to exit, median of {repeats})")


def replay_speed(minutes, folder):
    model = load_model(EMG)
    samples = int(minutes * 60 * model.base_rate)
    path = folder / "emg-long.mcap"
    timed_run(model, samples, path)
    t0 = time.perf_counter()
    rec = load(path)
    t_load = time.perf_counter() - t0
    plan = plan_replay(rec)
    frame = max(model.frame, int(0.5 * model.base_rate))
    session = Session(plan.model, frame=frame)
    t1 = time.perf_counter()
    result = session.run(plan.samples, keep=True)
    t_run = time.perf_counter() - t1
    same = all(result.signals[n].tobytes() == s.data.tobytes() for n, s in rec.signals.items())
    simulated = plan.samples / model.base_rate
    print(f"   {minutes:g} min at {model.base_rate:g} Hz ({path.stat().st_size / 1e6:.1f} MB): load {t_load:.2f} s, "
          f"replay run {t_run:.3f} s = {simulated / t_run:,.0f}× real time, with loading "
          f"{simulated / (t_load + t_run):,.0f}× (target ≥ 500×); bit for bit: {same}")


def bytes_per_hour(folder, seconds=120):
    model = load_model(EMG)
    samples = int(seconds * model.base_rate)
    for sig in (("chain.emg_in.daq", "out"), ("chain.normalize", "out")):
        sizes = {}
        for codec in ("zstd", "lz4", "none"):
            path = folder / f"{sig[0]}-{codec}.mcap"
            session = Session(model, taps=[sig])
            session.run(samples, listeners=[Recorder(path, model, {}, taps=[sig], compression=codec)],
                        keep=False)
            empty = folder / f"{sig[0]}-{codec}-empty.mcap"
            Session(model, taps=[sig]).run(1, listeners=[Recorder(empty, model, {}, taps=[sig],
                                                                   compression=codec)], keep=False)
            sizes[codec] = (path.stat().st_size - empty.stat().st_size) * 3600 / seconds
        raw = 8 * model.base_rate * 3600
        print(f"   {sig[0] + '.' + sig[1]:<22} raw samples {raw / 1e6:6.1f} MB/h; "
              + ", ".join(f"{c} {b / 1e6:6.1f} MB/h ({b / raw:.2f}×)" for c, b in sizes.items()))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        print("1. Recording overhead (in-process, as fast as possible, every block output recorded)")
        for graph, seconds in ((EMG, 60), (ROOT / "graphs" / "reach_to_grasp.yaml", 20),
                               (ROOT / "graphs" / "basics_demo.yaml", 60)):
            if graph.exists():
                overhead(graph, seconds, args.repeats, folder)
        print("1b. Recording a real-time session (--speed 1)")
        paced(EMG, 20, folder)
        print("1c. The command as a user runs it")
        command(EMG, max(args.repeats, 7), folder)
        print("2. Replay speed of the emg_intent session")
        replay_speed(args.minutes, folder)
        print("3. Bytes per hour per 2 kHz channel")
        bytes_per_hour(folder)


if __name__ == "__main__":
    main()
