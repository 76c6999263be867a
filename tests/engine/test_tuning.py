"""Changes while a run goes, in one process: what a running node accepts (pipeline/runtime/
tuning.py: tunable, the load-time checks against the block as it will be, the block's own
check_change when the run may be armed), what a change may never do (resize the state, replace
an open I/O block), and that a run leaves its model as it found it."""
import threading

import numpy as np
import pytest

from pipeline.block import RunContext
from pipeline.block.docs import render_documentation
from pipeline.changes import ParamChange
from pipeline.errors import UserError
from pipeline.registry import load_library
from pipeline.runtime import Session
from pipeline.runtime.tuning import armed, check_live_changes, values_in_force
from pipeline.testing import block_graph
from pipeline.validation import load_model

TUNED = {"graph": "tuned", "rate": 1000, "frame": 10,
         "blocks": {"x": {"type": "from_workspace", "data": np.linspace(-1.0, 1.0, 200)},
                    "sat": {"type": "saturation", "lower": -0.2, "upper": 0.5},
                    "lp": {"type": "butter_lowpass", "cutoff": 40.0, "order": 2},
                    "alpha": {"type": "constant", "value": 0.6},
                    "law": {"type": "stim_intensity_law", "k1": 14.0, "k2": 43.0, "rate": 20}},
         "wires": ["x -> sat -> lp", "alpha -> law.alpha"]}


@pytest.fixture(scope="module")
def node():
    """The one node of TUNED, compiled (it never runs: the checks only read it)."""
    session = Session(load_model(TUNED))
    return session.node_of("sat")


def refusal(node, wanted, sample=100, pending=(), is_armed=False) -> str:
    with pytest.raises(UserError) as caught:
        check_live_changes(node, wanted, sample, list(pending), is_armed)
    return caught.value.render()


def test_an_accepted_change_is_a_param_change_at_the_sample_given(node):
    changes = check_live_changes(node, [("lp", "cutoff", 25.0), ("sat", "upper", 0.4)], 120, [], False)
    assert changes == [ParamChange(120, "lp", "cutoff", 25.0), ParamChange(120, "sat", "upper", 0.4)]
    assert node.plan.model.blocks["lp"].inst.p.cutoff == 40.0          # checked, not applied


def test_a_parameter_that_is_not_tunable_is_refused_with_the_tunable_ones_named(node):
    text = refusal(node, [("lp", "order", 3)])
    assert "error: lp.order is not tunable: it cannot change while the session runs" in text
    assert "--> set lp.order" in text and "allowed: tunable parameters of lp (butter_lowpass): cutoff" in text
    assert "x (from_workspace) has no tunable parameter" in refusal(node, [("x", "after_end", "zero")])


def test_an_unknown_parameter_a_bad_value_and_a_value_out_of_range_say_so_where_the_user_was(node):
    text = refusal(node, [("lp", "cutof", 3.0)])
    assert "lp (butter_lowpass) has no parameter 'cutof'" in text and "did you mean 'cutoff'?" in text
    text = refusal(node, [("lp", "cutoff", "fast")])
    assert "lp.cutoff: expected a number, got 'fast'" in text and "--> set lp.cutoff" in text
    assert "--> change" not in text
    assert "Nyquist frequency 500 Hz" in refusal(node, [("lp", "cutoff", 600.0)])
    assert "lp.cutoff: -1 Hz is out of range" in refusal(node, [("lp", "cutoff", -1.0)])


def test_changes_are_checked_together_and_on_top_of_those_already_due(node):
    assert "lower limit 0.7 is above the upper limit 0.5" in refusal(node, [("sat", "lower", 0.7)])
    both = [("sat", "upper", 1.0), ("sat", "lower", 0.7)]         # the second sees the first
    assert len(check_live_changes(node, both, 100, [], False)) == 2
    due = [ParamChange(100, "sat", "upper", 1.0)]                    # pending, due at the same sample
    assert check_live_changes(node, [("sat", "lower", 0.7)], 100, due, False)
    assert "above the upper limit" in refusal(node, [("sat", "lower", 0.7)], sample=90, pending=due)


def test_a_change_that_would_make_a_planned_one_invalid_is_refused(node):
    later = [ParamChange(180, "sat", "lower", 0.4)]
    text = refusal(node, [("sat", "upper", 0.3)], sample=100, pending=later)
    assert "it would make the change planned at sample 180 (sat.lower = 0.4) invalid" in text
    assert "lower limit 0.4 is above the upper limit 0.3" in text


def test_while_armed_a_stimulation_limit_may_only_go_down(node):
    text = refusal(node, [("law", "max_current", 20.0)], is_armed=True)
    assert ("law.max_current: FPL (grasp): max_current would rise from 15 to 20 mA while the stimulator "
            "may be armed") in text and "allowed: at most 15 mA while armed" in text
    assert "pulse_width would rise from 350 to 400 µs" in refusal(node, [("law", "pulse_width", [350, 400])],
                                                                 is_armed=True)
    for wanted in ([("law", "max_current", [12.0, 15.0])], [("law", "k1", 30.0)]):
        assert check_live_changes(node, wanted, 100, [], True)
    assert check_live_changes(node, [("law", "max_current", 20.0)], 100, [], False)     # not armed


@pytest.mark.parametrize("live, shadow, arming, operator, expected", [
    (False, False, "auto", True, False), (True, True, "auto", True, False), (True, False, "never", True, False),
    (True, False, "auto", False, True), (True, False, "operator", False, False),
    (True, False, "operator", True, True)])
def test_a_run_may_be_armed_when_live_not_a_shadow_and_allowed_to_arm(live, shadow, arming, operator, expected):
    said = threading.Event()
    if operator:
        said.set()
    assert armed(RunContext(live=live, shadow=shadow, arming=arming, operator_armed=said)) is expected


def test_the_values_in_force_mark_the_tunable_ones_and_summarise_a_long_one(node):
    values = values_in_force(node)
    assert values["lp"]["type"] == "butter_lowpass"
    assert values["lp"]["params"]["cutoff"] == {"value": 40.0, "unit": "Hz", "tunable": True,
                                                "allowed": "a number, > 0 [Hz]"}
    assert values["lp"]["params"]["order"]["tunable"] is False
    assert values["x"]["params"]["data"] == {"summary": "a ndarray of 200 items", "unit": "", "tunable": False,
                                             "allowed": "see the block's documentation"}


def test_a_change_that_would_resize_the_state_is_refused():
    graph = block_graph("moving_rms", {"window": 16}, {"in": np.ones(50)})
    session = Session(load_model(graph))
    with pytest.raises(UserError) as caught:
        session.run(50, changes=[ParamChange(20, "dut", "window", 8)])
    assert "dut.window cannot change while running: it changes the size of the block's state 'ring'" \
        in caught.value.render()


def test_a_run_leaves_its_model_as_it_found_it():
    model = load_model(TUNED)
    first = Session(model, taps=["sat.out"]).run(200, changes=[ParamChange(30, "sat", "upper", 0.1)])
    assert first.signals["sat.out"].max() == 0.1
    assert model.blocks["sat"].inst.p.upper[0] == 0.5
    again = Session(model, taps=["sat.out"]).run(200)
    assert again.signals["sat.out"].max() == 0.5


def test_an_io_block_takes_a_change_on_its_open_instance(scratch):
    graph = {"graph": "dial", "rate": 100, "frame": 4,
             "blocks": {"x": {"type": "constant", "value": 1.0}, "dial": {"type": "scratch_dial"}},
             "wires": ["x -> dial"]}
    model = load_model(graph)
    scratch.ScratchDial.seen.clear()
    Session(model).run(12, changes=[ParamChange(5, "dial", "setting", 3.0)])
    assert scratch.ScratchDial.seen == [(0, 1.0), (4, 1.0), (5, 3.0), (9, 3.0)]
    assert model.blocks["dial"].inst.p.setting == 1.0


def test_blocks_show_says_which_parameters_are_tunable():
    text = render_documentation(load_library()["stim_intensity_law"])
    assert ("Tunable:      k1, k2, level, min_current, max_current, pulse_width (while a session runs: "
            "rehabflow set BLOCK.PARAM=VALUE)") in text.splitlines()
    lines = text.splitlines()
    k1 = next(i for i, line in enumerate(lines) if line.split()[:1] == ["k1"])
    assert lines[k1 + 2].strip() == "tunable: may change while a session runs (rehabflow set)"
    assert "Tunable:      none" in render_documentation(load_library()["comb_filter"]).splitlines()
