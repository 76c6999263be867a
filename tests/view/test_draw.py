"""rehabflow draw: a graph as a picture, from the graph file alone. The SVG is read back as XML
(what it names, where, in which colour); the PNG's pixels are checked."""
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from PIL import Image

from pipeline.cli import main as cli_main
from pipeline.draw.scene import HOP, LOOP
from pipeline.validation import load_model

ROOT = Path(__file__).resolve().parents[2]
SVG = "{http://www.w3.org/2000/svg}"


def svg(path):
    root = ET.parse(path).getroot()
    texts = [t.text for t in root.iter(SVG + "text")]
    paths = [p.attrib for p in root.iter(SVG + "path")]
    rects = [r.attrib for r in root.iter(SVG + "rect")]
    return texts, paths, rects


def test_every_block_and_wire_of_the_main_job_is_drawn(tmp_path, capsys):
    out = tmp_path / "reach.svg"
    assert cli_main(["draw", str(ROOT / "graphs" / "reach_to_grasp.yaml"), "-o", str(out)]) == 0
    assert f"drew reach_to_grasp to {out}" in capsys.readouterr().out
    texts, paths, rects = svg(out)
    for block in ("seq", "sh_err", "sh_ilc_p", "el_arm", "metrics", "say_grasp", "emg", "stimulator"):
        assert block in texts
    assert "emg_intent_chain.yaml" in texts and "comb" not in texts      # the subsystem collapsed
    assert {"current", "stim", "intent"} <= set(texts)                  # with its own ports
    wires = [p for p in paths if "marker-end" in p]
    model = load_model(ROOT / "graphs" / "reach_to_grasp.yaml")
    collapsed = ("emg.", "hand.")           # the graph's two subsystem instances
    inside = [c for c in model.connections if any(c.src[0].startswith(s) and c.dst[0].startswith(s) for s in collapsed)]
    assert len(wires) == len(model.connections) - len(inside)     # every wire but those inside a subsystem
    assert {"1000 Hz", "2000 Hz", "20 Hz"} <= set(texts)                # the rates' legend
    fills = {r["fill"] for r in rects}
    assert len(fills & {"#cfe3ff", "#d4f2d4", "#fff0b8"}) == 3           # three rates, three colours


def test_a_subsystem_opens_with_expand(tmp_path):
    out = tmp_path / "emg.svg"
    assert cli_main(["draw", str(ROOT / "graphs" / "emg_intent.yaml"), "--expand", "chain", "-o", str(out)]) == 0
    texts, paths, _ = svg(out)
    assert {"comb", "env", "normalize", "threshold", "law", "stimulator"} <= set(texts)
    assert "▾ chain  (subsystems/emg_intent_chain.yaml)" in texts
    assert cli_main(["draw", str(ROOT / "graphs" / "emg_intent.yaml"), "--expand", "chian", "-o", str(out)]) == 1


def test_nodes_are_bands_and_hops_are_marked(tmp_path):
    out = tmp_path / "chain3.svg"
    assert cli_main(["draw", str(ROOT / "tests" / "transport" / "graphs" / "chain3.yaml"), "-o", str(out)]) == 0
    texts, paths, _ = svg(out)
    assert {"node acquire", "node filter", "node control"} <= set(texts)
    hops = [p for p in paths if p.get("stroke") == HOP and "marker-end" in p]
    assert len(hops) == 2 and texts.count("zenoh") == 2                 # mix → lp, lp → g


def test_an_invalid_graph_is_drawn_with_its_errors_and_reported(tmp_path, capsys):
    out = tmp_path / "loop.png"
    bad = ROOT / "tests" / "bad_graphs" / "15_algebraic_loop.yaml"
    assert cli_main(["draw", str(bad), "-o", str(out)]) == 1
    shown = capsys.readouterr()
    assert "with 1 error(s) highlighted" in shown.out
    assert "error: algebraic loop: err → ctrl → plant → err" in shown.err and "15_algebraic_loop.yaml:8:3" in shown.err
    image = np.asarray(Image.open(out).convert("RGB")).astype(int)
    red = (np.abs(image - np.array([0xD6, 0x27, 0x28])).sum(axis=2) < 40).sum()
    assert image.shape[0] > 200 and red > 500          # the loop's wires and blocks in red
    svg_out = tmp_path / "loop.svg"
    cli_main(["draw", str(bad), "-o", str(svg_out)])
    _, paths, _ = svg(svg_out)
    assert sum(p.get("stroke") == LOOP for p in paths if "marker-end" in p) == 3


def test_an_unreadable_graph_is_an_error_and_no_picture(tmp_path, capsys):
    out = tmp_path / "x.svg"
    assert cli_main(["draw", str(ROOT / "tests" / "bad_graphs" / "01_yaml_syntax.yaml"), "-o", str(out)]) == 1
    assert "YAML syntax" in capsys.readouterr().err and not out.exists()
    assert cli_main(["draw", str(ROOT / "graphs" / "basics_demo.yaml"), "-o", str(tmp_path / "x.pdf")]) == 1
    assert "written as SVG or PNG" in capsys.readouterr().err


def test_an_unknown_block_type_is_drawn_with_the_ports_its_wires_name(tmp_path, capsys):
    out = tmp_path / "unknown.svg"
    assert cli_main(["draw", str(ROOT / "tests" / "bad_graphs" / "03_unknown_block_type.yaml"), "-o", str(out)]) == 1
    texts, _, rects = svg(out)
    assert any(t and t.startswith("! ") for t in texts)
    assert any(r.get("stroke") == "#d62728" and "stroke-dasharray" in r for r in rects)
