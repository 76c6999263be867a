"""Speed as a user meets it (issue 15): cold and warm start of the main job, the kernels' own
speed against a baseline tree's, a simulation as typed against its fused kernel, split runs.

    python bench/speed_bench.py --baseline ../base-tree     # a checkout of the commit to compare with
    python bench/speed_bench.py --rounds 3 --skip-split

Every figure that compares two things measures them side by side, interleaved, in rounds (this
machine is shared and noisy; ratios within a round are what counts). Commands run as a user
types them, each in a fresh process with `python -m pipeline.cli` from its tree (so a baseline
tree needs no venv of its own: the same interpreter and packages run its code).

1. cold start: `rehabflow run graphs/reach_to_grasp.yaml` with an empty cache (kernel and block
   functions): the summary's start-up (call to first sample) and its kernels' compile, and the
   command's wall time; then warm (the same cache again);
2. kernel speed: the reach-to-grasp and emg_intent kernels called directly in frames of 2,000
   samples (thread CPU time, best of 5), each tree in its own process, warm cache;
3. `rehabflow run graphs/emg_intent.yaml --duration 600` as typed (its run loop's seconds, from
   the summary) against the same graph's fused kernel called directly over the 600 s in one
   frame (bench/emg_bench.py's figure, here measured in the same rounds);
4. split simulations: tests/transport/graphs/chain3.yaml in three node processes against one
   process, as fast as possible, over 600 s and 6,000 s, and the same split with feedback between
   nodes through a delay of one graph frame; the warm start of three nodes.
"""
from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAIN_JOB = "graphs/reach_to_grasp.yaml"
CHAIN3 = "tests/transport/graphs/chain3.yaml"
SUMMARY = re.compile(r"in (?P<loop>[\d.]+) s = .*start-up (?P<startup>[\d.]+) s, kernels "
                     r"(?:compiled in (?P<compile>[\d.]+) s|from cache)")

KERNEL_SPEED = """
import sys, time
from pipeline.validation import load_model
from pipeline.runtime import Session
model = load_model(sys.argv[1], frame=int(sys.argv[2]))
session = Session(model, taps=[])
kernels = [node._kernel for node in session.nodes.values()]      # bound to each node's memory
total, n, best = int(sys.argv[3]), model.frame, 0.0
for _ in range(15):      # the best: a neighbour on the shared host slows some repetitions by a third
    session.reset()
    start = time.thread_time()
    for k in range(0, total, n):
        for kernel in kernels:
            kernel(k, n)
    best = max(best, total / (time.thread_time() - start))
print(best)
"""


def cli(tree: Path, args: list[str], cache: Path) -> tuple[dict, float]:
    """Run `rehabflow ARGS` from a tree; the summary's figures and the command's wall time."""
    env = _cache_env(cache)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pipeline.cli", *args], cwd=tree, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode not in (0,):
        raise SystemExit(f"{tree}: rehabflow {' '.join(args)} failed:\n{done.stderr[-2000:]}")
    match = next((m for m in map(SUMMARY.search, done.stdout.splitlines()) if m), None)
    if match is None:
        raise SystemExit(f"no summary line in:\n{done.stdout[-2000:]}")
    figures = {k: float(v) if v else 0.0 for k, v in match.groupdict().items()}
    return figures, wall


def _cache_env(cache: Path) -> dict:
    """Every cache in `cache`: the kernels and block functions, and numba's own for the helpers
    cached beside their source (`compiled_helper(cache=True)`), so that an empty one is cold."""
    return dict(os.environ, REHABFLOW_CACHE_DIR=str(cache), NUMBA_CACHE_DIR=str(cache / "numba"))


def kernel_speed(tree: Path, graph: str, frame: int, samples: int, cache: Path) -> float:
    env = _cache_env(cache)
    out = subprocess.run([sys.executable, "-c", KERNEL_SPEED, graph, str(frame), str(samples)], cwd=tree,
                         env=env, capture_output=True, text=True, check=True).stdout
    return float(out.strip().splitlines()[-1])


def cold_start(trees: dict, rounds: int, scratch: Path) -> None:
    print(f"1. cold start of `rehabflow run {MAIN_JOB}` (empty cache), then warm:", flush=True)
    rows = {name: [] for name in trees}
    for r in range(rounds):
        for name, tree in (trees.items() if r % 2 == 0 else reversed(trees.items())):
            cache = scratch / f"cold-{name}-{r}"
            cold, cold_wall = cli(tree, ["run", MAIN_JOB], cache)
            warm, warm_wall = cli(tree, ["run", MAIN_JOB], cache)
            rows[name].append((cold["startup"], cold["compile"], cold_wall, warm["startup"], warm_wall))
            print(f"   round {r + 1} {name:8s}: start-up {cold['startup']:5.1f} s (compile {cold['compile']:5.1f} s), "
                  f"command {cold_wall:5.1f} s; warm: start-up {warm['startup']:.2f} s, command {warm_wall:.2f} s",
                  flush=True)
    _ratios(rows, ["start-up", "compile", "command", "warm start-up", "warm command"])


def kernels(trees: dict, rounds: int, scratch: Path) -> None:
    print("2. kernel speed, frames of 2,000 samples, best of 15 per process (M samples/s):", flush=True)
    for graph, samples in ((MAIN_JOB, 40_000), ("graphs/emg_intent.yaml", 400_000)):
        rows = {name: [] for name in trees}
        for r in range(rounds):
            for name, tree in (trees.items() if r % 2 == 0 else reversed(trees.items())):
                rows[name].append((kernel_speed(tree, graph, 2000, samples, scratch / f"warm-{name}") / 1e6,))
        print(f"   {graph}, every round: " + "; ".join(f"{name} " + ", ".join(f"{row[0]:.2f}" for row in values)
                                                  for name, values in rows.items()), flush=True)
        _ratios(rows, [graph], fmt="{:.2f}")


def as_typed(tree: Path, rounds: int, scratch: Path) -> None:
    print("3. `rehabflow run graphs/emg_intent.yaml --duration 600` against its fused kernel in one frame:",
          flush=True)
    cache = scratch / "warm-head"
    ratios = []
    for r in range(rounds):
        figures, wall = cli(tree, ["run", "graphs/emg_intent.yaml", "--duration", "600"], cache)
        typed = 1_200_000 / figures["loop"]
        kernel = kernel_speed(tree, "graphs/emg_intent.yaml", 1_200_000, 1_200_000, cache)
        ratios.append(typed / kernel)
        print(f"   round {r + 1}: as typed {typed / 1e6:.1f} M samples/s (command {wall:.2f} s), "
              f"kernel in one frame {kernel / 1e6:.1f} M/s: {100 * typed / kernel:.0f}%", flush=True)
    print(f"   median {100 * statistics.median(ratios):.0f}% of the kernel (target ≥ 80%)", flush=True)


def split(tree: Path, rounds: int, scratch: Path) -> None:
    print(f"4. split simulations, {CHAIN3}, as fast as possible:", flush=True)
    cache = scratch / "warm-head"
    feedback = scratch / "chain3_feedback.yaml"
    text = (ROOT / CHAIN3).read_text()
    text = text.replace("graph: chain3", "graph: chain3_feedback")
    text = text.replace('mix:   {type: sum, signs: "++"}', 'mix:   {type: sum, signs: "++-"}\n  back:  {type: delay, length: 10}')
    text = text.replace("  - mix -> lp -> g -> out", "  - mix -> lp -> g -> out -> back -> mix.in3")
    text = text.replace("control: [g, out]", "control: [g, out, back]")
    feedback.write_text(text)
    # feed-forward over 600 s (its one-process loop is 35 ms: the session's first frames weigh)
    # and over 6,000 s (the steady state); the feedback split at 25x real time, over 600 s only
    for graph, seconds in ((CHAIN3, 600), (CHAIN3, 6000), (str(feedback), 600)):
        ratios, starts = [], []
        for r in range(rounds):
            duration = ["--duration", str(seconds)]
            one, _ = cli(tree, ["run", graph, *duration, "--in-process"], cache)
            three, wall = cli(tree, ["run", graph, *duration], cache)
            ratios.append(one["loop"] / three["loop"])
            starts.append(three["startup"])
            print(f"   round {r + 1} {Path(graph).name}, {seconds:,} s: one process {seconds / one['loop']:,.0f}× "
                  f"real time, three {seconds / three['loop']:,.0f}× ({100 * one['loop'] / three['loop']:.0f}%); "
                  f"three nodes' start-up {three['startup']:.2f} s", flush=True)
        print(f"   median {100 * statistics.median(ratios):.0f}% of one process; warm start {statistics.median(starts):.2f} s",
              flush=True)


def _ratios(rows: dict, labels: list[str], fmt: str = "{:.2f}") -> None:
    names = list(rows)
    for i, label in enumerate(labels):
        values = {name: [row[i] for row in rows[name]] for name in names}
        medians = "; ".join(f"{name} {fmt.format(statistics.median(v))}" for name, v in values.items())
        line = f"   {label}: median {medians}"
        if len(names) == 2:
            ratio = statistics.median(a / b for a, b in zip(values[names[0]], values[names[1]]) if b)
            line += f"; {names[0]} ÷ {names[1]} = {ratio:.2f}×"
        print(line, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, help="a checkout of the commit to compare with")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--skip-cold", action="store_true")
    parser.add_argument("--skip-split", action="store_true")
    args = parser.parse_args()
    trees = {"head": ROOT}
    if args.baseline:
        trees["baseline"] = args.baseline.resolve()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; trees: "
          + ", ".join(f"{k} {v}" for k, v in trees.items()), flush=True)
    with tempfile.TemporaryDirectory(prefix="rehabflow-speed-bench-") as scratch:
        folder = Path(scratch)
        if not args.skip_cold:
            cold_start(trees, args.rounds, folder)
        kernels(trees, args.rounds, folder)
        as_typed(ROOT, args.rounds, folder)
        if not args.skip_split:
            split(ROOT, args.rounds, folder)


if __name__ == "__main__":
    main()
