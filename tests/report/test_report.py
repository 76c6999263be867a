"""rehabflow report: the paper's figures from a reach-to-grasp recording made here. The images
must be real pictures and their axes must carry the recording's data, computed again here from
the recorded arrays with numpy (not through the report's code)."""
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pipeline.cli import main as cli_main
from pipeline.recording import load
from pipeline.report import write_report
from pipeline.runner import run

ROOT = Path(__file__).resolve().parents[2]
REACH = ROOT / "graphs" / "reach_to_grasp.yaml"
RECORDED = ["seq.shoulder", "seq.elbow", "sh_arm.angle", "el_arm.angle", "emg.law.current",
            "emg.normalize.out", "emg.threshold.grasp_onset", "metrics.rms"]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("report") / "reach.mcap"
    run(REACH, set_args=["reach_max_trials=2"], record=path, record_taps=RECORDED)
    return path


def per_trial_error(rec, desired, angle, n):
    e = (np.asarray(rec[desired].data) - np.asarray(rec[angle].data)) * 180 / math.pi
    return [e[k * n:(k + 1) * n] for k in range(len(e) // n)]


def test_the_figures_carry_the_recorded_data(recording, tmp_path):
    report = write_report(recording, tmp_path / "out")
    rec = load(recording)
    n = 10_000                                  # 10 s trials at 1 kHz
    errors = {"shoulder": per_trial_error(rec, "seq.shoulder", "sh_arm.angle", n),
              "elbow": per_trial_error(rec, "seq.elbow", "el_arm.angle", n)}
    assert len(errors["elbow"]) == 2
    files = {title.split(" (")[0]: (path, fig) for title, (path, fig) in report.figures.items()}
    # tracking error per trial, per joint
    _, fig = files["tracking error per trial"]
    for ax, joint in zip(fig.axes, ("shoulder", "elbow")):
        assert ax.get_title() == f"{joint}: tracking error per trial"
        for trial, line in enumerate(ax.lines[:2]):
            assert np.allclose(line.get_xdata(), np.arange(n) / 1000.0)
            assert np.allclose(line.get_ydata(), errors[joint][trial])
    # RMS per trial against the 2° target; the graph's own metrics agree
    _, fig = files["RMS error per trial against the target"]
    ax = fig.axes[0]
    rms = {j: [math.sqrt(np.mean(e ** 2)) for e in errors[j]] for j in errors}
    assert np.allclose(ax.lines[0].get_ydata(), rms["shoulder"]) and np.allclose(ax.lines[1].get_ydata(), rms["elbow"])
    assert list(ax.lines[0].get_xdata()) == [1, 2]
    assert np.allclose(ax.lines[2].get_ydata(), 2.0)
    held = rec["metrics.rms"].data
    assert np.allclose(held[n - 1], [rms["shoulder"][0], rms["elbow"][0]], rtol=1e-9)
    # angle vs desired for the chosen trials (default: first, middle, last = 1, 2)
    _, fig = files["joint angle vs desired"]
    elbow = np.asarray(rec["el_arm.angle"].data) * 180 / math.pi
    assert np.allclose(fig.axes[1].lines[1].get_ydata(), elbow[n:2 * n])
    assert np.allclose(fig.axes[1].lines[-1].get_ydata(), np.asarray(rec["seq.elbow"].data[:n]) * 180 / math.pi)
    # stimulation per channel, α and the grasp onsets
    _, fig = files["stimulation per channel with α and the grasp onsets"]
    current = rec["emg.law.current"].data
    assert np.array_equal(fig.axes[0].lines[0].get_ydata(), current[:, 0])
    assert np.array_equal(fig.axes[1].lines[0].get_ydata(), current[:, 1])
    assert np.array_equal(fig.axes[2].lines[0].get_ydata(), rec["emg.normalize.out"].data)
    saved = np.load(tmp_path / "out" / "report.npz")
    assert np.allclose(saved["error/elbow/trial_2"], errors["elbow"][1])
    # the PNGs are real pictures: their size, and ink on them
    for path, _ in report.figures.values():
        image = np.asarray(Image.open(path).convert("L"))
        assert image.shape[0] > 250 and image.shape[1] > 800
        assert (image < 128).mean() > 0.005 and image.std() > 10


def test_the_page_shows_the_figures_and_the_provenance(recording, tmp_path, capsys):
    out = tmp_path / "page"
    assert cli_main(["report", str(recording), "-o", str(out), "--trials", "2"]) == 0
    printed = capsys.readouterr().out
    assert "2 trials; last RMS shoulder" in printed and "wrote 4 figures" in printed
    html = (out / "index.html").read_text()
    for name in ("tracking_error.png", "rms_per_trial.png", "angles.png", "stimulation.png"):
        assert f'src="{name}"' in html and (out / name).is_file()
    rec = load(recording)
    assert rec.session in html and "reach_to_grasp.yaml" in html and "numba" in html
    assert "angles shown for trials 2" in html


def test_a_recording_of_another_graph_is_refused_clearly(tmp_path, capsys):
    assert cli_main(["report", str(ROOT / "recordings" / "emg_intent-sample.mcap"), "-o", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "is not a reach-to-grasp session" in err and "Traceback" not in err


def test_trials_out_of_range(recording, tmp_path, capsys):
    assert cli_main(["report", str(recording), "-o", str(tmp_path), "--trials", "7"]) == 1
    assert "the session has trials 1 … 2" in capsys.readouterr().err
