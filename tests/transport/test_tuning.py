"""Live tuning over zenoh, with real sessions on loopback: `rehabflow set` changes a tunable
parameter of a running session at a sample its owner names, the recording holds it and replay
reproduces the run bit for bit; `rehabflow get` reads the values in force; bad input is a clear
error and leaves the session untouched."""
import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.changes import ParamChange

# two nodes; a deadline far beyond any stall of this machine, so that no input is ever replaced
# by the missing-input policy and the live run is exactly the simulation of its changes
GRAPH = """\
graph: tuned
rate: 1000
frame: 10
live: {deadline_ms: 5000}
blocks:
  src:   {type: sine_wave, amplitude: 1.0, frequency: 7.0}
  noise: {type: white_noise, seed: 3}
  mix:   {type: sum, signs: "++"}
  lp:    {type: butter_lowpass, cutoff: 40.0, order: 3}
  g:     {type: gain, gain: 2.5}
  alpha: {type: constant, value: 0.6}
  law:   {type: stim_intensity_law, k1: 14.0, k2: 43.0, rate: 20}
wires:
  - src -> mix.in1
  - noise -> mix.in2
  - mix -> lp -> g
  - alpha -> law.alpha
nodes:
  acquire: [src, noise, mix]
  control: [lp, g, alpha, law]
"""


def start_session(tx, path, *args):
    """`rehabflow run PATH ARGS` started; (its process, its session id) once every node runs."""
    from pipeline.transport import sessions
    proc = tx.start_cli("run", path, *args)
    info = tx.wait_for(lambda: next((s for s in sessions.running() if s.graph == str(path)), None), 120)
    assert info, "the session did not start"

    def running():
        got = tx.cli("status", "--session", info.session, "--json", timeout=60)
        if got.returncode:
            return False
        nodes = [v for k, v in json.loads(got.stdout)["members"].items() if k.startswith("node:")]
        return len(nodes) == 2 and all(v["state"] == "running" for v in nodes)
    assert tx.wait_for(running, 180, 0.5), "the nodes did not all start"
    return proc, info.session


def accepted(stdout: str) -> dict:
    """'block.param' -> (value text, sample) of each change `rehabflow set` printed."""
    out = {}
    for line in stdout.splitlines():
        target, _, rest = line.partition(" = ")
        value, _, rest = rest.partition(" from sample ")
        out[target] = (value, int(rest.split()[0]))
    return out


def test_a_change_set_while_live_is_recorded_at_its_sample_and_replay_reproduces_the_run(tx, tmp_path):
    from pipeline.recording import load
    from pipeline.replay import replay
    path = tmp_path / "tuned.yaml"
    path.write_text(GRAPH, encoding="utf-8")
    out = tmp_path / "live.mcap"
    proc, session = start_session(tx, path, "--duration", 20, "--speed", 1, "--record", out)
    both = tx.cli("set", session, "g.gain=-1.5", "lp.cutoff=15")        # one node: one sample
    assert both.returncode == 0, both.stderr
    changed = accepted(both.stdout)
    assert changed.keys() == {"g.gain", "lp.cutoff"} and changed["g.gain"][0] == "-1.5"
    sample = changed["g.gain"][1]
    assert changed["lp.cutoff"] == ("15", sample)
    assert f"(t = {sample / 1000:.3f} s), node control" in both.stdout
    other = tx.cli("set", "--session", session, "src.amplitude=0.5")       # the other node
    assert other.returncode == 0, other.stderr
    source_sample = accepted(other.stdout)["src.amplitude"][1]
    got = tx.cli("get", session, "g.gain")
    assert got.returncode == 0 and got.stdout.strip() == "g.gain = [-1.5]  tunable", got.stdout
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 0, stderr
    assert f"g.gain = -1.5 at sample {sample}" in stderr                     # said where the run shows
    assert sample % 10 == 0 and source_sample % 10 == 0                       # frame boundaries

    rec = load(out)
    assert rec.changes == sorted([ParamChange(sample, "g", "gain", -1.5), ParamChange(sample, "lp", "cutoff", 15),
                                  ParamChange(source_sample, "src", "amplitude", 0.5)], key=lambda c: c.sample)
    g, lp = rec["g.out"].data, rec["lp.out"].data
    assert len(g) == 20000
    assert np.array_equal(g[:sample], 2.5 * lp[:sample]) and np.array_equal(g[sample:], -1.5 * lp[sample:])
    result = replay(out)
    assert result.reproduced and len(result.compared) == len(rec.signals), result.differing
    # and the same changes given beforehand, in one process, make the same bytes
    saved = tmp_path / "planned.npz"
    planned = tx.cli("run", path, "--duration", 20, "--in-process", "--save", saved,
                     "--change", f"{sample / 1000}:g.gain=-1.5", "--change", f"{sample / 1000}:lp.cutoff=15",
                     "--change", f"{source_sample / 1000}:src.amplitude=0.5")
    assert planned.returncode == 0, planned.stderr
    reference = np.load(saved)
    for name in rec.signals:
        assert reference[name].tobytes() == rec[name].data.tobytes(), name

    ended = tx.cli("set", "--session", session, "g.gain=1")
    assert ended.returncode == 1
    assert f"no session '{session}' is running on this machine" in ended.stderr


@pytest.fixture(scope="module")
def armed_session(tx_module, tmp_path_factory):
    """The graph running live for an hour, allowed to arm (`--arm`); its session id."""
    path = tmp_path_factory.mktemp("armed") / f"tuned-{time.monotonic_ns()}.yaml"
    path.write_text(GRAPH, encoding="utf-8")
    _, session = start_session(tx_module, path, "--duration", 3600, "--speed", 1, "--arm")
    return session


@pytest.mark.parametrize("args, words", [
    (["gg.gain=2"], ["session {s} has no block 'gg'", "did you mean 'g'?"]),
    (["g.gian=2"], ["g (gain) has no parameter 'gian'", "did you mean 'gain'?"]),
    (["lp.order=4"], ["lp.order is not tunable: it cannot change while the session runs",
                      "allowed: tunable parameters of lp (butter_lowpass): cutoff"]),
    (["noise.seed=4"], ["noise.seed is not tunable", "noise (white_noise) has no tunable parameter"]),
    (["lp.cutoff=600"], ["lp.cutoff: 600 Hz is at or above the Nyquist frequency 500 Hz", "--> set lp.cutoff"]),
    (["lp.cutoff=fast"], ["lp.cutoff: expected a number, got 'fast'"]),
    (["g.gain=[1, 2]"], ["g.gain cannot change while running: it changes the size of the block's data 'gain'"]),
    (["g.gain=3", "lp.cutoff=-5"], ["lp.cutoff: -5 Hz is out of range"]),          # all or none: g unchanged
    (["law.max_current=20"], ["FPL (grasp): max_current would rise from 15 to 20 mA while the stimulator "
                              "may be armed"]),
    (["g.gain"], ["set 'g.gain': expected BLOCK.PARAM=VALUE after the session"]),
    (["g.gain=2", "lp.cutoff"], ["set 'lp.cutoff': expected BLOCK.PARAM=VALUE"]),
])
def test_bad_input_is_a_clear_error_and_the_session_is_untouched(tx, armed_session, args, words):
    proc = tx.cli("set", "--session", armed_session, *args)
    assert proc.returncode == 1 and proc.stdout == "", (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and proc.stderr.startswith("error: ")
    for text in words:
        assert text.format(s=armed_session) in proc.stderr, proc.stderr
    got = json.loads(tx.cli("get", "--session", armed_session, "--json").stdout)
    control = got["nodes"]["control"]
    assert control["state"] == "running" and control["pending"] == []
    assert control["blocks"]["g"]["params"]["gain"]["value"] == [2.5]
    assert control["blocks"]["lp"]["params"]["cutoff"]["value"] == 40.0
    assert control["blocks"]["law"]["params"]["max_current"]["value"] == [15.0]


def test_get_shows_every_value_in_force_and_marks_the_tunable_ones(tx, armed_session):
    every = tx.cli("get", "--session", armed_session)
    assert every.returncode == 0, every.stderr
    lines = every.stdout.splitlines()
    assert lines[0] == f"session {armed_session}"
    assert any(line.startswith("node control (running; in force at sample ") for line in lines)
    assert "  lp (butter_lowpass)" in lines
    assert [line.split() for line in lines if line.split()[:1] in (["cutoff"], ["order"])] == \
        [["cutoff", "40", "Hz", "tunable"], ["order", "3"]]
    block = tx.cli("get", "--session", armed_session, "law")
    assert "    k1           14 mA  tunable" in block.stdout.splitlines()
    assert "    frequency    20 Hz" in block.stdout.splitlines()
    assert "node acquire" not in block.stdout
    wrong = tx.cli("get", "--session", armed_session, "law.levl")
    assert wrong.returncode == 1 and "law (stim_intensity_law) has no parameter 'levl'" in wrong.stderr
    assert "did you mean 'level'?" in wrong.stderr
    assert "has no block 'lw'" in tx.cli("get", "--session", armed_session, "lw.k1").stderr


def test_an_armed_limit_may_go_down(tx, armed_session):
    down = tx.cli("set", armed_session, "law.max_current=[12, 15]")
    assert down.returncode == 0, down.stderr
    assert accepted(down.stdout)["law.max_current"][0] == "[12, 15]"
    now = tx.cli("get", armed_session, "law.max_current")
    assert now.stdout.strip() == "law.max_current = [12, 15] mA  tunable"
    up = tx.cli("set", armed_session, "law.max_current=15")
    assert up.returncode == 1 and "max_current would rise from 12 to 15 mA" in up.stderr
    back = tx.cli("set", "--session", armed_session, "law.max_current=[12, 15]")     # equal: narrows
    assert back.returncode == 0, back.stderr


def test_set_and_get_without_a_session_say_how_to_start_one(tx, tmp_path):
    for args in (["set", "g.gain=1"], ["get"], ["get", "g"]):
        proc = tx.cli(*args, env={"REHABFLOW_CACHE_DIR": str(tmp_path / "empty")})
        assert proc.returncode == 1, proc.stderr
        assert "no rehabflow session is running on this machine" in proc.stderr and "Traceback" not in proc.stderr


def test_a_node_that_has_finished_refuses_a_change_saying_so():
    from pipeline.errors import UserError
    from pipeline.transport.tuning import TuningService
    runner = SimpleNamespace(name="control", state="finished", end_sample=2000, control=SimpleNamespace(stop_now=None))
    with pytest.raises(UserError) as caught:
        TuningService(runner)._accept([("g", "gain", 1.0)])
    assert caught.value.messages == ["the session has ended: node 'control' finished at sample 2000"]
