"""The JSON Schema of graph files (`rehabflow schema`), generated from the block registry.

It must be a valid Draft 2020-12 schema, accept every shipped graph, name every block type with
its parameters, and reject what validation rejects about a single block: unknown keys,
misspelt parameters, values of the wrong type or out of range. Where it can judge a parameter
value at all, it must agree with the engine's own check (Param.coerce): an editor must neither
flag a value the engine accepts nor pass one it refuses.
"""
import json
import math
from pathlib import Path

import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.block import ParamTypeError
from pipeline.cli import main as cli_main
from pipeline.validation import coerce_param
from pipeline.registry import load_library
from pipeline.schema import graph_schema
from pipeline.graph import load_file, load_text, plain_data

ROOT = Path(__file__).resolve().parents[2]
GRAPH_FILES = sorted(p for p in (ROOT / "graphs").rglob("*.yaml")
                     if isinstance(load_file(p).data, dict) and "graph" in load_file(p).data)
VALID_FILES = sorted(p for p in (ROOT / "tests" / "bad_graphs" / "valid").rglob("*.yaml")
                     if "graph" in load_file(p).data)


@pytest.fixture(scope="module")
def schema():
    return graph_schema()


@pytest.fixture(scope="module")
def validator(schema):
    return jsonschema.Draft202012Validator(schema)


def graph(**blocks) -> dict:
    return {"graph": "g", "rate": 1000, "blocks": blocks, "wires": []}


def variant(schema, type_name: str) -> dict:
    """The `then` part of the schema that applies to blocks of one type."""
    block = schema["properties"]["blocks"]["additionalProperties"]
    for part in block["allOf"]:
        if part["if"]["properties"]["type"].get("const") == type_name:
            return part["then"]
    raise AssertionError(f"no schema for block type {type_name}")


def test_the_command_prints_a_valid_draft_2020_12_schema(capsys, tmp_path):
    assert cli_main(["schema"]) == 0
    printed = json.loads(capsys.readouterr().out)
    jsonschema.Draft202012Validator.check_schema(printed)
    assert printed["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    out = tmp_path / "rehabflow.schema.json"
    assert cli_main(["schema", "-o", str(out)]) == 0
    assert json.loads(out.read_text()) == printed


@pytest.mark.parametrize("path", GRAPH_FILES + VALID_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_graph_validates_against_the_schema(validator, path):
    data = plain_data(load_file(path).data)
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(data)]
    assert not errors, errors


def test_the_shipped_graphs_are_found():
    names = {p.name for p in GRAPH_FILES}
    assert {"basics_demo.yaml", "emg_intent.yaml", "emg_intent_chain.yaml"} <= names


def test_every_block_type_appears_with_its_parameters(schema):
    block = schema["properties"]["blocks"]["additionalProperties"]
    types = load_library()
    assert set(block["properties"]["type"]["anyOf"][0]["enum"]) == set(types)
    for name, cls in types.items():
        then = variant(schema, name)
        assert set(then["properties"]) == {"type", "rate", "doc"} | {p.name for p in cls.params}, name
        assert then["additionalProperties"] is False
        assert set(then["required"]) == {"type"} | {p.name for p in cls.params if p.required}
        assert then["description"] == cls.summary()


def test_an_unknown_block_key_fails(validator):
    g = graph(src={"type": "sine_wave", "frequency": 2.0, "colour": "red"})
    assert not validator.is_valid(g)


def test_a_misspelt_parameter_fails(validator):
    assert validator.is_valid(graph(lp={"type": "butter_lowpass", "cutoff": 10.0}))
    assert not validator.is_valid(graph(lp={"type": "butter_lowpass", "cutof": 10.0}))


def test_a_wrong_typed_parameter_fails(validator):
    assert not validator.is_valid(graph(lp={"type": "butter_lowpass", "cutoff": 10.0, "order": "two"}))
    assert not validator.is_valid(graph(s={"type": "sum", "signs": 3}))
    assert not validator.is_valid(graph(g={"type": "gain", "gain": {"k": 1}}))


def test_an_out_of_range_parameter_fails(validator):
    assert not validator.is_valid(graph(lp={"type": "butter_lowpass", "cutoff": 10.0, "order": 0}))
    assert not validator.is_valid(graph(lp={"type": "butter_lowpass", "cutoff": -1.0}))


def test_unknown_types_and_top_level_keys_fail(validator):
    assert not validator.is_valid(graph(g={"type": "gian"}))
    assert not validator.is_valid({**graph(), "wire": []})
    assert not validator.is_valid({"graph": "g", "blocks": {}})          # no rate
    assert validator.is_valid(graph(sub={"type": "chains/stage.yaml", "k": 2}))


def test_references_are_accepted_wherever_a_value_is(validator):
    g = graph(g={"type": "gain", "gain": "${kp}", "rate": "${rate}"},
              v={"type": "gain", "gain": ["${a}", 2.0]})
    assert validator.is_valid(g), [e.message for e in validator.iter_errors(g)]


# ---------------------------------------------- agreement with the engine, per parameter
PARAMS = [(name, p) for name, cls in sorted(load_library().items()) for p in cls.params
          if p.kind != "data"]
# JSON, which the schema describes, has no NaN or infinity (YAML's .nan, .inf): not compared
NUMBERS = (st.integers(-10**6, 10**6) | st.floats(allow_nan=False, allow_infinity=False)
           | st.sampled_from([0, 1, 2.0, -0.5, 20, 21]))
VALUES = st.recursive(st.none() | st.booleans() | NUMBERS | st.text(max_size=6),
                      lambda inner: (st.lists(inner, max_size=3)
                                     | st.dictionaries(st.text(max_size=3), inner, max_size=2)),
                      max_leaves=6)


def engine_accepts(param, value) -> bool:
    """Whether validation accepts the value (as load_model converts it)."""
    try:
        coerce_param(param, value)
    except ParamTypeError:
        return False
    return True


def ragged(value) -> bool:
    """A list of rows of different lengths: a rule a JSON Schema cannot state."""
    rows = [r if isinstance(r, list) else [r] for r in value] if isinstance(value, list) else []
    return len({len(r) for r in rows}) > 1 or any(r == [] for r in rows)


def test_integers_beyond_64_bits_are_refused():
    limit = load_library()["delay"].param("length")   # an int with no finite upper bound
    for value in (2 ** 63, 1e30, -(2 ** 63) - 1):
        with pytest.raises(ParamTypeError):
            coerce_param(limit, value)
    assert coerce_param(limit, 2 ** 62) == 2 ** 62


@pytest.mark.parametrize("type_name, param", PARAMS, ids=[f"{t}.{p.name}" for t, p in PARAMS])
@settings(max_examples=15, deadline=None)
@given(value=VALUES)
def test_schema_and_engine_agree_on_each_parameter(schema, type_name, param, value):
    prop = variant(schema, type_name)["properties"][param.name]
    by_schema = jsonschema.Draft202012Validator(prop).is_valid(value)
    by_engine = engine_accepts(param, value)
    if param.kind == "matrix" and ragged(value):
        assert not by_engine
        return
    assert by_schema == by_engine, (f"{type_name}.{param.name} = {value!r}: "
                                    f"schema {'accepts' if by_schema else 'rejects'}, "
                                    f"engine {'accepts' if by_engine else 'rejects'}")


@pytest.mark.parametrize("type_name, param", PARAMS, ids=[f"{t}.{p.name}" for t, p in PARAMS])
def test_schema_and_engine_agree_on_the_default_and_the_range_edges(schema, type_name, param):
    prop = variant(schema, type_name)["properties"][param.name]
    check = jsonschema.Draft202012Validator(prop).is_valid
    candidates = [{"a": 1}, "text", True, None]
    if not param.required:
        default = param.default.tolist() if hasattr(param.default, "tolist") else param.default
        candidates.append(list(default) if isinstance(default, tuple) else default)
    interval = param.interval
    if interval is not None:
        for edge in (interval.lo, interval.hi):
            if not math.isinf(edge):
                candidates += [edge, edge - 1, edge + 1, edge - 0.5, edge + 0.5]
    for value in candidates:
        assert check(value) == engine_accepts(param, value), f"{type_name}.{param.name} = {value!r}"


def test_a_loaded_value_and_its_yaml_text_agree():
    # the schema sees what the YAML 1.2 loader gives: `on` is text, 2e3 a number
    data = load_text("a: on\nb: 2e3\nc: ${x}\n", "<t>").data
    assert plain_data(data) == {"a": "on", "b": 2000.0, "c": "${x}"}
