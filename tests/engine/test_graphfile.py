"""Reading graph files: positions, YAML 1.2 scalars, ${name}, subsystems, --set, profiles, nodes.

Expected values are written out by hand from the YAML text of each test (columns counted in
the text itself), never taken from the loader.
"""
import math
import textwrap
from pathlib import Path

import pytest

from pipeline.errors import UserError
from pipeline.graph import Ref, Template, load_graph, load_text, parse_overrides, parse_plain_scalar
from pipeline.validation import load_model


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
    return path


def column_of(text: str, needle: str, line: int) -> int:
    """1-based column of needle in the given 1-based line of text (the test's own count)."""
    return text.splitlines()[line - 1].index(needle) + 1


def messages(exc_info) -> str:
    return "\n".join(exc_info.value.messages)


# ------------------------------------------------------------------------ positions
def test_unquoted_references_in_flow_mappings_keep_exact_columns():
    text = "blocks:\n  law: {type: gain, gain: ${k1}, rate: 20, doc: ${ note.text }}\n"
    doc = load_text(text, "t.yaml")
    law = doc.data["blocks"]["law"]
    assert law == {"type": "gain", "gain": Ref("k1"), "rate": 20, "doc": Ref("note.text")}
    loc = doc.loc(("blocks", "law", "gain"))
    assert (loc.line, loc.col, loc.length) == (2, column_of(text, "${k1}", 2), len("${k1}"))
    # the values after a reference are where they are written: the rewrite kept the length
    assert doc.loc(("blocks", "law", "rate")).col == column_of(text, "20", 2)
    assert doc.key_loc(("blocks", "law", "doc")).col == column_of(text, "doc:", 2)
    loc = doc.loc(("blocks", "law", "doc"))
    assert (loc.col, loc.length) == (column_of(text, "${ note", 2), len("${ note.text }"))


def test_references_inside_lists_and_strings():
    doc = load_text('v: [${a}, 2, ${b}]\nd: "gain ${kp} at ${hz} Hz"\nq: \'${kp}\'\n', "t.yaml")
    assert doc.data["v"] == [Ref("a"), 2, Ref("b")]
    assert doc.data["d"] == Template(("gain ", Ref("kp"), " at ", Ref("hz"), " Hz"))
    assert doc.data["q"] == Ref("kp")          # quoted, it is still a reference
    assert doc.loc(("v", 2)).col == len("v: [${a}, 2, ") + 1


def test_a_reference_cannot_be_a_key():
    with pytest.raises(UserError) as info:
        load_text("${name}: 1\n", "t.yaml")
    assert "may stand for a value, not a key" in messages(info)


# ------------------------------------------------------------------ YAML 1.2 scalars
@pytest.mark.parametrize("text, value", [
    ("true", True), ("false", False), ("True", True), ("FALSE", False),
    ("on", "on"), ("off", "off"), ("yes", "yes"), ("no", "no"), ("y", "y"),   # 1.1 booleans: text
    ("2e3", 2000.0), ("1e-3", 0.001), ("-1.5E+2", -150.0), (".5", 0.5), ("1.", 1.0),
    ("010", 10), ("+7", 7), ("-0", 0), ("0x1F", 31), ("0o17", 15),
    ("1_000", "1_000"), ("0b101", "0b101"), ("12:30", "12:30"),                 # 1.1 forms: text
    ("~", None), ("null", None), ("", None),
])
def test_plain_scalars_follow_yaml_1_2(text, value):
    got = parse_plain_scalar(text)
    assert got == value and type(got) is type(value)


def test_special_floats_and_quoted_scalars():
    doc = load_text("a: .inf\nb: -.Inf\nc: .nan\nd: '2e3'\ne: \"true\"\nf: 2e3\n", "t.yaml")
    assert doc.data["a"] == math.inf and doc.data["b"] == -math.inf and math.isnan(doc.data["c"])
    assert doc.data["d"] == "2e3" and doc.data["e"] == "true" and doc.data["f"] == 2000.0


def test_duplicate_keys_are_errors_that_name_both_places():
    text = "blocks:\n  g: {type: gain}\n  h: {type: gain}\n  g: {type: sum}\n"
    with pytest.raises(UserError) as info:
        load_text(text, "t.yaml")
    (d,) = info.value.diagnostics
    assert d.message == "duplicate key 'g' (first defined at line 2)"
    assert (d.loc.line, d.loc.col) == (4, 3)
    # keep_going: the first value stays, the mistake is kept for the caller
    doc = load_text(text, "t.yaml", keep_going=True)
    assert doc.data["blocks"]["g"] == {"type": "gain"}
    assert [p.message for p in doc.problems] == [d.message]


def test_duplicate_keys_inside_a_flow_mapping():
    with pytest.raises(UserError) as info:
        load_text("g: {type: gain, gain: 1, gain: 2}\n", "t.yaml")
    assert info.value.diagnostics[0].loc.col == len("g: {type: gain, gain: 1, ") + 1


# ------------------------------------------------------------------------ subsystems
STAGE = """
    graph: stage
    rate: 1000
    params:
      k: 2.0
      cutoff: 50.0
    inputs: [u]
    outputs: [y]
    blocks:
      amp: {type: gain, gain: ${k}}
      lp:  {type: butter_lowpass, cutoff: ${cutoff}}
    wires:
      - u -> amp -> lp -> y
"""

PAIR = """
    graph: pair
    rate: 1000
    params:
      gain: 1.0
    inputs: [u]
    outputs: [left, right]
    blocks:
      a: {type: stage.yaml, k: ${gain}}
      b: {type: stage.yaml, k: 3.0, cutoff: 20.0}
    wires:
      - u -> a -> left
      - u -> b -> right
"""


@pytest.fixture
def chains(tmp_path):
    write(tmp_path, "chains/stage.yaml", STAGE)
    write(tmp_path, "chains/pair.yaml", PAIR)
    return tmp_path


def top(folder, blocks: str, wires: str, extra: str = "") -> Path:
    text = f"graph: top\nrate: 1000\n{extra}blocks:\n{blocks}wires:\n{wires}"
    return write(folder, "top.yaml", text)


def drivers(model) -> dict:
    return {f"{d[0]}.{d[1]}": f"{s[0]}.{s[1]}" for d, s in model.driver.items()}


def test_subsystem_blocks_are_namespaced_and_take_params(chains):
    path = top(chains, "  src: {type: sine_wave}\n  st: {type: chains/stage.yaml, k: 5.0}\n"
                       "  out: {type: gain}\n", "  - src -> st -> out\n")
    flat = load_graph(path)
    assert list(flat.blocks) == ["src", "st.amp", "st.lp", "out"]
    assert flat.blocks["st.amp"].params["gain"].value == 5.0          # given
    assert flat.blocks["st.lp"].params["cutoff"].value == 50.0        # the declared default
    # the value's place is where it was written: the instance line of top.yaml
    loc = flat.blocks["st.amp"].params["gain"].loc
    assert Path(loc.file).name == "top.yaml" and loc.line == 5
    model = load_model(path)
    # Inport/Outport names disappear: the wires run block to block
    assert drivers(model) == {"st.amp.in": "src.out", "st.lp.in": "st.amp.out", "out.in": "st.lp.out"}


def test_a_subsystem_input_fans_out_and_subsystems_nest(chains):
    path = top(chains, "  src: {type: sine_wave}\n  p: {type: chains/pair.yaml, gain: 4.0}\n"
                       "  l: {type: gain}\n  r: {type: gain}\n",
               "  - src -> p.u\n  - p.left -> l\n  - p.right -> r\n")
    model = load_model(path)
    assert set(model.blocks) == {"src", "p.a.amp", "p.a.lp", "p.b.amp", "p.b.lp", "l", "r"}
    d = drivers(model)
    assert d["p.a.amp.in"] == "src.out" and d["p.b.amp.in"] == "src.out"     # fan-out of u
    assert d["l.in"] == "p.a.lp.out" and d["r.in"] == "p.b.lp.out"
    params = {n: b.inst.p for n, b in model.blocks.items()}
    assert params["p.a.amp"].gain.tolist() == [4.0]         # pair's gain → stage's k
    assert params["p.b.amp"].gain.tolist() == [3.0]
    assert params["p.b.lp"].cutoff == 20.0 and params["p.a.lp"].cutoff == 50.0


def test_subsystem_params_take_profile_values(chains):
    write(chains, "profile.yaml", "arm:\n  gain: 7.5\n")
    path = top(chains, "  src: {type: sine_wave}\n  st: {type: chains/stage.yaml, k: ${arm.gain}}\n",
               "  - src -> st\n", extra="profile: profile.yaml\n")
    assert load_graph(path).blocks["st.amp"].params["gain"].value == 7.5


def test_a_subsystem_does_not_see_the_including_graphs_blocks_params(chains):
    # a stage's ${k} is its own param; the top file's --set k does not leak in
    path = top(chains, "  src: {type: sine_wave}\n  st: {type: chains/stage.yaml}\n", "  - src -> st\n")
    flat = load_graph(path, set_args=["k=9"])
    assert flat.blocks["st.amp"].params["gain"].value == 2.0


# ------------------------------------------------------------------------------ --set
def test_set_name_overrides_the_profile(tmp_path):
    write(tmp_path, "p.yaml", "kp: 0.5\nhz: 3\n")
    path = top(tmp_path, "  src: {type: sine_wave, frequency: ${hz}}\n  g: {type: gain, gain: ${kp}}\n",
               "  - src -> g\n", extra="profile: p.yaml\n")
    flat = load_graph(path, set_args=["kp=2.5"])
    assert flat.blocks["g"].params["gain"].value == 2.5
    assert flat.blocks["src"].params["frequency"].value == 3
    assert flat.variables == {"kp": 2.5, "hz": 3}


def test_set_block_param_and_yaml_values(tmp_path):
    path = top(tmp_path, "  src: {type: sine_wave}\n  g: {type: gain, gain: 1.0}\n", "  - src -> g\n")
    flat = load_graph(path, set_args=["g.gain=[1, 2.5]", "src.rate=500", "src.amplitude=2e3"])
    assert flat.blocks["g"].params["gain"].value == [1, 2.5]
    assert flat.blocks["src"].rate.value == 500
    assert flat.blocks["src"].params["amplitude"].value == 2000.0


def test_set_into_a_subsystem_instance(chains):
    path = top(chains, "  src: {type: sine_wave}\n  p: {type: chains/pair.yaml}\n  l: {type: gain}\n"
                       "  r: {type: gain}\n", "  - src -> p\n  - p.left -> l\n  - p.right -> r\n")
    flat = load_graph(path, set_args=["p.gain=6", "p.b.cutoff=15", "p.a.lp.order=4"])
    assert flat.blocks["p.a.amp"].params["gain"].value == 6           # pair's declared param
    assert flat.blocks["p.b.lp"].params["cutoff"].value == 15         # stage b's param
    assert flat.blocks["p.a.lp"].params["order"].value == 4           # one inner block's param


def test_set_mistakes_are_clean_errors(chains):
    path = top(chains, "  src: {type: sine_wave}\n  st: {type: chains/stage.yaml}\n", "  - src -> st\n")
    for args, expected in [(["kp"], "expected NAME=VALUE or BLOCK.PARAM=VALUE"),
                           (["srcc.rate=5"], "--set srcc.rate: no block named 'srcc'"),
                           (["st.kk=1"], "--set st.kk: subsystem 'st' has no parameter 'kk'"),
                           (["a.b=[1"], "is not valid YAML"),
                           (["src.type=gain"], "'type' cannot be overridden"),
                           (["x=${y}"], "cannot be a ${} reference")]:
        with pytest.raises(UserError) as info:
            load_graph(path, set_args=args)
        assert expected in messages(info), (args, messages(info))


def test_parse_overrides_splits_variables_and_block_params():
    variables, params = parse_overrides(["kp=0.5", "lp.cutoff=12", "name=on"])
    assert {k: v.value for k, v in variables.items()} == {"kp": 0.5, "name": "on"}
    assert {k: v.value for k, v in params.items()} == {"lp.cutoff": 12}


# --------------------------------------------------------------------------- profiles
def test_profile_lookup_with_dotted_names_and_templates(tmp_path):
    write(tmp_path, "subjects/s1.yaml", "arm:\n  left: {gain: 1.5}\nname: s1\n")
    path = top(tmp_path, "  src: {type: sine_wave}\n"
                         "  g: {type: gain, gain: ${arm.left.gain}, doc: \"subject ${name}\"}\n",
               "  - src -> g\n", extra="profile: subjects/s1.yaml\n")
    flat = load_graph(path)
    assert flat.blocks["g"].params["gain"].value == 1.5
    assert flat.blocks["g"].params["gain"].written == "${arm.left.gain}"
    assert flat.blocks["g"].doc == "subject ${name}"      # doc is text, kept as written


def test_profile_option_replaces_the_graphs_profile(tmp_path):
    write(tmp_path, "a.yaml", "kp: 1.0\n")
    other = write(tmp_path, "b.yaml", "kp: 2.0\n")
    path = top(tmp_path, "  src: {type: sine_wave}\n  g: {type: gain, gain: ${kp}}\n",
               "  - src -> g\n", extra="profile: a.yaml\n")
    assert load_graph(path).blocks["g"].params["gain"].value == 1.0
    assert load_graph(path, profile=str(other)).blocks["g"].params["gain"].value == 2.0


def test_a_profile_value_cannot_refer_to_another(tmp_path):
    write(tmp_path, "p.yaml", "a: 1\nb: ${a}\n")
    path = top(tmp_path, "  src: {type: sine_wave}\n  g: {type: gain, gain: ${b}}\n",
               "  - src -> g\n", extra="profile: p.yaml\n")
    with pytest.raises(UserError) as info:
        load_model(path)
    assert info.value.messages == ["profile value 'b' refers to a ${name}; profile values are plain values"]


def test_a_graphs_own_params_are_defaults_when_it_runs_alone(tmp_path):
    path = write(tmp_path, "alone.yaml", """
        graph: alone
        rate: 100
        params: {kp: 0.25}
        blocks:
          src: {type: sine_wave}
          g: {type: gain, gain: ${kp}}
        wires: [src -> g]
    """)
    assert load_graph(path).blocks["g"].params["gain"].value == 0.25
    assert load_graph(path, set_args=["kp=4"]).blocks["g"].params["gain"].value == 4


# ------------------------------------------------------------------------------ nodes
def test_nodes_default_to_one_and_list_subsystem_instances(chains):
    blocks = "  src: {type: sine_wave}\n  st: {type: chains/stage.yaml}\n  out: {type: gain}\n"
    wires = "  - src -> st -> out\n"
    assert load_model(top(chains, blocks, wires)).nodes == {"main": ["src", "st.amp", "st.lp", "out"]}
    path = top(chains, blocks, wires, extra="")
    path.write_text(path.read_text() + "nodes:\n  acquire: [src]\n  process: [st, out]\n")
    model = load_model(path)
    assert model.nodes == {"acquire": ["src"], "process": ["st.amp", "st.lp", "out"]}
    assert model.blocks["st.lp"].node == "process"


def test_a_node_can_name_one_block_of_an_instance(chains):
    path = top(chains, "  src: {type: sine_wave}\n  st: {type: chains/stage.yaml}\n",
               "  - src -> st\n")
    path.write_text(path.read_text() + "nodes:\n  a: [src, st.amp]\n  b: [st.lp]\n")
    assert load_model(path).nodes == {"a": ["src", "st.amp"], "b": ["st.lp"]}


def test_a_block_left_out_of_the_nodes_is_an_error(chains):
    path = top(chains, "  src: {type: sine_wave}\n  st: {type: chains/stage.yaml}\n", "  - src -> st\n")
    path.write_text(path.read_text() + "nodes:\n  a: [src]\n")
    with pytest.raises(UserError) as info:
        load_model(path)
    assert info.value.messages == ["block 'st' is in no node"]     # the instance, once


def test_set_reaches_into_a_mapping_profile_value(tmp_path):
    (tmp_path / "p.yaml").write_text("reach: {gain: 2.0, other: 1}\n")
    (tmp_path / "g.yaml").write_text(
        "graph: nested\nrate: 10\nprofile: p.yaml\n"
        "blocks:\n  c: {type: constant, value: 1.0}\n  g: {type: gain, gain: ${reach.gain}}\n"
        "wires:\n  - c -> g\n")
    assert float(load_model(tmp_path / "g.yaml").blocks["g"].inst.p.gain[0]) == 2.0
    model = load_model(tmp_path / "g.yaml", set_args=["reach.gain=5"])
    assert float(model.blocks["g"].inst.p.gain[0]) == 5.0
    # a block of that name still takes precedence: g.gain is the block parameter
    model = load_model(tmp_path / "g.yaml", set_args=["g.gain=7"])
    assert float(model.blocks["g"].inst.p.gain[0]) == 7.0
