"""The block documentation renderer (`rehabflow blocks show`): everything it prints is read from
the block's declaration and docstring, so it cannot drift from the code."""

from pipeline.block.docs import render_documentation
from pipeline.cli import main
from pipeline.registry import load_library


def section(text: str, title: str) -> list[str]:
    """The lines under a heading, up to the next blank line."""
    lines = text.splitlines()
    start = lines.index(title) + 1
    end = next((i for i in range(start, len(lines)) if not lines[i].strip()), len(lines))
    return lines[start:end]


def test_the_first_line_and_the_equation_come_from_the_docstring(scratch):
    cls = scratch.ScratchDelay
    text = render_documentation(cls)
    summary, equation = cls.__doc__.strip().splitlines()[0], cls.__doc__.strip().splitlines()[2].strip()
    assert text.splitlines()[0] == f"scratch_delay (scratch) — {summary}"
    assert f"    {equation}" in text.splitlines()


def test_ports_with_width_dtype_unit_and_feedthrough_read_from_the_functions(scratch):
    ports = section(render_documentation(scratch.ScratchDelay), "Ports")
    inp = next(line for line in ports if line.split()[:2] == ["in", "in"])
    assert "width 1" in inp and "float64" in inp
    assert inp.endswith("feedthrough: no")             # update() takes u, output() does not
    assert ports[ports.index(inp) + 1].strip() == "what comes out one sample later [V]"
    feed = next(line for line in section(render_documentation(scratch.ScratchOptional), "Ports")
                if line.split()[:2] == ["in", "in"])
    assert feed.endswith("feedthrough: yes")           # step() takes u


def test_parameters_with_kind_default_range_unit_and_doc(scratch):
    params = section(render_documentation(scratch.ScratchDelay), "Parameters")
    param = scratch.ScratchDelay.params[0]
    assert params[0].split() == ["initial", "float", "default:", "0.5"]
    assert params[1].strip() == f"allowed: {param.allowed()}" == "allowed: a number, [-10, 10] [V]"
    assert params[2].strip() == param.doc


def test_states_and_functions(scratch):
    text = render_documentation(scratch.ScratchDelay)
    assert "States:       x: the held sample." in text.splitlines()
    assert "Functions:    output + update (numba, per sample)" in text.splitlines()
    assert "Functions:    Python, at the edge of its node (an I/O block), per frame" in \
        render_documentation(load_library()["console"]).splitlines()


def test_ports_that_depend_on_the_parameters_are_said_so_with_the_absent_optional_ones(scratch):
    ports = section(render_documentation(scratch.ScratchOptional), "Ports")
    assert "  (the ports depend on the parameters; shown for the defaults)" in ports
    assert "  (with other parameters also: in pulse, out echo)" in ports
    pam = section(render_documentation(load_library()["pam"]), "Ports")
    assert "  (with other parameters also: in reset)" in pam


def test_every_block_type_renders_and_the_cli_prints_the_same(capsys):
    for name, cls in load_library().items():
        text = render_documentation(cls)
        assert text.startswith(f"{name} ({cls.domain}) — ")
    assert main(["blocks", "show", "comb_filter"]) == 0
    assert capsys.readouterr().out.rstrip("\n") == render_documentation(load_library()["comb_filter"])
