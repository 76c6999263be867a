"""graphs/reach_to_grasp.yaml with its hardware boundary on a simulated DAQ
(reach_hardware: subsystems/arm_daq.yaml): the lab graph's arm is the plant model's, the ILC
still converges through the DAQ's latency and quantisation, and the run is frame-size
invariant for frames up to the latency."""
import re
from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.errors import UserError
from pipeline.testing import frame_invariance, run_graph
from pipeline.validation import load_model

from tests.reach.test_reach_to_grasp import SHORT

ROOT = Path(__file__).resolve().parents[3]
GRAPH = ROOT / "graphs" / "reach_to_grasp.yaml"
LAB = ROOT / "graphs" / "lab" / "reach_arm.yaml"
ON_DAQ = ["reach_hardware=subsystems/arm_daq.yaml"]
PLANT = ("sh_valve", "sh_pam", "sh_arm", "el_valve", "el_pam", "el_arm")


def test_the_lab_runs_the_plant_model_of_the_graph():
    model = load_model(str(GRAPH), set_args=ON_DAQ)
    lab_params = model.blocks["hardware.valves"].inst.p.lab_params
    lab = load_model({"graph": "lab", "rate": 1000.0, "blocks": {
        "lab": {"type": str(LAB), **lab_params},
        **{f"in{i}": {"type": "constant", "value": 0.0} for i in range(4)}},
        "wires": [f"in{i} -> lab.ao{i}" for i in range(4)]})
    for name in PLANT:
        main_block, lab_block = model.blocks[name], lab.blocks[f"lab.{name}"]
        assert lab_block.cls is main_block.cls, name
        assert _params(lab_block) == _params(main_block), name
    assert lab_params["trial_length"] == 10.0 and lab_params["encoder_lines"] == 2500


def _params(info):
    return {p.name: repr(getattr(info.inst.p, p.name)) for p in info.cls.params}


def test_the_ilc_converges_on_simulated_hardware(capsys):
    assert main(["run", str(GRAPH), "--set", ON_DAQ[0]]) == 0
    out = capsys.readouterr().out
    trials = re.findall(r"trial (\d+): shoulder RMS +([\d.]+)° .* elbow RMS +([\d.]+)°", out)
    assert trials and len(trials) <= 15
    assert float(trials[-1][1]) < 2.0 and float(trials[-1][2]) < 2.0
    assert f"converged: both RMS errors below 2° after {len(trials)} trials" in out
    print("\n" + "\n".join(line for line in out.splitlines() if line.startswith(("trial", "converged"))))


def test_frame_size_invariant_up_to_the_latency_and_longer_frames_refused():
    # latency 50 samples at 1 kHz = 100 base samples at 2 kHz
    ok, why = frame_invariance(str(GRAPH), 3000, frames=(1, 7, 100), set_args=SHORT + ON_DAQ)
    assert ok, why
    with pytest.raises(UserError, match="a frame is longer than the output latency D = 50 samples"):
        run_graph(str(GRAPH), 3000, frame=101, set_args=SHORT + ON_DAQ)
