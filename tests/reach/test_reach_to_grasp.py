"""graphs/reach_to_grasp.yaml: the README's main job. It prints one line per trial (RMS and max
error of shoulder and elbow, the grasp), stops at 2°, runs every subject, keeps frame-size
invariance, and the numbers its profiles derive from Table 1 are what Table 1 gives."""
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.cli import main
from pipeline.errors import UserError
from pipeline.validation import load_model
from pipeline.testing import frame_invariance, run_graph

ROOT = Path(__file__).resolve().parents[2]
GRAPH = ROOT / "graphs" / "reach_to_grasp.yaml"
SUBJECTS = [ROOT / "graphs" / "subjects" / f"subject{i}.yaml" for i in (1, 2, 3)]
LINE = re.compile(r"trial (\d+): shoulder RMS +([\d.]+)° max +([\d.]+)° \| elbow RMS +([\d.]+)° max +([\d.]+)° \| "
                  r"grasp (?:triggered at ([\d.]+) s|not triggered)")
TABLE1 = {"shoulder_flexion": (269.5, 1.71, 8.65, 0.0505), "elbow_extension": (160.7, 1.23, 6.56, 0.0341)}
# a short session for the invariance check: 0.5 s trials with the phases and leads scaled down
SHORT = ["reach_trial_length=0.5", "reach_max_trials=3", "seq.phase_times=[0.05, 0.2, 0.3, 0.45]",
         "sh_ilc_p.shift=50", "el_ilc_p.shift=55", "sh_ilc_p.q_cutoff=20.0", "el_ilc_p.q_cutoff=20.0"]


@pytest.mark.parametrize("subject", SUBJECTS, ids=lambda p: p.stem)
def test_the_session_prints_each_trial_and_stops_at_2_degrees(subject, capsys):
    assert main(["run", str(GRAPH), "--profile", str(subject)]) == 0
    out = capsys.readouterr().out
    trials = [LINE.match(line) for line in out.splitlines() if line.startswith("trial ")]
    assert trials and all(trials), out
    numbers = [int(m.group(1)) for m in trials]
    assert numbers == list(range(1, len(numbers) + 1))
    last = trials[-1]
    assert float(last.group(2)) < 2.0 and float(last.group(4)) < 2.0      # shoulder and elbow RMS
    assert f"converged: both RMS errors below 2° after {len(trials)} trials" in out
    assert len(trials) <= 15
    print(f"\n{subject.stem}:\n" + "\n".join(m.group(0) for m in trials))
    # the grasp: not in the first trials, then detected, earlier as the subject adapts (Figure 17)
    fired = [m.group(6) is not None for m in trials]
    assert not any(fired[:3]) and all(fired[3:])
    times = [float(m.group(6)) for m in trials if m.group(6)]
    assert times[-1] < times[0]
    # the shoulder and elbow errors fall from the first trial to the last (Figures 15, 16)
    assert float(last.group(4)) < float(trials[0].group(4)) / 10


def test_the_whole_graph_is_frame_size_invariant():
    ok, why = frame_invariance(str(GRAPH), 3000, frames=(1, 7, 100, 1_000_003), set_args=SHORT)
    assert ok, why


def test_reset_starts_every_trial_from_the_initial_state():
    s = run_graph(str(GRAPH), 3000, set_args=SHORT, taps=["el_arm.angle", "sh_arm.angle", "seq.reset"])
    starts = np.flatnonzero(s["seq.reset"])
    assert list(starts) == [0, 500, 1000]
    # the arm samples at 1 kHz: each trial's first angle is the initial 0
    assert np.all(s["el_arm.angle"][starts] == 0.0) and np.all(s["sh_arm.angle"][starts] == 0.0)


@pytest.mark.parametrize("subject", SUBJECTS, ids=lambda p: p.stem)
def test_profile_numbers_derived_from_table1_and_eq2(subject):
    reach = yaml.safe_load(subject.read_text())["reach"]
    for joint, preset in (("shoulder", "shoulder_flexion"), ("elbow", "elbow_extension")):
        f0, f1, k0, k1 = TABLE1[preset]
        j = reach[joint]
        # the PAM channel's torque per kPa at the slack mount: r·(F1 − K1·F0/K0), eq. 23
        assert j["pam_torque_gain"] == pytest.approx(j["radius"] * (f1 - k1 * f0 / k0), rel=1e-3)
        # what the ILCs assume: K + g (sin θ linearised at the shoulder)
        assert j["model_stiffness"] == pytest.approx(j["stiffness"] + j["gravity_gain"], rel=1e-9)
    assert (reach["shoulder"]["damping"], reach["shoulder"]["stiffness"]) == (0.01, 0.005)     # eq. 2
    assert (reach["elbow"]["damping"], reach["elbow"]["stiffness"]) == (0.03, 0.01)           # eq. 2, 21


def test_a_trial_length_that_is_not_whole_samples_is_refused():
    with pytest.raises(UserError) as err:
        load_model(str(GRAPH), set_args=["reach_trial_length=10.0005"])
    text = err.value.render()
    assert "10.0005 s at 1000 Hz is 10000.5 samples, not a whole number" in text and "block: seq" in text
