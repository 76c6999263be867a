"""The stimulator (issue 12): a live session on the wire, and how fast each stop condition stops.

Run:  python bench/stim_bench.py                  (10 minutes live, then the faults: about 14 minutes)
      python bench/stim_bench.py --minutes 1      (a quick look)
      python bench/stim_bench.py --no-faults      (the live session only)

1. A live run of graphs/emg_intent_live.yaml (the simulated subject's EMG, its grasps repeated
   for the whole run) against the Rehastim2 emulator on a pseudo-terminal, in a process of its
   own (`rehabflow emulate rehastim2`), armed at once. The emulator timestamps every packet as
   it arrives, in its log; from them:
   - the update jitter on the wire: each StartChannelListMode's interval from the previous one,
     minus the stimulation period (50 ms at 20 Hz): p50 / p99 / max of its magnitude
     (target: p99 under 2 ms);
   - keep-alive gaps: the longest silence of the link while connected (target: none over 0.6 s;
     the device gives up at 1.2 s);
   - the TET of the run's node (p50 / p99 / max), and the pulses delivered outside the envelope.
2. The fault-to-stop latency of each stop condition: tests/stimulation/test_stop_conditions.py
   run with REHABFLOW_STOP_FIGURES naming a file where each test adds its figure (fault on the
   emulator's clock → StopChannelListMode on the wire, and → the device stopped); target: every
   one under a stimulation period (50 ms). A condition that holds only after a deadline (stale
   inputs, a stalled loop: stale_after, 100 ms after the last frame) has its latency counted
   from then (0 when the stop came before the deadline measured from the fault: a stall begins
   up to a frame after the last frame).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import pipeline                                                    # noqa: E402
from blocks.io.rehastim2.device_log import load_log                # noqa: E402
from pipeline.block import RunContext                              # noqa: E402
from tests.stimulation.faults import Events, outside_envelope      # noqa: E402

GRAPH = ROOT / "graphs" / "emg_intent_live.yaml"
PERIOD = 0.05                 # s: 20 Hz
ENVELOPE = {"max_current": 15, "max_pulse_width": 400, "max_charge": 6, "max_step": 5, "max_on": 20}  # subject 1's
# graphs/emg_intent_live.yaml's grasps (20 s), repeated for the whole run
GRASPS = ("[{rest: 2}, {ramp: 0.2, to: 0.8}, {hold: 2.5}, {ramp: 0.2, to: 0}, {rest: 1.5}, {ramp: 0.2, to: 1}, "
          "{max: 2}, {ramp: 0.2, to: 0}, {rest: 1.5}, {ramp: 0.2, to: 0.15}, {hold: 2}, {ramp: 0.2, to: 0}, "
          "{rest: 1}, {ramp: 0.2, to: 0.6}, {hold: 2}, {ramp: 0.2, to: 0}, {rest: 3.9}]")


def repeated_grasps(seconds: float) -> str:
    times = int(np.ceil(seconds / 20.0))
    return "[" + ", ".join([GRASPS[1:-1]] * times) + "]"


class DeviceProcess:
    """`rehabflow emulate rehastim2` in a process of its own, as a real device is outside the
    session's process (in the same one, its thread would compete for the GIL with the loop);
    its log (JSON lines) is read back when it has stopped."""

    def __init__(self, log: Path):
        self.log = log
        self.process = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "emulate", "rehastim2",
                                         "--record", str(log)], cwd=ROOT, stdout=subprocess.PIPE,
                                        stderr=subprocess.DEVNULL, text=True)
        self.port = self.process.stdout.readline().strip()

    def stop(self) -> list[dict]:
        self.process.send_signal(signal.SIGTERM)
        self.process.wait(timeout=30)
        return load_log(self.log)


def received_times(log: list[dict], packet: str | None = None) -> np.ndarray:
    """When the device received each valid packet (of one kind, if given), on its clock (s)."""
    return np.array([r["t"] for r in log if r["kind"] == "received" and r["packet"]
                     and (packet is None or r["packet"].startswith(packet))])


def live_session(minutes: float) -> None:
    seconds = minutes * 60.0
    with tempfile.TemporaryDirectory() as folder:
        device = DeviceProcess(Path(folder) / "rehastim2.jsonl")
        print(f"live session: {GRAPH.relative_to(ROOT)} for {seconds:g} s against the emulator on {device.port} ...",
              flush=True)
        events = Events()
        try:
            report = pipeline.run(GRAPH, live=True, arming="auto", duration=seconds, placement="in-process",
                                  set_args=[f"stimulator.port={device.port}",
                                            f"chain.activation={repeated_grasps(seconds)}"],
                                  run_context=RunContext(), listeners=[events])
        finally:
            log = device.stop()
    updates = received_times(log, "StartChannelListMode")
    gaps = np.diff(received_times(log))                   # the link's silences, from the InitAck on
    pulses = [SimpleNamespace(**r) for r in log if r["kind"] == "pulse"]
    for stop in events.of("stimulation_stopped"):
        print(f"  stimulation stopped at {stop['sample'] / 2000.0:.2f} s: {stop['reason']}")
    print(f"  envelope limits hit: {len(events.of('limit'))} times")
    jitter_ms = np.abs(np.diff(updates) - PERIOD) * 1e3
    print(f"  updates on the wire: {len(updates)} (expected {seconds / PERIOD:.0f})")
    print(f"  update jitter: p50 {np.percentile(jitter_ms, 50):.3f} ms, p99 {np.percentile(jitter_ms, 99):.3f} ms, "
          f"max {jitter_ms.max():.3f} ms   (target p99 < 2 ms)")
    print(f"  keep-alive gaps: max {gaps.max() * 1e3:.1f} ms over {len(gaps)} packets   (target ≤ 600 ms)")
    for node, summary in report.result.timing.items():
        tet = summary["tet_us"]
        print(f"  TET ({node}): p50 {tet['p50']:.0f} µs, p99 {tet['p99']:.0f} µs (last 5 s), max {tet['run_max']:.0f} µs "
              f"over the run; overruns {summary['overruns']} of {summary['frames']} frames")
    with_current = [p for p in pulses if p.current_ma > 0]
    print(f"  pulses delivered: {len(pulses)} ({len(with_current)} with current), outside the envelope: "
          f"{len(outside_envelope(pulses, ENVELOPE))}")


def fault_latencies() -> None:
    with tempfile.TemporaryDirectory() as folder:
        figures = Path(folder) / "figures.jsonl"
        env = dict(os.environ, REHABFLOW_STOP_FIGURES=str(figures))
        print("stop conditions: tests/stimulation/test_stop_conditions.py ...", flush=True)
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                               "tests/stimulation/test_stop_conditions.py"], cwd=ROOT, env=env,
                              capture_output=True, text=True)
        print("  " + (done.stdout.strip().splitlines() or ["(no output)"])[-1])
        rows = [json.loads(line) for line in figures.read_text(encoding="utf-8").splitlines()] if figures.exists() else []
    print(f"  {'stop condition':30} {'holds after':>11} {'fault → stop on the wire':>25} {'→ device stopped':>17}"
          f" {'latency':>9}")
    latencies = []
    for row in rows:
        latency = None if row["to_stop"] is None else max(row["to_stop"] - row["deadline"], 0.0)
        latencies.append(float("inf") if latency is None else latency)
        print(f"  {row['name']:30} {_ms(row['deadline']):>11} {_ms(row['to_stop']):>25} {_ms(row['to_stopped']):>17}"
              f" {_ms(latency):>9}")
    print(f"  worst latency: {_ms(max(latencies, default=float('nan')))}   (the stop on the wire after the "
          f"condition holds; target < {PERIOD * 1e3:g} ms, one stimulation period)")


def _ms(seconds) -> str:
    return "never" if seconds is None else f"{seconds * 1e3:.1f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=10.0, help="length of the live session")
    parser.add_argument("--no-faults", action="store_true", help="skip the stop-condition latencies")
    args = parser.parse_args()
    live_session(args.minutes)
    if not args.no_faults:
        fault_latencies()


if __name__ == "__main__":
    main()
