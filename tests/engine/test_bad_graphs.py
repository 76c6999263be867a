"""The catalogue of bad graph files: each names its mistake, and validation must say so precisely.

Every tests/bad_graphs/NN_name.yaml starts with comment lines stating what the error must be:

    # expect: <text>     (one or more) found in the rendered errors
    # at: LINE:COL       where the first error points
    # file: PATH         the file of that place, relative to tests/bad_graphs (default: itself)
    # block: NAME        the first error's block        # port: NAME    its port
    # allowed: <text>    found in the first error's "allowed"
    # errors: N          how many errors (default 1: one mistake gives one error, no cascade)

Each file is checked through pipeline.validation.load_model and through the `rehabflow validate`
command (exit status 1, the place printed, never a traceback).
"""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.cli import main as cli_main
from pipeline.errors import UserError
from pipeline.validation import load_model

CATALOGUE = Path(__file__).resolve().parent.parent / "bad_graphs"
FILES = sorted(CATALOGUE.glob("[0-9][0-9]_*.yaml"))
HEADER = re.compile(r"#\s*(expect|at|file|block|port|allowed|errors):\s?(.*)$")


def header(path: Path) -> dict:
    spec = {"expect": [], "errors": 1, "file": path}
    for line in path.read_text(encoding="utf-8").splitlines():
        m = HEADER.match(line)
        if not m:
            break
        key, value = m.group(1), m.group(2).rstrip()
        if key == "expect":
            spec["expect"].append(value)
        elif key == "at":
            line_no, col = value.split(":")
            spec["at"] = (int(line_no), int(col))
        elif key == "errors":
            spec["errors"] = int(value)
        elif key == "file":
            spec["file"] = CATALOGUE / value
        else:
            spec[key] = value
    assert spec["expect"] and "at" in spec, f"{path.name}: needs '# expect:' and '# at:' lines"
    return spec


def test_the_catalogue_is_complete():
    assert len(FILES) >= 30
    numbers = [f.name[:2] for f in FILES]
    assert len(numbers) == len(set(numbers)), "two catalogue files share a number"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_bad_graph_is_reported_precisely(path):
    spec = header(path)
    with pytest.raises(UserError) as info:
        load_model(path)
    diagnostics = info.value.diagnostics
    text = info.value.render()
    for expected in spec["expect"]:
        assert expected in text, f"{expected!r} not in:\n{text}"
    assert len(diagnostics) == spec["errors"], text
    for d in diagnostics:
        assert d.message and d.loc is not None and d.loc.line >= 1 and d.loc.col >= 1, d.render()
    first = diagnostics[0]
    assert Path(first.loc.file).resolve() == spec["file"].resolve(), text
    assert (first.loc.line, first.loc.col) == spec["at"], text
    if "block" in spec:
        assert first.block == spec["block"], text
    if "port" in spec:
        assert first.port == spec["port"], text
    if "allowed" in spec:
        assert first.allowed and spec["allowed"] in first.allowed, text
    # the snippet quotes the line pointed at
    line = spec["file"].read_text(encoding="utf-8").splitlines()[first.loc.line - 1]
    assert f" {first.loc.line} | {line}" in text


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_validate_command_reports_it(path, capsys):
    spec = header(path)
    status = cli_main(["validate", str(path)])
    out = capsys.readouterr()
    shown = out.out + out.err
    assert status == 1, shown
    assert "Traceback" not in shown
    where = f"{spec['file'].relative_to(CATALOGUE)}:{spec['at'][0]}:{spec['at'][1]}"
    assert where in shown, shown
    assert spec["expect"][0] in out.err


def test_the_installed_command_exits_1_without_traceback():
    # the real entry point, in a fresh process: every file of the catalogue at once
    exe = Path(sys.executable).with_name("rehabflow")
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "pipeline.cli"]
    run = subprocess.run(command + ["validate", *(p.name for p in FILES)], capture_output=True, text=True,
                         cwd=CATALOGUE, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert run.returncode == 1, run.stderr[-2000:]
    assert "Traceback" not in run.stdout + run.stderr
    for path in FILES:
        spec = header(path)
        where = f"{spec['file'].relative_to(CATALOGUE)}:{spec['at'][0]}:{spec['at'][1]}"
        assert where in run.stderr, where
