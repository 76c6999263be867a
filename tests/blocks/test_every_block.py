"""Every block type has examples, and every example is frame-size invariant (design: semantics 2).

Each domain lists examples in tests/blocks/<domain>/examples.py (EXAMPLES = {type: [example,
...]}, see tests/blocks/signal/examples.py). Each example runs as one block fed by
from_workspace sources, with frames of 1, 2, 3, 7, 13 samples and one frame longer than the
run, and every signal must be bit-identical; hypothesis then draws more frame lengths. The
kernel does not depend on the frame length, so each example compiles once.
"""
import importlib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.registry import load_library
from pipeline.testing import block_graph, frame_invariance, run_graph

HERE = Path(__file__).resolve().parent


def load_examples() -> list[tuple[str, str, dict]]:
    """(id, type, example) for every example of every domain's examples.py."""
    found = []
    for path in sorted(HERE.glob("*/examples.py")):
        module = importlib.import_module(f"tests.blocks.{path.parent.name}.examples")
        for type_name, examples in module.EXAMPLES.items():
            for i, ex in enumerate(examples):
                found.append((f"{type_name}-{i}", type_name, ex))
    return found


EXAMPLES = load_examples()
IDS = [e[0] for e in EXAMPLES]


def graph_of(type_name: str, ex: dict) -> dict:
    return block_graph(type_name, ex.get("params"), ex.get("inputs"), rate=ex.get("rate", 1000.0),
                       block_rate=ex.get("block_rate"), input_rates=ex.get("input_rates"))


def test_every_registered_block_type_has_an_example():
    types = load_library()
    covered = {type_name for _, type_name, _ in EXAMPLES}
    missing = sorted(set(types) - covered, key=lambda t: (types[t].domain, t))
    assert not missing, ("block types with no example in tests/blocks/<domain>/examples.py: "
                         + ", ".join(f"{t} ({types[t].domain})" for t in missing))


def test_every_example_names_a_registered_block_type():
    unknown = sorted({t for _, t, _ in EXAMPLES} - set(load_library()))
    assert not unknown, f"examples for block types that are not registered: {', '.join(unknown)}"


@pytest.mark.parametrize("type_name, ex", [e[1:] for e in EXAMPLES], ids=IDS)
def test_outputs_are_bit_identical_for_every_frame_length(type_name, ex):
    if type_name not in load_library():
        pytest.skip(f"{type_name} is not registered (reported by the test above)")
    samples = ex["samples"]
    ok, why = frame_invariance(graph_of(type_name, ex), samples, frames=(1, 2, 3, 7, 13, samples + 3))
    assert ok, why


_reference: dict[str, dict] = {}


def reference(index: int) -> dict:
    """The example's signals with the whole run in one frame (computed once per example)."""
    key, type_name, ex = EXAMPLES[index]
    if key not in _reference:
        _reference[key] = run_graph(graph_of(type_name, ex), ex["samples"], frame=ex["samples"])
    return _reference[key]


RUNNABLE = [i for i, (_, t, _) in enumerate(EXAMPLES) if t in load_library()]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_random_frame_lengths_give_the_same_bits(data):
    index = data.draw(st.sampled_from(RUNNABLE), label="example")
    key, type_name, ex = EXAMPLES[index]
    frame = data.draw(st.integers(1, ex["samples"] + 5), label="frame")
    expect = reference(index)
    got = run_graph(graph_of(type_name, ex), ex["samples"], frame=frame)
    for name, signal in expect.items():
        other = got[name]
        same = signal.shape == other.shape and signal.tobytes() == other.tobytes()
        assert same, f"{key}: {name} differs with frame {frame} (vs one frame for the whole run)"
