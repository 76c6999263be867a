"""Runtime: stopping, kernel cache, failures named by block, the CLI run/save path."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import pytest

from pipeline.validation import load_model
from pipeline.runtime import RunFailure, Session
from pipeline.testing import run_graph

ROOT = Path(__file__).resolve().parents[2]


def stop_graph(stop_at):
    k = np.arange(50)
    return {"graph": "stop", "rate": 10, "frame": 8,
            "blocks": {"x": {"type": "from_workspace", "data": k.astype(float)},
                       "flag": {"type": "from_workspace", "data": (k == stop_at).astype(float)},
                       "halt": {"type": "stop_simulation"}},
            "wires": ["flag -> halt"]}


def test_stop_simulation_ends_the_run_after_the_flagged_sample():
    for frame in (1, 5, 8, 100):
        signals = run_graph(stop_graph(17), 50, frame=frame)
        assert np.array_equal(signals["x.out"], np.arange(18.0))


def test_an_exception_in_the_kernel_names_its_node_and_block():
    # no shipped block raises inside a kernel, so the kernel is replaced by one that does what
    # a raising block's code would: record which block runs (current[0]), then raise
    session = Session(load_model(stop_graph(17)))
    node = session.nodes["main"]
    names = [b.name for b in node.plan.blocks]

    def kernel(k0, n):
        node._current[0] = names.index("halt")
        raise ValueError("a NaN gain")
    node._kernel = kernel
    for run in (lambda: session.run(50), lambda: node.step(0, 8)):   # the frame loop; Node.step
        with pytest.raises(RunFailure) as failure:
            run()
        assert str(failure.value) == "block 'halt' in node 'main' failed: ValueError: a NaN gain"


def test_second_run_loads_the_kernel_from_the_cache(tmp_path):
    env = dict(os.environ, REHABFLOW_CACHE_DIR=str(tmp_path / "cache"))
    code = ("from pipeline.validation import load_model; from pipeline.runtime import Session; "
            "s = Session(load_model('graphs/basics_demo.yaml')); "
            "print('CACHED' if s.startup['cached'] else 'COMPILED')")
    runs = [subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                           text=True, check=True).stdout.strip() for _ in range(2)]
    assert runs == ["COMPILED", "CACHED"]
    # and a parameter change reuses the same kernel: values live in the pools, not the code
    code_set = code.replace("load_model('graphs/basics_demo.yaml')",
                            "load_model('graphs/basics_demo.yaml', set_args=['kp=0.3'])")
    again = subprocess.run([sys.executable, "-c", code_set], cwd=ROOT, env=env, capture_output=True,
                           text=True, check=True).stdout.strip()
    assert again == "CACHED"


def test_changing_a_block_source_changes_the_kernel(tmp_path):
    from pipeline.compiler import plan_node
    model = load_model(ROOT / "graphs" / "basics_demo.yaml")
    source = plan_node(model, "main", [], 10).source
    gain = model.blocks["controller"].cls
    assert f"{gain.type} {gain.__module__} {gain.source_hash()}" in source


def test_cli_run_saves_arrays_with_rates(tmp_path):
    out = tmp_path / "run.npz"
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "run", "graphs/basics_demo.yaml",
                           "--duration", "0.5", "--frame", "7", "--save", str(out),
                           "--set", "kp=0.5"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    data = np.load(out)
    assert data["plant.out"].shape == (500,)
    assert float(data["plant.out@rate"]) == 1000.0
    meta = json.loads(str(data["@meta"]))
    assert meta["graph"] == "basics_demo" and meta["samples"] == 500
    # same numbers as the in-process session with a different frame
    model = load_model(ROOT / "graphs" / "basics_demo.yaml", set_args=["kp=0.5"], frame=50)
    ref = Session(model).run(500).signals
    assert np.array_equal(ref["plant.out"], data["plant.out"])


def test_cli_user_mistakes_exit_1_without_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("graph: b\nrate: 100\nblocks:\n  g: {type: gian}\n")
    for args in (["validate", str(bad)], ["run", str(bad), "--duration", "1"],
                 ["run", "graphs/basics_demo.yaml", "--set", "nosuch.param=1", "--duration", "1"],
                 ["run", "graphs/basics_demo.yaml", "--tap", "plant.nope", "--duration", "1"],
                 ["blocks", "show", "gian"], ["run", str(tmp_path / "missing.yaml")]):
        proc = subprocess.run([sys.executable, "-m", "pipeline.cli", *args], cwd=ROOT,
                              capture_output=True, text=True)
        assert proc.returncode == 1, (args, proc.stdout, proc.stderr)
        assert "Traceback" not in proc.stderr + proc.stdout
        assert "error:" in proc.stderr


def test_parameter_change_takes_effect_at_its_sample_whatever_the_frame():
    from pipeline.changes import ParamChange
    g = {"graph": "chg", "rate": 100,
         "blocks": {"x": {"type": "constant", "value": 1.0}, "g": {"type": "gain", "gain": 2.0},
                    "lp": {"type": "butter_lowpass", "cutoff": 10.0}},
         "wires": ["x -> g -> lp"]}
    change = ParamChange(37, "g", "gain", 5.0)
    outs = []
    for frame in (1, 7, 64):
        session = Session(load_model(g, frame=frame))
        outs.append(session.run(100, changes=[change]).signals)
    for o in outs:
        assert np.array_equal(o["g.out"], np.r_[np.full(37, 2.0), np.full(63, 5.0)])
        assert np.array_equal(o["lp.out"], outs[0]["lp.out"])   # filter state carried across


def test_a_parameter_change_that_is_not_allowed_is_a_user_error():
    from pipeline.errors import UserError
    from pipeline.changes import ParamChange
    g = {"graph": "chg", "rate": 100,
         "blocks": {"x": {"type": "constant", "value": 1.0},
                    "lp": {"type": "butter_lowpass", "cutoff": 10.0}},
         "wires": ["x -> lp"]}
    session = Session(load_model(g))
    for change, message in ((ParamChange(5, "lp", "cutoff", 80.0), "Nyquist"),
                            (ParamChange(5, "lp", "order", 4), "changes the size"),
                            (ParamChange(5, "lp", "cutof", 4), "no parameter 'cutof'")):
        try:
            session.run(10, changes=[change])
        except UserError as exc:
            assert message in exc.render()
        else:
            raise AssertionError(f"{change} was accepted")


def test_schedule_cuts_frames_at_parameter_changes():
    from pipeline.changes import ParamChange
    from pipeline.runtime import Schedule
    changes = [ParamChange(7, "g", "gain", 1.0), ParamChange(25, "g", "gain", 2.0),
               ParamChange(25, "g", "gain", 3.0), ParamChange(0, "g", "gain", 0.5)]
    windows = Schedule(30, 10, changes)       # frames of 10, cut at 7 and 25
    assert list(windows) == [(0, 7), (7, 10), (17, 8), (25, 5)]
    assert len(windows) == 4 and windows[-1] == (25, 5) and windows[1:3] == [(7, 10), (17, 8)]
    assert list(Schedule(0, 10)) == [] and list(Schedule(5, 10)) == [(0, 5)]
