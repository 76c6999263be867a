"""ILC benchmark (issue 6): the Newton ILC update against a dense lifted Jacobian, and the whole
reach-to-grasp session.

Run:  python bench/ilc_bench.py             (about a minute once compiled)
      python bench/ilc_bench.py --repeats 9 (more repeats on a busy machine)

1. Newton ILC update for one 10 s trial at 1 kHz (N = 10,000): the Hammerstein FES plant of
   ilc_newton (recruitment f, the muscle's G(q⁻¹), the elbow of eq. 21) at 1 kHz. Two ways in
   the same process, interleaved, on the same u and e:
   - structured (the block's own update, `newton_update`): T(h)⁻¹ is lower-triangular Toeplitz,
     its first column computed once at load time; per trial one causal FFT convolution and a
     diagonal scaling, O(N log N) time, O(N) memory, nothing allocated;
   - dense baseline: the lifted Jacobian T(h)·diag(f'(u)) built as an N×N array
     (scipy.linalg.toeplitz, scaled in place) and solved with scipy.linalg.solve_triangular.
   Time: the best of the repeats. Memory: tracemalloc's peak for the dense baseline (numpy
   reports its allocations to it); for the structured update, the bytes of every array it
   reads or writes (it allocates none, which tracemalloc confirms). Both give the same update.
2. The whole simulated session: graphs/reach_to_grasp.yaml (subject 1) for 10 trials × 10 s,
   the stop criterion disabled, warm (the kernel compiled and one run done first).
Targets: the structured update ≥ 20× faster than the dense one and < 1 % of its memory; the
session ≥ 100× real time. Figures are printed, not asserted.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import sys
import time
import tracemalloc
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.block import default_params  # noqa: E402
from pipeline.registry import load_library  # noqa: E402

FS = 1000.0
N = 10_000


def newton_block():
    cls = load_library()["ilc_newton"]
    params = vars(default_params(cls))
    params.update(model_gain=0.05, trial_length=N / FS)
    return cls("bench", SimpleNamespace(**params))


def trial_data(n):
    """A realistic trial: u from an earlier update (some below threshold), a smooth error."""
    t = np.arange(n) / FS
    u = np.clip(300.0 * np.sin(np.pi * t / 10.0) ** 2 - 20.0, 0.0, 350.0)
    e = 0.05 * np.sin(2 * np.pi * 0.3 * t) * np.exp(-0.2 * t)
    return u, e


def structured(block, plan):
    from blocks.control.ilc_newton import newton_update
    n, r, g_re, g_im, rev, cos_h, sin_h, cos_m, sin_m = plan
    p = block.p
    beta = np.asarray(p.beta, dtype=np.float64)
    u, e = trial_data(n)
    # the update's scratch as the block allocates it (rhs, dw, zr, zi, yr, yi, in its order)
    scratch = {k: v for k, v in block.state(SimpleNamespace(fs=FS)).items()
               if k not in ("u_trial", "e_trial")}

    def run(u_in):
        u_work = u_in.copy()
        newton_update(n, r, g_re, g_im, rev, cos_h, sin_h, cos_m, sin_m, p.step, p.lower, p.upper, beta,
                      p.knot, p.threshold, p.saturation, u_work, e, *scratch.values())
        return u_work
    arrays = [g_re, g_im, rev, cos_h, sin_h, cos_m, sin_m, u, e, *scratch.values()]
    return run, u, e, sum(a.nbytes for a in arrays)


def dense(block, u, e, h, r, times=None):
    from scipy.linalg import solve_triangular, toeplitz

    from blocks.plant.recruitment import newton_slope
    p = block.p
    beta = np.asarray(p.beta, dtype=np.float64)
    m = len(u) - r
    slope = np.array([newton_slope(beta, p.knot, p.threshold, p.saturation, x) for x in u[:m]])
    jac = toeplitz(h[r:r + m], np.zeros(m))          # T(h), N×N
    jac *= slope[None, :]                            # · diag(f'(u)), in place
    t0 = time.perf_counter()
    du = solve_triangular(jac, e[r:], lower=True, check_finite=False)
    if times is not None:
        times.append(time.perf_counter() - t0)
    out = u.copy()
    out[:m] = np.clip(out[:m] + p.step * du, p.lower, p.upper)
    return out


def bench_update(repeats):
    block = newton_block()
    t0 = time.perf_counter()
    plan = block.plan(FS)
    setup = time.perf_counter() - t0
    n, r = plan[0], plan[1]
    h = block.markov(n, FS)
    run, u, e, struct_bytes = structured(block, plan)
    run(u)                                           # compile
    dense(block, u, e, h, r)                         # warm scipy
    ts, td, solve = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        a = run(u)
        ts.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        b = dense(block, u, e, h, r, solve)
        td.append(time.perf_counter() - t0)
    tracemalloc.start()
    run(u)
    struct_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.reset_peak()
    dense(block, u, e, h, r)
    dense_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    diff = float(np.max(np.abs(a - b)))
    print(f"Newton ILC update, N = {n} (10 s at 1 kHz), relative degree {r}")
    print(f"  load-time plan (h, 1/h(z) series, FFT of it): {setup * 1e3:9.2f} ms (once per graph)")
    print(f"  structured update (real FFT Toeplitz):             {min(ts) * 1e3:9.3f} ms   "
          f"memory {struct_bytes / 1e6:8.3f} MB (arrays it uses; tracemalloc peak {struct_peak} B: "
          "the bench's copy of u)")
    print(f"  dense baseline (N×N + solve_triangular):      {min(td) * 1e3:9.3f} ms   "
          f"memory {dense_peak / 1e6:8.1f} MB (tracemalloc peak)")
    print(f"    of which solve_triangular alone:            {min(solve) * 1e3:9.3f} ms")
    print(f"  speed-up {min(td) / min(ts):8.1f}× (solve alone: {min(solve) / min(ts):.1f}×; target ≥ 20×);  memory {100 * struct_bytes / dense_peak:.4f} % "
          f"of the dense (target < 1 %);  max |Δu| between the two {diff:.3g} µs")


def bench_session(repeats):
    from pipeline.validation import load_model
    from pipeline.runtime import Session
    graph = ROOT / "graphs" / "reach_to_grasp.yaml"
    model = load_model(str(graph), set_args=["reach_max_trials=10", "metrics.threshold=1e-9"])
    quiet = io.StringIO()
    with contextlib.redirect_stdout(quiet):
        t0 = time.perf_counter()
        session = Session(model, taps=[])
        startup = time.perf_counter() - t0
        session.run(int(100.0 * model.base_rate) + 10)
        walls = []
        for _ in range(repeats):
            session.reset()
            t0 = time.perf_counter()
            result = session.run(int(100.0 * model.base_rate) + 10)
            walls.append(time.perf_counter() - t0)
    simulated = result.samples / model.base_rate
    lines = [line for line in quiet.getvalue().splitlines() if line.startswith("trial")]
    print(f"Whole session: {model.name}, subject 1, {len(lines) // (repeats + 1)} trials × 10 s "
          f"({simulated:g} s simulated, {result.samples} samples at {model.base_rate:g} Hz, "
          f"{len(model.blocks)} blocks, frame {model.frame})")
    print(f"  warm: {min(walls):.3f} s = {simulated / min(walls):,.0f}× real time (target ≥ 100×); "
          f"start-up {startup:.2f} s")


def all_at_once():
    """Beyond the robustness test (one parameter off by ±30% at a time, asserted there): every
    elbow parameter off at once, in the two directions that hurt most. Reported, not a target."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("rehabflow_reach_plants",
                                                  ROOT / "tests" / "reach" / "plants.py")
    plants = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(plants)
    from pipeline.testing import run_graph
    elbow = {**plants.ELBOW, "b_p": 1.0}
    elbow_fes = {**plants.ELBOW, "b_p": plants.FES_GAIN}
    taps = ["metrics.rms", "metrics.done"]
    print("Every elbow parameter off by 30% at once (RMS error per trial, °):")
    for label, scales in (("M+, B/K/g/gain−", {"inertia": 1.3, "damping": 0.7, "stiffness": 0.7,
                                                "gravity_gain": 0.7, "b_p": 0.7}),
                          ("M−, B/K/g/gain+", {"inertia": 0.7, "damping": 1.3, "stiffness": 1.3,
                                                "gravity_gain": 1.3, "b_p": 1.3})):
        for ilc, graph, samples in (
                ("ilc_p", plants.elbow_p_graph({k: elbow[k] * v for k, v in scales.items()}, trials=15), 150_000),
                ("ilc_newton", plants.fes_newton_graph({k: elbow_fes[k] * v for k, v in scales.items()},
                                                       trials=10), 100_000)):
            rms = plants.per_trial(run_graph(graph, samples, taps=taps))
            hit = plants.first_below_2_degrees(rms)
            print(f"  {ilc:<11} {label:<17} below 2° at trial {hit or 'never'}: "
                  + " ".join(f"{v:.2f}" for v in rms[:10]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--all-at-once", action="store_true",
                    help="also run the plant with every parameter off at once (about a minute)")
    args = ap.parse_args(argv)
    bench_update(args.repeats)
    bench_session(max(1, args.repeats // 2))
    if args.all_at_once:
        all_at_once()


if __name__ == "__main__":
    main()
