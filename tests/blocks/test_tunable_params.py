"""Every tunable parameter of every block type may change while a session runs: a new value
taken mid-run keeps the block's ports and the sizes of its data and state (so the kernel's
memory), and the run with the change is frame-size invariant like every other run (the change
takes effect at its sample, whatever the frames). The examples are those of the frame-
invariance test (tests/blocks/<domain>/examples.py), the first of each block type."""
import math

import numpy as np
import pytest

from pipeline.block import REQUIRED
from pipeline.changes import ParamChange
from pipeline.registry import load_library
from pipeline.runtime import Session
from pipeline.validation import load_model
from tests.blocks.test_every_block import EXAMPLES, graph_of


def first_examples() -> list:
    seen, out = set(), []
    for _, type_name, ex in EXAMPLES:
        if type_name not in seen:
            seen.add(type_name)
            out.append((type_name, ex))
    return out


CASES = [(type_name, spec.name, ex) for type_name, ex in first_examples()
         for spec in load_library()[type_name].params if spec.tunable]


def another_value(spec, value):
    """A value near `value` of the parameter's kind: 90% of it, 0.1 (1 for an integer) from 0,
    ±1e6 for an infinite limit."""
    def near(x):
        if not math.isfinite(x):
            return math.copysign(1e6, x)
        return 0.9 * x if x else 0.1
    if spec.kind == "int":
        return int(value) + 1
    if spec.kind in ("vector", "matrix"):
        return [near(float(x)) for x in np.ravel(value)] if np.ndim(value) else near(float(value))
    return near(float(value))


def test_there_are_tunable_parameters_and_every_one_has_an_example():
    types = load_library()
    tunable = {(t, p.name) for t, cls in types.items() for p in cls.params if p.tunable}
    assert len(tunable) >= 30
    assert {(t, p) for t, p, _ in CASES} == tunable


@pytest.mark.parametrize("type_name, param, ex", CASES, ids=[f"{t}.{p}" for t, p, _ in CASES])
def test_a_tunable_parameter_changes_mid_run_keeping_memory_and_frame_invariance(type_name, param, ex):
    spec = load_library()[type_name].param(param)
    current = ex["params"].get(param, spec.default)
    assert current is not REQUIRED
    samples = ex["samples"]
    change = ParamChange(samples // 2 + 1, "dut", param, another_value(spec, spec.coerce(current)))
    model = load_model(graph_of(type_name, ex))
    runs = [Session(model, frame=frame).run(samples, changes=[change]).signals
            for frame in (1, 7, samples + 3)]
    for other in runs[1:]:
        for name, data in runs[0].items():
            assert data.tobytes() == other[name].tobytes(), f"{name} depends on the frames"
