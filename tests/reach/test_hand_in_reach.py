"""graphs/reach_to_grasp.yaml stimulates the pads and currents the matrix scan wrote into the
profile, through the electrode arrays, and the simulated hand opens while reaching out and
closes when the grasp intent fires; each trial prints the hand's posture errors (eq. 15)."""
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.cli import main
from pipeline.runtime import Session
from pipeline.validation import load_model

ROOT = Path(__file__).resolve().parents[2]
GRAPH = ROOT / "graphs" / "reach_to_grasp.yaml"
SUBJECTS = [ROOT / "graphs" / "subjects" / f"subject{i}.yaml" for i in (1, 2, 3)]
HAND = re.compile(r"  hand, trial (\d+): opened to ([\d.]+)° of the release posture, "
                  r"(?:closed to ([\d.]+)° of the grasp posture \(eq. 15\)|not closed \(no grasp intent\))$")


@pytest.mark.parametrize("subject", SUBJECTS, ids=lambda p: p.stem)
def test_the_arrays_get_the_scans_pads_and_currents(subject):
    profile = yaml.safe_load(subject.read_text())
    model = load_model(GRAPH, profile=str(subject))
    for posture in ("grasp", "release"):
        array = model.blocks[f"hand.{posture}_array"].inst
        labels = array.layout().labels
        assert [labels[p] for p in array.pad_sets()[0]] == profile[f"scan_{posture}_pads"]
        assert model.blocks[f"hand.{posture}_amplitude"].inst.p.gain.tolist() == [profile[f"scan_{posture}_current"]]


def test_another_scan_result_in_the_profile_is_what_the_graph_stimulates(tmp_path):
    text = SUBJECTS[0].read_text()
    text = re.sub(r"^scan_release_pads: .*$", "scan_release_pads: [F1, G4]", text, flags=re.M)
    text = re.sub(r"^scan_release_current: .*$", "scan_release_current: 7", text, flags=re.M)
    profile = tmp_path / "subject1.yaml"
    profile.write_text(text)
    model = load_model(GRAPH, profile=str(profile), set_args=["reach_max_trials=1"])
    signals = Session(model, taps=["hand.release_array.pads", "seq.hand_open"]).run(20000).signals
    currents, reaching = signals["hand.release_array.pads"], signals["seq.hand_open"][::50]
    labels = model.blocks["hand.release_array"].inst.layout().labels
    on = [labels.index("F1"), labels.index("G4")]
    assert np.all(currents[reaching][:, on] == 3.5)                  # 7 mA shared by two pads
    assert np.all(np.delete(currents, on, axis=1) == 0.0)
    assert np.all(currents[~reaching] == 0.0)                        # nothing outside the reach


def test_the_hand_opens_while_reaching_and_closes_when_the_grasp_fires(capsys):
    assert main(["run", str(GRAPH), "--set", "reach_max_trials=5"]) == 0
    lines = [HAND.match(line) for line in capsys.readouterr().out.splitlines() if line.startswith("  hand")]
    assert [int(m.group(1)) for m in lines] == [1, 2, 3, 4, 5]
    assert all(float(m.group(2)) < 5.0 for m in lines)               # opened near the release posture
    assert [m.group(3) is None for m in lines] == [True, True, True, False, False]   # as the grasp fires
    assert all(float(m.group(3)) < 5.0 for m in lines[3:])
