"""Random mutations of valid graphs give a valid graph or a clean error, never a crash.

The valid graphs are the shipped ones (graphs/*.yaml) and the richer ones of
tests/bad_graphs/valid/ (nested subsystems, a profile, several rates and nodes, feedback,
bool signals). Hypothesis mutates one file of a graph (the graph, a subsystem it includes or
its profile) at the text level (delete, duplicate or swap lines, insert characters, change
indentation, truncate) or at the structure level (drop or rename keys, values of other types,
renamed blocks and ports in wires, other block types, other rates, unknown keys, node members
removed). Loading must give a Model or a UserError whose every diagnostic has a message and a
place; a graph that still validates must also lay out every node's arrays (plan_node runs
each block's data() and state()), again with at most a UserError. Kernels are not compiled.
"""
import math
import os
import shutil
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.compiler import plan_node
from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.registry import load_library
from pipeline.graph import load_text, plain_data

ROOT = Path(__file__).resolve().parents[2]
SOURCES = {"graphs": ROOT / "graphs", "valid": ROOT / "tests" / "bad_graphs" / "valid"}
EXAMPLES = int(os.environ.get("REHABFLOW_MUTATION_EXAMPLES", "130"))
MUTATIONS = settings(max_examples=EXAMPLES, deadline=None, print_blob=True,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _valid_graphs() -> list[tuple[str, Path]]:
    found = []
    for name, folder in SOURCES.items():
        for path in sorted(folder.glob("*.yaml")):
            try:
                load_model(path)
            except UserError:
                continue     # a profile, or a subsystem that needs an including graph
            found.append((name, path.relative_to(folder)))
    return found


VALID = _valid_graphs()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A private copy of the graph folders: mutations are written there, never into the repo."""
    root = tmp_path_factory.mktemp("mutations")
    for name, folder in SOURCES.items():
        shutil.copytree(folder, root / name)
    return root


def test_there_are_valid_graphs_to_mutate():
    names = {str(p) for _, p in VALID}
    assert {"basics_demo.yaml", "closed_loop.yaml", "logic.yaml"} <= names, names


# ------------------------------------------------------------------------- checking
def assert_clean(exc: UserError) -> None:
    assert exc.diagnostics, "a UserError without diagnostics"
    for d in exc.diagnostics:
        assert isinstance(d.message, str) and d.message.strip(), d
        assert d.loc is not None and d.loc.file, f"no place for: {d.message}"
        assert d.loc.line >= 1 and d.loc.col >= 1, f"no line:col for: {d.message} ({d.loc})"
        d.render()
    exc.render()


def check(top: Path) -> str:
    """Load the graph; if it validates, lay out every node. 'error' or 'valid'."""
    try:
        model = load_model(top)
    except UserError as exc:
        assert_clean(exc)
        return "error"
    for node in model.nodes:
        try:
            plan_node(model, node, [], model.frame)
        except UserError as exc:
            assert_clean(exc)
            return "error"
    return "valid"


def files_of(workdir: Path, source: str, graph: Path) -> list[Path]:
    """The graph file and every file it reads (subsystems, profile), in the private copy."""
    top = workdir / source / graph
    return [Path(f) for f in load_model(top).flat.files]


# --------------------------------------------------------------------- text mutations
YAML_CHARS = st.sampled_from(list(":-{}[],#&*!|>'\"%@`$ \t\n.0123456789eE+_abcxyz")
                             + ["${", "->", "\u00e9"])


@st.composite
def text_mutation(draw, text: str) -> str:
    lines = text.splitlines(keepends=True) or [""]
    kind = draw(st.sampled_from(["delete", "duplicate", "swap", "insert", "indent", "truncate"]))
    i = draw(st.integers(0, len(lines) - 1))
    if kind == "delete":
        del lines[i]
    elif kind == "duplicate":
        lines.insert(i, lines[i])
    elif kind == "swap":
        j = draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
    elif kind == "insert":
        pos = draw(st.integers(0, len(lines[i])))
        extra = "".join(draw(st.lists(YAML_CHARS | st.characters(exclude_categories=("Cs",)), min_size=1, max_size=4)))
        lines[i] = lines[i][:pos] + extra + lines[i][pos:]
    elif kind == "indent":
        body = lines[i].lstrip(" ")
        lines[i] = draw(st.sampled_from(["", " ", "   ", "\t", "      "])) + body
    else:
        return text[:draw(st.integers(0, len(text)))]
    return "".join(lines)


# ---------------------------------------------------------------- structure mutations
NAMES = st.from_regex(r"[a-z][a-z0-9_]{0,7}", fullmatch=True)
SCALARS = (st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats()
           | st.text(max_size=8) | st.sampled_from(["${kp}", "${nope}", "on", "2e3", "+-", "[]"]))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(NAMES, inner, max_size=3), max_leaves=6)
RATES = st.sampled_from([0, -1, 1, 3, 7, 250, 333, 500, 1000, 2000, 4000, 1e9, 0.5, math.inf,
                         math.nan, "fast", None, True])


def containers(data, path=()):
    """Every (path, mapping or list) in the document."""
    if isinstance(data, (dict, list)):
        yield path, data
        items = data.items() if isinstance(data, dict) else enumerate(data)
        for k, v in items:
            yield from containers(v, path + (k,))


@st.composite
def structure_mutation(draw, text: str) -> str:
    data = plain_data(load_text(text, "<mutated>").data)
    if not isinstance(data, dict):
        return text
    kind = draw(st.sampled_from(["drop", "rename", "retype_value", "wire", "block_type", "rate",
                                 "unknown_key", "node_member"]))
    blocks = data.get("blocks") if isinstance(data.get("blocks"), dict) else {}
    specs = [b for b in blocks.values() if isinstance(b, dict)]
    wires = data.get("wires") if isinstance(data.get("wires"), list) else []
    nodes = data.get("nodes") if isinstance(data.get("nodes"), dict) else {}
    mappings = [(p, c) for p, c in containers(data) if isinstance(c, dict) and c]
    anything = [(p, c) for p, c in containers(data) if c]

    if kind == "drop" and mappings:
        _, m = draw(st.sampled_from(mappings))
        del m[draw(st.sampled_from(sorted(m)))]
    elif kind == "rename" and mappings:
        _, m = draw(st.sampled_from(mappings))
        old = draw(st.sampled_from(sorted(m)))
        new = draw(NAMES | st.just(old[:-1] or "x") | st.just(old + "s"))
        m[new] = m.pop(old)
    elif kind == "retype_value" and anything:
        _, c = draw(st.sampled_from(anything))
        key = draw(st.sampled_from(sorted(c) if isinstance(c, dict) else range(len(c))))
        c[key] = draw(VALUES)
    elif kind == "wire" and wires:
        i = draw(st.integers(0, len(wires) - 1))
        if isinstance(wires[i], str):
            parts = [p.strip() for p in wires[i].split("->")]
            j = draw(st.integers(0, len(parts) - 1))
            block, _, port = parts[j].partition(".")
            choice = draw(st.sampled_from(["block", "port", "other_block", "drop_port"]))
            if choice == "block":
                block = draw(NAMES)
            elif choice == "port":
                port = draw(NAMES | st.sampled_from(["in", "out", "in1", "in2", "in3", "out1", "y", "u"]))
            elif choice == "other_block" and blocks:
                block = draw(st.sampled_from(sorted(blocks)))
            else:
                port = ""
            parts[j] = f"{block}.{port}" if port else block
            wires[i] = " -> ".join(parts)
    elif kind == "block_type" and specs:
        spec = draw(st.sampled_from(specs))
        spec["type"] = draw(st.sampled_from(sorted(load_library())) | NAMES)
    elif kind == "rate":
        target = draw(st.sampled_from([data] + specs))
        target["rate"] = draw(RATES)
    elif kind == "unknown_key":
        target = draw(st.sampled_from([data] + specs))
        target[draw(NAMES)] = draw(VALUES)
    elif kind == "node_member" and nodes:
        node = draw(st.sampled_from(sorted(nodes)))
        members = nodes[node]
        if isinstance(members, list) and members:
            del members[draw(st.integers(0, len(members) - 1))]
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


# -------------------------------------------------------------------------- the tests
def _mutate_and_check(workdir, data, mutation) -> str:
    source, graph = data.draw(st.sampled_from(VALID), label="graph")
    files = files_of(workdir, source, graph)
    target = data.draw(st.sampled_from(files), label="mutated file")
    original = target.read_text(encoding="utf-8")
    mutated = data.draw(mutation(original), label="mutated text")
    target.write_text(mutated, encoding="utf-8")
    try:
        return check(workdir / source / graph)
    finally:
        target.write_text(original, encoding="utf-8")


@MUTATIONS
@given(data=st.data())
def test_text_mutations_give_a_graph_or_a_clean_error(workdir, data):
    _mutate_and_check(workdir, data, text_mutation)


@MUTATIONS
@given(data=st.data())
def test_structure_mutations_give_a_graph_or_a_clean_error(workdir, data):
    _mutate_and_check(workdir, data, structure_mutation)


@pytest.mark.parametrize("source, graph", VALID, ids=[str(g) for _, g in VALID])
def test_every_valid_graph_lays_out_its_nodes(workdir, source, graph):
    assert check(workdir / source / graph) == "valid"
