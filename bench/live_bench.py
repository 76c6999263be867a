"""Live runs (issue 11): frame-start jitter and TET of a live run, beside a bare pacing loop.

Run:  python bench/live_bench.py                     (10 min of each graph: about 45 minutes)
      python bench/live_bench.py --minutes 1         (a quick look)
      python bench/live_bench.py --priority realtime (SCHED_FIFO, where the system allows it)
      python bench/live_bench.py --graph emg_intent  (one graph only)

For each graph — graphs/emg_intent.yaml (2 kHz, 10 ms frames) and bench/engine_20_blocks.yaml
(20 kHz, 1 ms frames) — the run alternates, in slices of a minute, a live run of the graph in
this process (pipeline.runtime.Session with LiveOptions(speed=1): frames released when their
last sample is due, sleeping then spinning the last 100 µs under SCHED_FIFO) and the bare pacing loop (a Python
loop that only sleeps to the same deadlines, nothing else), so that both meet the same load of
this shared 2-core machine. It prints, per graph, side by side:

- frame-start jitter (lateness of each frame's start after its release) p50 / p99 / max, live
  and bare, and the ratio of the p99s (target ≤ 1.5, and the live p99 under 2 ms);
- TET (task execution time: the frame's work) p50 / p99 / max;
- overruns (target: none);
- the live run's CPU time per simulated second, % of one core (target for emg_intent: < 2 %).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipeline.runtime import Listener, Session            # noqa: E402
from pipeline.runtime.pacing import PRIORITIES, LiveOptions, pacing_priority  # noqa: E402
from pipeline.validation import load_model                 # noqa: E402

PRIORITY = ["auto"]            # the --priority given (the live run's and the bare loop's)
GRAPHS = [("emg_intent (2 kHz, 10 ms frames)", ROOT / "graphs" / "emg_intent.yaml"),
          ("engine_20_blocks (20 kHz, 1 ms frames)", ROOT / "bench" / "engine_20_blocks.yaml")]


class TimingRows(Listener):
    """Keeps every frame's timing row of a live run."""

    def __init__(self):
        self.rows = []

    def timing(self, node, first_frame, rows, devices):
        self.rows.append(np.array(rows))


def live_slice(model, seconds: float) -> tuple[np.ndarray, float]:
    """(timing rows, CPU seconds) of `seconds` of a live run of the model."""
    rows = TimingRows()
    session = Session(model, taps=[])
    samples = int(round(seconds * model.base_rate))
    cpu = time.process_time()
    session.run(samples, listeners=[rows], keep=False, live=LiveOptions(speed=1.0, overrun="count", priority=PRIORITY[0]))
    return np.concatenate(rows.rows), time.process_time() - cpu


def bare_slice(period: float, seconds: float) -> np.ndarray:
    """The lateness of each wake-up of a loop that sleeps to the deadlines t0 + (i+1)·period,
    at the same priority as the live run's pacing thread."""
    frames = int(round(seconds / period))
    lateness = np.empty(frames)
    with pacing_priority(PRIORITY[0]):
        t0 = time.monotonic()
        for i in range(frames):
            due = t0 + (i + 1) * period
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            lateness[i] = time.monotonic() - due
    return lateness


def percentiles(values_s: np.ndarray) -> str:
    us = values_s * 1e6
    return f"{np.percentile(us, 50):8.0f} {np.percentile(us, 99):8.0f} {us.max():9.0f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="of each graph, live and bare each")
    parser.add_argument("--slice", type=float, default=60.0, help="seconds per alternating slice")
    parser.add_argument("--priority", choices=PRIORITIES, default="auto",
                        help="of the live run's pacing thread, and of the bare loop beside it")
    parser.add_argument("--graph", choices=[path.stem for _, path in GRAPHS], action="append",
                        help="only this graph (may be given twice; default both)")
    args = parser.parse_args()
    PRIORITY[0] = args.priority
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; priority {args.priority}; "
          f"{args.minutes:g} min of each graph, live and bare alternating in {args.slice:g} s slices")
    for title, path in GRAPHS:
        if args.graph and path.stem not in args.graph:
            continue
        model = load_model(path)
        Session(model, taps=[]).run(model.frame)          # compile (or load) the kernel first
        period = model.frame / model.base_rate
        live, bare, cpu = [], [], 0.0
        left = args.minutes * 60.0
        while left > 0:
            seconds = min(args.slice, left)
            rows, used = live_slice(model, seconds)
            live.append(rows)
            cpu += used
            bare.append(bare_slice(period, seconds))
            left -= seconds
        live_rows, bare_lateness = np.concatenate(live), np.concatenate(bare)
        simulated = len(live_rows) * period
        p99_live = np.percentile(live_rows[:, 0], 99)
        p99_bare = np.percentile(bare_lateness, 99)
        print(f"\n{title}: {len(live_rows)} live frames, {len(bare_lateness)} bare ones")
        print(f"   {'µs':<44} {'p50':>8} {'p99':>8} {'max':>9}")
        print(f"   frame-start jitter, live run                 {percentiles(live_rows[:, 0])}")
        print(f"   frame-start jitter, bare pacing loop         {percentiles(bare_lateness)}")
        print(f"   TET (the frame's work), live run             {percentiles(live_rows[:, 1])}")
        ratio = p99_live / p99_bare if p99_bare > 0 else float("inf")
        print(f"   jitter p99 live / bare {ratio:.2f} (target ≤ 1.5: {'PASS' if ratio <= 1.5 else 'MISS'}); "
              f"live p99 {p99_live * 1e3:.3f} ms (target < 2 ms: {'PASS' if p99_live < 2e-3 else 'MISS'})")
        overruns = int(live_rows[:, 2].sum())
        print(f"   overruns {overruns} of {len(live_rows)} frames (target 0: {'PASS' if overruns == 0 else 'MISS'})")
        share = 100.0 * cpu / simulated
        print(f"   CPU of the live run {cpu:.2f} s for {simulated:.0f} s simulated = {share:.2f} % of one core "
              f"per simulated second" + (f" (target < 2 %: {'PASS' if share < 2 else 'MISS'})"
                                         if "emg_intent" in title else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
