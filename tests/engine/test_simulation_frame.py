"""A run that is not live chooses its own frame (pipeline.validation.simulation_frame): as long
as ten seconds of sample clock, the run, the frames' memory and the delays carrying feedback
between nodes allow; a live run and --frame keep theirs; no result changes."""
import numpy as np
import pytest

from pipeline import validation
from pipeline.cli.running import run_summary
from pipeline.runner import run
from pipeline.validation import load_model, simulation_frame


def chain(frame=10) -> dict:
    return {"graph": "chain", "rate": 1000, "frame": frame,
            "blocks": {"ref": {"type": "sine_wave", "frequency": 3.0},
                       "err": {"type": "sum", "signs": "+-"},
                       "ctrl": {"type": "gain", "gain": 0.5},
                       "back": {"type": "unit_delay"}},
            "wires": ["ref -> err.in1", "err -> ctrl -> back -> err.in2"]}


def split_loop(delay: int) -> dict:
    """The loop over two nodes, carried from b back to a by a delay of `delay` samples."""
    g = chain()
    g["blocks"]["back"] = {"type": "delay", "length": delay}
    g["nodes"] = {"a": ["ref", "err"], "b": ["ctrl", "back"]}
    return g


def test_a_simulation_frame_is_ten_seconds_of_whole_graph_frames_or_the_run():
    model = load_model(chain(frame=7))
    assert validation.SIMULATION_FRAME_SECONDS == 10.0
    assert simulation_frame(model, 60_000) == 7 * (10_000 // 7)   # 9996: ten seconds, in graph frames
    assert simulation_frame(model, 300) == 294                      # never past the run
    assert simulation_frame(model, 3) == 7                          # never below the graph's frame


def test_the_frames_memory_bounds_it(monkeypatch):
    model = load_model(chain())
    per_sample = 4 * 8          # four float64 outputs of width 1, each with a frame of its own
    monkeypatch.setattr(validation, "SIMULATION_FRAME_BYTES", 200 * per_sample)
    assert simulation_frame(model, 60_000) == 200


def test_a_delay_carrying_feedback_between_nodes_bounds_it():
    model = load_model(split_loop(delay=30))
    assert simulation_frame(model, 60_000) == 30          # the delay still sends a frame ahead
    # and validation accepts that frame: the loop still crosses through the delay
    assert set(load_model(split_loop(delay=30), frame=30).nodes) == {"a", "b"}


def test_a_simulation_runs_in_its_own_frame_and_its_results_are_the_graphs_frames():
    own = run(chain(), duration=25.0, save=None, taps=["back.out", "err.out"])
    given = run(chain(), duration=25.0, frame=10, taps=["back.out", "err.out"])
    assert (own.frame, given.frame) == (10_000, 10)        # frames of 10 s, the last of 5 s
    for name in ("back.out", "err.out"):
        assert np.array_equal(own.result.signals[name], given.result.signals[name]), name
    assert "frame 10000, the simulation's own (the graph's: 10; --frame sets it)" in run_summary(own, False)[0]
    assert "frame 10)" in run_summary(given, False)[0]


def test_a_split_simulation_in_one_process_is_bounded_by_its_feedback_delay():
    own = run(split_loop(delay=40), duration=1.0, placement="in-process", taps=["back.out"])
    graph_frame = run(split_loop(delay=40), duration=1.0, frame=10, placement="in-process", taps=["back.out"])
    assert own.frame == 40
    assert np.array_equal(own.result.signals["back.out"], graph_frame.result.signals["back.out"])


def test_a_paced_run_keeps_the_graphs_frame():
    paced = run(chain(), duration=0.2, speed=20.0, placement="in-process")
    assert paced.frame == 10


@pytest.mark.parametrize("frame", [41, 1000])
def test_a_frame_longer_than_the_feedback_delay_is_refused_naming_it(frame):
    from pipeline.errors import UserError
    with pytest.raises(UserError) as info:
        run(split_loop(delay=40), duration=1.0, frame=frame, placement="in-process")
    assert "the delay 'back' knows 40 samples ahead" in info.value.render()


@pytest.mark.parametrize("latency", [100, 300, 30])
def test_an_analogue_output_bounds_it_by_its_latency(latency):
    # the valves' card runs D ticks ahead of its writes: a frame longer than D ticks would need
    # values not computed yet; a graph frame already longer stays (the device refuses it)
    model = load_model("graphs/reach_to_grasp.yaml",
                       set_args=["reach_hardware=subsystems/arm_daq.yaml", f"daq_latency={latency}"])
    outputs = [b for b in model.blocks.values() if b.cls.type == "analog_out"]
    assert outputs and model.frame == 100
    ticks = min(latency * model.ratio(b.name) for b in outputs)      # base samples
    own = int(validation.SIMULATION_FRAME_SECONDS * model.base_rate)
    assert simulation_frame(model, 10 ** 6) == max(100, min(ticks, own) // 100 * 100)


def test_a_frame_too_large_for_memory_is_refused_saying_how_large_it_may_be():
    from pipeline.errors import UserError
    with pytest.raises(UserError) as info:
        load_model(chain(), frame=10 ** 9)              # 4 signals × 8 bytes × 10⁹: 30 GB
    text = info.value.render()
    longest = (1 << 30) // (4 * 8)
    assert "--frame 1000000000: a frame of every signal of 'chain' would take 29.8 GB" in text
    assert f"--frame ≤ {longest}" in text
    assert load_model(chain(), frame=longest).frame == longest


@pytest.mark.parametrize("backend, frame", [("lsl", 300), ("simulated", 10_000)])
def test_a_real_streams_reader_bounds_it_by_lost_after(backend, frame):
    # a real stream arrives in real time in a simulation too: in frames much longer than
    # lost_after, a stream that stopped went unnoticed (the run filled and ended first)
    graph = {"graph": "stream", "rate": 1000, "frame": 20,
             "blocks": {"emg": {"type": "lsl_in", "backend": backend, "name": "amp", "channels": 2,
                                "lost_after": 0.3}}}
    assert simulation_frame(load_model(graph), 60_000) == frame
