"""rehabflow run --rrd / --view: any graph shown in rerun with its layout, the .rrd read back.

The values, onsets and texts in the file are compared with the run's own signals, computed
independently here (numpy on the run's arrays), not through the viewer's code.
"""
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main as cli_main
from pipeline.runner import run
from pipeline.validation import load_model
from pipeline.view.entities import threshold_entity
from pipeline.view.listener import facts_of_model
from pipeline.view.layout import layout_for
from pipeline.view.sinks import Targets
from pipeline.view.worker import LoggingThread

from .rrd import blueprint_count, entity_paths, scalars, texts

ROOT = Path(__file__).resolve().parents[2]
EMG = ROOT / "graphs" / "emg_intent.yaml"
REACH = ROOT / "graphs" / "reach_to_grasp.yaml"


def test_a_run_saved_to_rrd_holds_every_sample_and_the_layout(tmp_path):
    out = tmp_path / "emg.rrd"
    report = run(EMG, duration=6.0, taps=["chain.emg_in.daq.out", "chain.normalize.out", "chain.threshold.grasp_onset",
                                          "chain.law.current"], view=Targets(rrd=out))
    signals = report.result.signals
    assert blueprint_count(out) == 1
    t, raw = scalars(out, "/chain/emg_in/daq/out")
    assert len(t) == len(signals["chain.emg_in.daq.out"]) == 12000
    assert np.allclose(t, np.arange(12000) / 2000.0)
    assert np.array_equal(raw[:, 0], signals["chain.emg_in.daq.out"])
    # a vector is one entity with a series per element (the law's [FPL, EDC] at 20 Hz)
    t, current = scalars(out, "/chain/law/current")
    assert current.shape == signals["chain.law.current"].shape == (120, 2)
    assert np.array_equal(current, signals["chain.law.current"]) and np.allclose(t, np.arange(120) / 20.0)
    # the grasp onsets as markers, at the α threshold (0.3), exactly where the flag turns on
    flag = signals["chain.threshold.grasp_onset"].astype(bool)
    onsets = np.flatnonzero(flag & ~np.concatenate([[False], flag[:-1]])) / 2000.0
    t, level = scalars(out, "/events/chain/threshold/grasp_onset")
    assert len(onsets) >= 1 and np.allclose(t, onsets) and np.all(level == 0.3)
    # the threshold line spans the run
    t, line = scalars(out, threshold_entity("α and the intent threshold"))
    assert t.min() == 0.0 and t.max() == pytest.approx(5.9995) and np.all(line == 0.3)
    assert report.viewer.dropped == 0


def test_the_reach_to_grasp_layout_follows_the_paper():
    layout = layout_for(facts_of_model(load_model(REACH)))
    titles = {p.title: p for p in layout.panels}
    assert titles["EMG raw"].signals == ["emg.emg_in.daq.out"]
    assert titles["EMG filtered"].signals == ["emg.comb.out"]
    assert titles["EMG envelope"].signals == ["emg.env.out"]
    alpha = titles["α and the intent threshold"]
    assert alpha.signals == ["emg.normalize.out"] and alpha.threshold == 0.3
    assert alpha.markers == ["emg.threshold.grasp_onset", "emg.threshold.release_onset"]
    assert titles["stimulation per channel [mA]"].signals == ["emg.law.current"]
    assert layout.series["emg.law.current"] == ["FPL", "EDC"]
    assert titles["shoulder: angle vs desired [rad]"].signals == ["sh_arm.angle", "seq.shoulder"]
    assert titles["elbow: angle vs desired, per trial"].kind == "trials"
    assert titles["elbow: angle vs desired, per trial"].trial_seconds == 10.0
    rms = titles["RMS error per trial [°]"]
    assert rms.kind == "points" and rms.signals == ["metrics.rms"] and rms.threshold == 2.0
    assert titles["trial and phase"].signals == ["seq.trial", "seq.phase"]
    assert layout.labels["seq.phase"] == ["prepare", "reach", "grasp", "return"]


def test_trials_overlay_rms_points_and_phase_text(tmp_path):
    out = tmp_path / "reach.rrd"
    report = run(REACH, set_args=["reach_max_trials=2"], taps=["seq.phase", "metrics.rms", "el_arm.angle"],
                 view=Targets(rrd=out))
    signals = report.result.signals
    paths = entity_paths(out)
    assert {"/per_trial/el_arm/angle/trial_001", "/per_trial/el_arm/angle/trial_002"} <= paths
    angle = signals["el_arm.angle"]
    t, first = scalars(out, "/per_trial/el_arm/angle/trial_002", timeline="trial_time")
    assert np.allclose(t, np.arange(10000) / 1000.0)              # 0 … 10 s into the trial
    assert np.array_equal(first[:, 0], angle[10000:20000])
    # RMS per trial: one point at each trial's end, the value metrics held for that trial
    t, rms = scalars(out, "/metrics/rms")
    changes = np.flatnonzero(np.any(np.diff(signals["metrics.rms"], axis=0) != 0, axis=1)) + 1
    assert np.allclose(t[1:], changes / 1000.0) and np.array_equal(rms[1:], signals["metrics.rms"][changes])
    # the phase as text where it changes, by name
    phase = signals["seq.phase"]
    where = np.flatnonzero(np.diff(phase) != 0) + 1
    shown = texts(out, "/text/seq/phase")
    names = ["prepare", "reach", "grasp", "return"]
    assert [s for _, s in shown] == ["phase: prepare"] + [f"phase: {names[phase[i]]}" for i in where]
    assert np.allclose([t for t, _ in shown][1:], where / 1000.0)


def test_declared_views_replace_the_default_layout(tmp_path):
    graph = tmp_path / "g.yaml"
    graph.write_text("""\
graph: declared
rate: 1000
duration: 1.0
blocks:
  src:  {type: sine_wave, frequency: 2.0}
  lp:   {type: butter_lowpass, cutoff: 5.0}
  hot:  {type: compare_to_constant, operator: ">", constant: 0.5}
wires:
  - src -> lp
  - src -> hot
views:
  filtered: {signals: [src.out, lp], threshold: 0.5, window: 2}
  above:    {plot: events, signals: [hot.out]}
""")
    out = tmp_path / "g.rrd"
    report = run(graph, taps=["src.out", "hot.out"], view=Targets(rrd=out))
    layout = report.viewer.layout
    assert [(p.title, p.kind, p.signals, p.threshold, p.window) for p in layout.panels] == [
        ("filtered", "lines", ["src.out", "lp.out"], 0.5, 2.0), ("above", "events", ["hot.out"], None, None)]
    hot = report.result.signals["hot.out"].astype(bool)
    t, _ = scalars(out, "/events/hot/out")
    assert np.allclose(t, np.flatnonzero(hot & ~np.concatenate([[False], hot[:-1]])) / 1000.0)
    assert len(scalars(out, "/lp/out")[0]) == 1000


def test_the_rerun_view_block_writes_its_inputs(tmp_path):
    graph = tmp_path / "b.yaml"
    graph.write_text("""\
graph: block_view
rate: 1000
frame: 7
duration: 0.5
blocks:
  src:  {type: sine_wave, frequency: 3.0}
  two:  {type: gain, gain: [1.0, 2.0]}
  show: {type: rerun_view, inputs: 1, names: [sine], file: shown.rrd, batch: 0.05}
wires:
  - src -> two -> show
""")
    report = run(graph, taps=["two.out"])
    t, rows = scalars(tmp_path / "shown.rrd", "/sine")
    assert np.allclose(t, np.arange(500) / 1000.0)
    assert rows.shape == (500, 2) and np.array_equal(rows, report.result.signals["two.out"])


def test_the_command_says_what_it_viewed(tmp_path, capsys):
    out = tmp_path / "cmd.rrd"
    assert cli_main(["run", str(EMG), "--duration", "1", "--rrd", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"viewed 7 signals in 6 panels ({out})" in text
    assert "/chain/env/out" in entity_paths(out)


def test_spawning_a_viewer_without_a_display_is_a_clear_error(tmp_path, capsys, monkeypatch):
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)
    assert cli_main(["run", str(EMG), "--duration", "0.1", "--view"]) == 1
    err = capsys.readouterr().err
    assert "error: the rerun viewer could not start" in err and "Traceback" not in err
    assert "--rrd FILE" in err


class _SlowLogger:
    """Takes 20 ms a batch: a viewer that cannot keep up."""

    def __init__(self):
        self.logged = 0

    def frames(self, frames):
        time.sleep(0.02)
        self.logged += sum(len(rows) for _, rows in frames.values())     # rows: batches may be joined

    def warn(self, frames, text):
        self.warned = text


def test_a_paced_run_drops_what_the_viewer_cannot_take_and_never_waits():
    logger = _SlowLogger()
    worker = LoggingThread(logger, paced=True, size=4)
    worker.start()
    start = time.perf_counter()
    for i in range(200):
        worker.put({"a.out": (i, np.zeros((1, 1)))})
    handed_over = time.perf_counter() - start
    worker.finish()
    assert worker.dropped > 150 and logger.logged + worker.dropped == 200
    assert handed_over < 0.02 * 20     # far less than logging them would take


def test_a_simulation_waits_for_the_viewer_and_loses_nothing():
    logger = _SlowLogger()
    worker = LoggingThread(logger, paced=False, size=2)
    worker.start()
    feeder = threading.Thread(target=lambda: [worker.put({"a.out": (i, np.zeros((1, 1)))}) for i in range(20)])
    feeder.start()
    feeder.join()
    worker.finish()
    assert worker.dropped == 0 and logger.logged == 20


class _TimedLogger:
    """Notes when (wall clock) each batch was logged."""

    def __init__(self):
        self.at = []

    def frames(self, frames):
        self.at.append(time.perf_counter())


def test_a_batch_that_spans_the_gather_is_logged_as_it_comes_and_a_short_one_is_gathered(monkeypatch):
    from pipeline.view import worker as worker_module
    monkeypatch.setattr(worker_module, "GATHER_SECONDS", 4.0)      # long: no wait ends by chance
    logger = _TimedLogger()
    worker = LoggingThread(logger, paced=True)
    worker.start()
    sent = time.perf_counter()
    worker.put({"a.out": (0, np.zeros((8000, 1)))}, (0.0, 4.0))       # 4 s of sample clock: at once
    while not logger.at and time.perf_counter() - sent < 3.0:
        time.sleep(0.001)
    assert logger.at and logger.at[0] - sent < 2.0
    worker.put({"a.out": (8000, np.zeros((20, 1)))}, (4.0, 4.01))      # 10 ms: gathered
    time.sleep(0.3)
    assert len(logger.at) == 1
    worker.finish()
    assert len(logger.at) == 2


def test_a_run_over_zenoh_is_viewed_from_the_collector(tmp_path):
    out = tmp_path / "chain3.rrd"
    graph = ROOT / "tests" / "transport" / "graphs" / "chain3.yaml"
    report = run(graph, duration=0.5, placement="threads", taps=["out.out", "mix.out"], view=Targets(rrd=out))
    assert report.session and report.viewer.dropped == 0
    for name in ("out.out", "mix.out"):
        t, rows = scalars(out, "/" + name.replace(".", "/"))
        assert np.allclose(t, np.arange(500) / 1000.0)
        assert np.array_equal(rows[:, 0], report.result.signals[name])


def test_a_run_over_zenoh_viewed_without_taps_keeps_no_signals_as_one_in_process_does(tmp_path):
    """The collector hands what it collects to the viewer and keeps nothing for a result no one
    asked for (a live session viewed for an hour would hold every frame); the view is whole."""
    graph = ROOT / "tests" / "transport" / "graphs" / "chain3.yaml"
    over_zenoh = run(graph, duration=0.5, placement="threads", view=Targets(rrd=tmp_path / "zenoh.rrd"))
    in_process = run(graph, duration=0.5, placement="in-process", view=Targets(rrd=tmp_path / "local.rrd"))
    assert over_zenoh.result.signals == {} and in_process.result.signals == {}
    assert over_zenoh.result.samples == in_process.result.samples == 500
    for name in over_zenoh.viewer.taps:
        path = "/" + "/".join(name)
        (t, rows), (t_ref, rows_ref) = scalars(tmp_path / "zenoh.rrd", path), scalars(tmp_path / "local.rrd", path)
        assert len(t) == 500 and np.array_equal(t, t_ref) and np.array_equal(rows, rows_ref)


def test_the_json_schema_knows_views():
    import jsonschema
    from pipeline.graph import load_file, plain_data
    from pipeline.schema import graph_schema
    validator = jsonschema.Draft202012Validator(graph_schema())
    data = plain_data(load_file(ROOT / "bench" / "view_16_signals.yaml").data)
    assert not list(validator.iter_errors(data))
    data["views"]["noise"]["plot"] = "line"
    data["views"]["mixed"]["windw"] = 5
    assert len(list(validator.iter_errors(data))) == 2
