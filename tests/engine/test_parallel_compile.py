"""A kernel's block functions compiled ahead of it, in parallel (pipeline.compiler.parallel):
the argument types foreseen from the layout are those the kernel's typing asks for, so a
kernel compiled after them compiles no block function itself; helper processes compile their
share into the cache; and no result changes whoever compiled what."""
import gc
import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.compiler import parallel

ROOT = Path(__file__).resolve().parents[2]

#: a loop across two nodes in one process: port groups (the sum's inputs, a tuple), two rates,
#: and a delay that sends its next frame ahead to the other node (an `ahead` call)
GRAPH = {"graph": "foreseen", "rate": 1000, "frame": 10,
         "blocks": {"ref": {"type": "sine_wave", "frequency": 3.0},
                    "err": {"type": "sum", "signs": "+-"},
                    "plant": {"type": "butter_lowpass", "cutoff": 25.0, "order": 2},
                    "slow": {"type": "rate_transition", "rate": 100},
                    "acc": {"type": "discrete_integrator", "gain": 5.0},
                    "back": {"type": "rate_transition", "rate": 1000},
                    "d": {"type": "delay", "length": 16}},
         "wires": ["ref -> err.in1", "err -> plant -> slow -> acc -> back -> d -> err.in2"],
         "nodes": {"control": ["ref", "err"], "plant": ["plant", "slow", "acc", "back", "d"]}}

PROBE = """
import hashlib, json, os, pickle, subprocess, sys, tempfile
import numpy as np
from pipeline.compiler import parallel
from pipeline.runtime import Session
from pipeline.validation import load_model

mode = sys.argv[2]
seen = {}

real_compile_ahead = parallel.compile_ahead

def ahead(plans, helpers=None):                     # stands in for compile_ahead (load_kernels calls it)
    plans = list(plans)
    seen["functions"] = {f"{cls.type}.{fn}": cls.compiled_function(fn).dispatcher
                         for plan in plans for cls, fn in parallel.call_signatures(plan)}
    tasks = parallel.missing_functions(plans)
    seen["missing"] = len(tasks)
    if mode == "ahead":                             # this process and one helper
        real_compile_ahead(plans, helpers=1)
    elif mode == "helper":                          # a helper alone, by its command line
        with tempfile.TemporaryDirectory() as claims:
            with open(os.path.join(claims, parallel.TASKS), "wb") as out:
                pickle.dump(tasks, out)
            subprocess.run([sys.executable, "-m", "pipeline.compiler.parallel", claims, str(os.getpid())],
                           check=True)
    seen["compiled_ahead"] = {name: sum(d.stats.cache_misses.values()) for name, d in seen["functions"].items()}

parallel.compile_ahead = ahead
result = Session(load_model(json.loads(sys.argv[1]))).run(3000)
functions = seen["functions"]
print(json.dumps({
    "missing": seen["missing"], "compiled_ahead": seen["compiled_ahead"],
    "compiled": {name: sum(d.stats.cache_misses.values()) for name, d in functions.items()},
    "loaded": {name: sum(d.stats.cache_hits.values()) for name, d in functions.items()},
    "peak": float(np.abs(result.signals["d.out"]).max()),
    "digest": hashlib.sha256(b"".join(np.ascontiguousarray(result.signals[k]).tobytes()
                                      for k in sorted(result.signals))).hexdigest()}))
"""


def probe(mode: str, cache_dir: Path) -> dict:
    env = dict(os.environ, REHABFLOW_CACHE_DIR=str(cache_dir))
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps(GRAPH), mode], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def alone(tmp_path_factory) -> dict:
    """The graph run on a fresh cache, its kernels' typing compiling every block function."""
    result = probe("kernel", tmp_path_factory.mktemp("alone"))
    assert result["peak"] > 0.1                      # the loop carries something across the nodes
    assert sum(result["compiled"].values()) >= len(result["compiled"])     # the typing compiled them
    return result


def test_the_argument_types_foreseen_are_those_the_kernels_typing_asks_for(tmp_path, alone):
    helped = probe("helper", tmp_path)
    functions = helped["loaded"].keys()
    assert helped["missing"] == len(functions) >= parallel.MIN_MISSING       # a fresh cache lacks them all
    # the helper process compiled every one into the cache; this process compiled none, ahead
    # or while typing the kernel: each signature it asked for was the one foreseen
    assert helped["compiled"] == {name: 0 for name in functions}
    assert all(helped["loaded"][name] >= 1 for name in functions)
    assert helped["digest"] == alone["digest"]


def test_compiling_ahead_leaves_the_kernel_its_own_code_and_changes_no_result(tmp_path, alone):
    ahead = probe("ahead", tmp_path)
    assert ahead["digest"] == alone["digest"]
    # compiled ahead, here or by the helper; nothing was left for the kernel's typing
    assert ahead["compiled"] == ahead["compiled_ahead"]
    for name in ahead["compiled"]:
        assert ahead["compiled"][name] + ahead["loaded"][name] >= 1, name
    # and a warm cache lacks nothing: no helper starts
    assert probe("ahead", tmp_path)["missing"] == 0


def test_the_helpers_a_compile_may_use_share_the_cpus():
    cpus = len(os.sched_getaffinity(0))
    assert parallel.helpers_available() == cpus - 1
    assert parallel.helpers_available(sharing=cpus) == 0
    assert parallel.helpers_available(sharing=10 * cpus) == 0


def test_a_helper_given_nothing_to_do_leaves_at_once(tmp_path):
    (tmp_path / parallel.TASKS).write_bytes(pickle.dumps([]))
    done = subprocess.run([sys.executable, "-m", "pipeline.compiler.parallel", str(tmp_path), str(os.getpid())],
                          cwd=ROOT, capture_output=True, timeout=60)
    assert done.returncode == 0, done.stderr.decode()


def test_kernels_compile_with_the_garbage_collector_paused(tmp_path, monkeypatch):
    """numba's objects live until its compile ends, so they bring on full collections over the
    whole process (pipeline/heap.py): no collection runs while a kernel and its block functions
    compile, and the collector is as it was before afterwards."""
    from pipeline.heap import collector_paused
    from pipeline.runtime import Session
    from pipeline.validation import load_model
    monkeypatch.setenv("REHABFLOW_CACHE_DIR", str(tmp_path))         # nothing cached: it compiles
    compiling, collections = [False], []

    def note(phase, info):
        if phase == "start" and compiling[0]:
            collections.append(info["generation"])
    real_load_kernel = parallel.load_kernel

    def load_kernel(*args, **kwargs):
        compiling[0] = True
        try:
            return real_load_kernel(*args, **kwargs)
        finally:
            compiling[0] = False
    monkeypatch.setattr(parallel, "load_kernel", load_kernel)
    model = load_model({"graph": "paused", "rate": 1000, "frame": 10,
                        "blocks": {"wave": {"type": "sine_wave", "frequency": 3.0},
                                   "twice": {"type": "gain", "gain": 2.0}},
                        "wires": ["wave -> twice"]})
    gc.callbacks.append(note)
    try:
        session = Session(model, taps=[])
    finally:
        gc.callbacks.remove(note)
    assert session.startup["cached"] is False
    assert collections == []
    assert gc.isenabled()
    gc.disable()                     # paused by its caller, it stays paused
    try:
        with collector_paused():
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()
