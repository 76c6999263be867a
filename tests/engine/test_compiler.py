"""The compiler: how block functions bind to a node's arrays, optional ports, which calls record
the running block, the generated kernel's structure and its memory layout."""
import numpy as np
import pytest

from pipeline.block import registry
from pipeline.compiler import Layout, plan_node
from pipeline.compiler.layout import ALIGN, HEADER_BYTES
from pipeline.errors import UserError
from pipeline.runtime import RunFailure, Session
from pipeline.validation import load_model


def graph(block: dict, inputs: dict, extra_wires=(), rate=100.0) -> dict:
    blocks = {"dut": block}
    wires = list(extra_wires)
    for port, data in inputs.items():
        blocks[f"src_{port}"] = {"type": "from_workspace", "data": np.asarray(data, float)[:, None]}
        wires.append(f"src_{port} -> dut.{port}")
    return {"graph": "compiler_test", "rate": rate, "frame": 7, "blocks": blocks, "wires": wires}


# ------------------------------------------------------------------------- binding
def test_an_absent_optional_input_reads_zeros_and_an_absent_output_goes_nowhere(scratch):
    u = np.linspace(-1.0, 1.0, 40)
    model = load_model(graph({"type": "scratch_optional"}, {"in": u}))
    assert [o.name for o in model.blocks["dut"].outputs] == ["out"]
    out = Session(model).run(40).signals["dut.out"]
    np.testing.assert_array_equal(out, u)          # u + 0


def test_a_present_optional_port_binds_like_any_port(scratch):
    u, pulse = np.arange(30.0), np.where(np.arange(30) % 5 == 0, 10.0, 0.0)
    model = load_model(graph({"type": "scratch_optional", "with_ports": True}, {"in": u, "pulse": pulse}))
    signals = Session(model).run(30).signals
    np.testing.assert_array_equal(signals["dut.out"], u + pulse)
    np.testing.assert_array_equal(signals["dut.echo"], u + pulse)


def test_a_name_that_binds_to_a_port_and_a_data_entry_is_refused_at_its_line(scratch):
    model = load_model(graph({"type": "scratch_clash"}, {"in": np.ones(5)}))
    with pytest.raises(UserError) as caught:
        Session(model)
    d = caught.value.diagnostics[0]
    assert d.message == ("block type scratch_clash: argument 'u' of step() could mean input port "
                         "'in' or data() entry 'u'")
    assert d.loc.file.endswith("scratch_blocks.py") and d.block == "dut"
    source = open(d.loc.file, encoding="utf-8").read().splitlines()
    assert source[d.loc.line - 1].strip() == "def step(u, y):"
    assert source[d.loc.line - 1].index("def") == d.loc.col - 1


def test_a_name_that_binds_to_nothing_is_refused(scratch):
    model = load_model(graph({"type": "scratch_unbound"}, {"in": np.ones(5)}))
    with pytest.raises(UserError, match=r"argument 'gain' of step\(\) binds to nothing"):
        Session(model)


def test_an_unmarked_block_function_is_refused_when_the_class_is_defined():
    from pipeline.block import Block, In, Out
    with pytest.raises(TypeError, match=r"mark step\(\) @compiled"):
        class Unmarked(Block):
            """Not marked."""
            type = "scratch_unmarked"
            domain = "scratch"
            inputs = (In("in"),)
            outputs = (Out("out"),)

            def step(u, y):
                y[0] = u[0]
    assert "scratch_unmarked" not in registry()


# ------------------------------------------------------ which calls record the block
def mixed_graph() -> dict:
    """src → scratch_raises → gain, and src → rate_transition (50 Hz) → scratch_delay, at 100 Hz."""
    return {"graph": "mixed", "rate": 100.0, "frame": 4,
            "blocks": {"src": {"type": "from_workspace", "data": np.ones((3, 1))},
                       "dut": {"type": "scratch_raises"},
                       "rt": {"type": "rate_transition", "rate": 50.0},
                       "slow": {"type": "scratch_delay"},
                       "after": {"type": "gain", "gain": 3.0}},
            "wires": ["src -> dut -> after", "src -> rt -> slow"]}


def kernel_body(model) -> list[str]:
    """The statements of the kernel's per-sample loop, stripped."""
    source = plan_node(model, "main", [], 4).source
    return [line.strip() for line in source.split("for i in range(n):", 1)[1].splitlines() if line.strip()]


def alias(model, block: str, body_source: str) -> str:
    """The kernel's name for a block's type (T0, T1, …), from its import line."""
    cls = model.blocks[block].cls
    return next(line.split(" as ")[1] for line in body_source.splitlines()
                if line.startswith(f"from {cls.__module__} import {cls.__name__} as "))


def test_only_functions_that_can_raise_record_the_running_block(scratch):
    assert scratch.ScratchRaises.raising_functions() == {"step"}      # through its helper
    assert scratch.ScratchOptional.raising_functions() == set()
    model = load_model(mixed_graph())
    source = plan_node(model, "main", [], 4).source
    body = kernel_body(model)
    dut = body.index(next(line for line in body if line.startswith(alias(model, "dut", source) + "_step(")))
    index = list(model.nodes["main"]).index("dut")
    assert body[dut - 1] == f"current[0] = {index}"
    assert sum(line.startswith("current[0] = ") for line in body) == 1


def test_a_failure_inside_the_kernel_names_the_block(scratch):
    model = load_model(graph({"type": "scratch_raises"}, {"in": [1.0, 2.0, -1.0, 3.0]}))
    with pytest.raises(RunFailure) as caught:
        Session(model).run(4)
    assert caught.value.block == "dut" and "negative input" in str(caught.value)


# ----------------------------------------------------------------- generated kernel
def test_every_output_function_runs_before_any_update_and_slow_blocks_on_their_ticks(scratch):
    model = load_model(mixed_graph())
    source = plan_node(model, "main", [], 4).source
    body = kernel_body(model)
    slow = alias(model, "slow", source)
    output, update = body.index(f"{slow}_output(b3_x, s3)"), body.index(f"{slow}_update(b3_x, s2)")
    steps = [i for i, line in enumerate(body) if "_step(" in line]
    assert max(steps + [output]) < update          # every output (and step) before any update
    # the 50 Hz blocks (rate transition and delay) run on every second base sample, the others
    # on every sample
    assert "tick2 = k % 2 == 0" in body and "k2 = k // 2" in body
    loop = [line for line in source.split("for i in range(n):", 1)[1].splitlines() if line.strip()]
    for i, line in enumerate(loop):
        if "_step(" in line or "_output(" in line or "_update(" in line:
            depth = len(line) - len(line.lstrip())
            enclosing = next((outer.strip() for outer in reversed(loop[:i])
                             if len(outer) - len(outer.lstrip()) < depth), "the loop")
            slow_block = line.strip().startswith((slow + "_", alias(model, "rt", source) + "_"))
            assert enclosing == ("if tick2:" if slow_block else "the loop"), line
    # at its own rate: the initial value, then the source one (50 Hz) sample later
    np.testing.assert_array_equal(Session(model).run(6).signals["slow.out"], [0.5, 1.0, 1.0])


def test_batched_taps_of_one_rate_fill_together_and_never_past_their_capacity():
    """Taps the runtime collects over several frames (batched ports): those of one rate share
    the kernel's counter; stepped on without being drained, they stop at their capacity."""
    model = load_model({"graph": "taps", "rate": 100.0, "frame": 4,
                        "blocks": {"src": {"type": "sine_wave", "frequency": 3.0},
                                   "fast": {"type": "gain", "gain": 2.0},
                                   "rt": {"type": "rate_transition", "rate": 50.0},
                                   "slow": {"type": "gain", "gain": -1.0}},
                        "wires": ["src -> fast", "src -> rt -> slow"]})
    reference = Session(model).run(40).signals
    session = Session(model)
    node = session.nodes["main"]
    batched = [p for p in node.plan.outputs if p.batched]
    assert {p.ratio for p in batched} == {1, 2} and len(batched) == 4
    for k0 in range(0, 40, 4):                   # ten frames, never drained
        node.step(k0, 4)
    for port in batched:
        rows = node.output_frame(port)
        name = f"{port.signal[0]}.{port.signal[1]}"
        assert 0 < len(rows) < 40 // port.ratio                         # stopped, not overflowed
        np.testing.assert_array_equal(rows[:, 0], reference[name][: len(rows)])
    for ratio in (1, 2):
        assert len({len(node.output_frame(p)) for p in batched if p.ratio == ratio}) == 1


def test_the_pools_share_one_aligned_memory_block():
    layout = Layout()
    layout.add("a", np.arange(3.0), (True,))
    layout.add("b", np.arange(5, dtype=np.int64))
    layout.add("c", np.array([True, False]))
    layout.add("d", 2.5)
    pools = layout.pools()
    block = pools["m"]
    assert block.ctypes.data % ALIGN == 0
    header = block[:48].view(np.int64)
    for i, name in enumerate(("f", "i", "b")):
        offset, length = header[2 * i], header[2 * i + 1]
        assert offset % ALIGN == 0 and offset >= HEADER_BYTES
        view = block[offset:offset + length * pools[name].itemsize].view(pools[name].dtype)
        np.testing.assert_array_equal(view, pools[name])
    np.testing.assert_array_equal(layout.view(pools, "a"), [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(layout.view(pools, "b"), np.arange(5))
    np.testing.assert_array_equal(layout.view(pools, "c"), [True, False])
    assert layout.view(pools, "d")[0] == 2.5
