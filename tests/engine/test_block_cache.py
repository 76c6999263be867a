"""A block's compiled functions are compiled once per signature and kept on disk
(pipeline.compiler.cache.cache_block_functions): a new graph of known block types, in a new
process, compiles only its kernel's own code; an edit anywhere in the block library (whose
helpers a block function inlines) compiles them again. The kernels link them as they were
before numba's O3 passes (pipeline.block.inlining), whether just compiled or from the cache."""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json, os, sys
import pipeline.block.function_cache as function_cache
import pipeline.block.inlining as inlining
if len(sys.argv) > 2:                      # as if a block file had been edited
    function_cache.library_hash = lambda: sys.argv[2]
if os.environ.get("PROBE_ENV_PREFIX"):     # as if numba named the environments otherwise
    inlining.ENV_PREFIX = os.environ["PROBE_ENV_PREFIX"]
from pipeline.validation import load_model
from pipeline.runtime import Session
import pipeline.compiler.parallel as parallel
parallel.compile_ahead = lambda plans, helpers=None: 0   # the kernel's typing alone (test_parallel_compile.py: ahead)
session = Session(load_model(json.loads(sys.argv[1])))
functions, linking, wrappers = {}, {}, {}
for node in session.nodes.values():
    for cls in node.plan.block_classes():
        for name in cls.functions():
            dispatcher = cls.compiled_function(name).dispatcher
            stats = dispatcher.stats
            functions[f"{cls.type}.{name}"] = [sum(stats.cache_hits.values()), sum(stats.cache_misses.values())]
            for result in dispatcher.overloads.values():
                library = result.library
                own = [fn.name for fn in library._final_module.functions if not fn.is_declaration]
                linked = library._get_module_for_linking()
                optimised = linked.clone()                # as numba's O3 passes would have left it
                for fn in optimised.functions:
                    if not fn.is_declaration:
                        fn.linkage = "external"           # kept: nothing in the module calls them
                passes, builder = library.codegen._module_pass_manager()
                passes.run(optimised, builder)
                linking[f"{cls.type}.{name}"] = {"own": own, "linked": "vector.body" in str(linked),
                                                 "optimised": "vector.body" in str(optimised)}
                wrappers[f"{cls.type}.{name}"] = [fn.name for fn in library._final_module.functions
                                                  if fn.name.startswith(("_ZN7cpython", "cfunc."))]
kernels = [result.library for node in session.nodes.values() for result in node.kernel.function.overloads.values()]
outputs = {name: [float(x) for x in values] for name, values in session.run(50).signals.items()}
print(json.dumps({"kernel_cached": session.startup["cached"], "functions": functions, "linking": linking,
                  "wrappers": wrappers, "outputs": outputs,
                  "kernel_copies": [hasattr(library, "module_before_o3") for library in kernels]}))
"""


def graph(order: list[str]) -> dict:
    """A chain of the same three block types; `order` wires them differently (another kernel)."""
    blocks = {"ref": {"type": "sine_wave", "frequency": 2.0}, "g": {"type": "gain", "gain": 0.5},
              "d": {"type": "unit_delay"}}
    return {"graph": "chain_" + "_".join(order), "rate": 1000, "frame": 10, "blocks": blocks,
            "wires": [" -> ".join(["ref"] + order)]}


def probe(model: dict, cache_dir: Path, *extra, env_prefix: str = "") -> dict:
    env = dict(os.environ, REHABFLOW_CACHE_DIR=str(cache_dir), PROBE_ENV_PREFIX=env_prefix)
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps(model), *extra], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_a_new_graph_of_known_blocks_loads_their_functions_from_the_cache(tmp_path):
    first = probe(graph(["g", "d"]), tmp_path)
    assert not first["kernel_cached"]
    assert first["functions"] and all(hits == 0 and misses >= 1 for hits, misses in first["functions"].values())
    second = probe(graph(["d", "g"]), tmp_path)              # another kernel, the same blocks
    assert not second["kernel_cached"]
    assert second["functions"].keys() == first["functions"].keys()
    assert all(hits >= 1 and misses == 0 for hits, misses in second["functions"].values()), second
    # the files live under the library's hash
    from pipeline.block.function_cache import library_hash
    assert list((tmp_path / "functions" / library_hash()).rglob("*.nbi"))


def test_an_edit_of_the_block_library_compiles_the_functions_again(tmp_path):
    probe(graph(["g", "d"]), tmp_path)
    edited = probe(graph(["d", "g"]), tmp_path, "0" * 20)
    assert all(hits == 0 and misses >= 1 for hits, misses in edited["functions"].values()), edited


def test_kernels_link_block_functions_as_they_were_before_numbas_o3_passes(tmp_path):
    """Optimised alone, a block function's loops are vectorised for any width; the kernel must
    get the function before that, to optimise it once with the widths it knows. And nothing is
    optimised or turned into machine code for the function alone: no one would run it."""
    compiled = probe(graph(["g", "d"]), tmp_path)
    linking = compiled["linking"]
    vectorised_by_o3 = [name for name, seen in linking.items() if seen["optimised"]]
    assert vectorised_by_o3, linking                  # the check below could not fail without one
    assert not any(seen["linked"] for seen in linking.values()), linking
    assert all(seen["own"] == [] for seen in linking.values()), linking     # no code of its own
    assert compiled["kernel_copies"] == [False]           # a kernel is linked into nothing: no copy kept
    cached = probe(graph(["d", "g"]), tmp_path)           # the functions now come from the cache
    assert all(hits >= 1 for hits, _ in cached["functions"].values())
    assert not any(seen["linked"] for seen in cached["linking"].values()), cached["linking"]


def test_without_environments_to_keep_a_block_function_is_compiled_whole_as_numba_does(tmp_path):
    """The linking-only library keeps the environment globals numba's set_env writes to; if a
    numba release named them otherwise, it would write to address 0. Then the function's module
    is optimised and generated whole instead, and the kernel computes the same samples."""
    linked_only = probe(graph(["g", "d"]), tmp_path / "linked-only")
    whole = probe(graph(["g", "d"]), tmp_path / "whole", env_prefix="_ZN_no_such_environment")
    assert all(seen["own"] == [] for seen in linked_only["linking"].values()), linked_only["linking"]
    assert all(seen["own"] for seen in whole["linking"].values()), whole["linking"]
    assert not any(seen["linked"] for seen in whole["linking"].values())   # still linked before O3
    assert whole["outputs"] and whole["outputs"] == linked_only["outputs"]


def test_block_functions_are_compiled_for_kernels_only(tmp_path):
    """numba builds a block function no entry point from Python or C (its wrappers were a fifth
    of the functions' compile); calling one from Python says so instead of crashing."""
    compiled = probe(graph(["g", "d"]), tmp_path)
    assert compiled["wrappers"] and not any(compiled["wrappers"].values()), compiled["wrappers"]
    from blocks.signal.gain import Gain
    with pytest.raises(TypeError, match="Gain.step runs in a node's kernel only"):
        Gain.step(1.0, 2.0, 3.0)


HELPER_PROBE = """
import numpy as np
from blocks.plant.recruitment import TABLE2_BETA, TABLE2_KNOT, spline
value = spline(np.array(TABLE2_BETA), TABLE2_KNOT, 200.0)
print(value, sum(spline.stats.cache_hits.values()), sum(spline.stats.cache_misses.values()))
"""


def test_a_helper_called_from_python_is_cached_with_the_block_functions(tmp_path):
    """compiled_helper(cache=True): kept under the library's hash in rehabflow's cache folder
    (an edit of another file it inlines starts a new folder), never beside the source."""
    env = dict(os.environ, REHABFLOW_CACHE_DIR=str(tmp_path))
    env.pop("NUMBA_CACHE_DIR", None)
    began = time.time()
    runs = [subprocess.run([sys.executable, "-c", HELPER_PROBE], cwd=ROOT, env=env, capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    from blocks.plant.recruitment import TABLE2_BETA, TABLE2_KNOT
    from pipeline.block.function_cache import library_hash
    d = 200.0 - TABLE2_KNOT             # eq. 12 by hand
    b = TABLE2_BETA
    assert float(runs[0][0]) == pytest.approx(b[0] * abs(d) ** 3 + b[1] + b[2] * 200.0 + b[3] * 200.0 ** 2
                                              + b[4] * 200.0 ** 3, rel=1e-12)
    assert runs[0][1:] == ["0", "1"] and runs[1][1:] == ["1", "0"]      # compiled, then loaded
    assert list((tmp_path / "functions" / library_hash()).rglob("recruitment.spline-*.nbi"))
    beside_the_source = [p for p in (ROOT / "blocks").rglob("recruitment.spline-*.nbi") if p.stat().st_mtime >= began]
    assert not beside_the_source
