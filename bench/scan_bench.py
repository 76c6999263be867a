"""Matrix scan benchmark: stimulation trials to reach the ±3° posture target (eq. 15) on each
simulated subject and posture, for the scan and, in the same run, random trial and error and a
greedy one-pad-at-a-time search (a clinician by hand); the scan's wall time per trial.

    python bench/scan_bench.py                 # subjects 1-3, grasp and release, seeds 0-4
    python bench/scan_bench.py --seeds 3 --cap 800

Every search runs against the same simulated hand (graphs/scan_trial.yaml: noise, fatigue
carried from trial to trial) through the same session, each from a rested hand. A baseline that
does not reach the target within --cap trials counts as more than --cap ("> cap"); the greedy
search may also stop by itself at a local optimum ("stuck"). The scan's count includes its
measurement of the hand at rest. Targets (issue 14): the scan needs at most 40 trials per
posture, and fewer than both baselines at every seed.
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from pipeline.scan import GreedySearch, MatrixScan, RandomSearch, SearchSpace, SimulatedTrials, read_envelope, run_search

ROOT = Path(__file__).resolve().parents[1]
TRIAL_GRAPH = ROOT / "graphs" / "scan_trial.yaml"
SUBJECTS = {f"subject{i}": ROOT / "graphs" / "subjects" / f"subject{i}.yaml" for i in (1, 2, 3)}
TARGET = 40


def first_within(outcome) -> int | None:
    """The number of the first stimulation trial within the tolerance (None: never)."""
    return next((t.number for t in outcome.trials
                 if not t.candidate.is_rest and t.measurement.rms <= outcome.tolerance), None)


class Timed:
    """A search whose propose() is timed (the rest of a trial's wall time is the simulation)."""

    def __init__(self, search):
        self.search, self.seconds = search, 0.0

    def propose(self, history):
        start = time.perf_counter()
        candidate = self.search.propose(history)
        self.seconds += time.perf_counter() - start
        return candidate


def run(search_of, profile, posture, seed, cap):
    """(outcome, seconds per trial, of which searching) of one search from a rested hand."""
    trials = SimulatedTrials(profile, posture, graph=TRIAL_GRAPH, seed=seed)
    envelope = read_envelope(profile)
    space = SearchSpace.of(trials.labels, trials.positions, envelope)
    search = Timed(search_of(space, seed))
    outcome = run_search(search, trials, space, tolerance=envelope.tolerance, max_trials=cap)
    return outcome, sum(outcome.seconds) / outcome.count, search.seconds / outcome.count


def shown(outcome, cap) -> str:
    found = first_within(outcome)
    if found is not None:
        return str(found)
    if outcome.reason == "exhausted":
        return f"stuck ({outcome.count}, {outcome.best.measurement.rms:.1f}°)"
    return f"> {cap}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0 … N-1 (default 5)")
    parser.add_argument("--cap", type=int, default=1500, help="the baselines' trial limit (default 1500)")
    args = parser.parse_args(argv)
    searches = {"scan": lambda space, seed: MatrixScan(space, seed),
                "random": lambda space, seed: RandomSearch(space, seed),
                "greedy": lambda space, seed: GreedySearch(space)}
    print(f"trials to reach ±3° (eq. 15); random and greedy limited to {args.cap} trials")
    print(f"{'subject':<9} {'posture':<8} {'seed':>4} {'scan':>5} {'random':>8} {'greedy':>20}   scan's result")
    per_posture, per_trial, searching, beaten, worst = {}, [], [], True, 0
    for name, profile in SUBJECTS.items():
        for posture in ("grasp", "release"):
            for seed in range(args.seeds):
                results = {}
                for label, search_of in searches.items():
                    cap = TARGET * 3 if label == "scan" else args.cap
                    results[label] = (run(search_of, profile, posture, seed, cap), cap)
                (scan, seconds, search_seconds), _ = results["scan"]
                count = first_within(scan)
                per_trial.append(seconds)
                searching.append(search_seconds)
                per_posture.setdefault(posture, []).append(count if count is not None else 10 ** 6)
                worst = max(worst, count if count is not None else 10 ** 6)
                for label in ("random", "greedy"):
                    other = first_within(results[label][0][0])
                    beaten &= count is not None and (other is None or count < other)
                best = scan.best
                print(f"{name:<9} {posture:<8} {seed:>4} {shown(scan, 120):>5} "
                      f"{shown(results['random'][0][0], args.cap):>8} {shown(results['greedy'][0][0], args.cap):>20}   "
                      f"{best.candidate.describe()}, {best.measurement.rms:.2f}°")
    print()
    for posture, counts in per_posture.items():
        print(f"{posture}: scan trials median {statistics.median(counts):g}, max {max(counts)} "
              f"(target ≤ {TARGET}: {'met' if max(counts) <= TARGET else 'missed'})")
    print(f"fewer trials than both baselines at every seed: {'met' if beaten else 'missed'}")
    print(f"scan wall time per trial: mean {1e3 * statistics.mean(per_trial):.1f} ms, max {1e3 * max(per_trial):.1f} ms "
          f"(of which the search {1e3 * statistics.mean(searching):.1f} ms, the simulated 5 s trial the rest)")
    return 0 if worst <= TARGET and beaten else 1


if __name__ == "__main__":
    raise SystemExit(main())
