"""Live runs (paced by the wall clock): an input that misses its deadline is replaced by the
graph's policy (hold / zeros), counted, flagged in the output frames and shown; the frame that
comes too late is counted and dropped; the run goes on."""
import json
import os
import signal
import time

import numpy as np
import pytest

from pipeline.frames import FLAG_HELD, FLAG_ZEROS, decode

GRAPH = """\
graph: paced
rate: 100
frame: 5
live: {{deadline_ms: 60, missing: {policy}}}
blocks:
  src: {{type: ramp, slope: 1.0, initial: 1.0}}      # rising: a held value never equals a new one
  g:   {{type: gain, gain: 3.0}}
wires:
  - src -> g
nodes:
  acq:  [src]
  work: [g]
"""


@pytest.mark.parametrize("policy, flag", [("hold", FLAG_HELD), ("zeros", FLAG_ZEROS)])
def test_a_late_input_is_replaced_by_the_policy_counted_flagged_and_the_run_goes_on(tx, tmp_path, policy, flag):
    from mcap.reader import make_reader
    from pipeline.transport import sessions
    path = tmp_path / f"paced-{policy}.yaml"
    path.write_text(GRAPH.format(policy=policy), encoding="utf-8")
    out, rec = tmp_path / "run.npz", tmp_path / "run.mcap"
    proc = tx.start_cli("run", path, "--duration", 6.0, "--speed", 1, "--save", out, "--record", rec)
    info = tx.wait_for(lambda: next((s for s in sessions.running() if s.graph == str(path)), None), 120)
    assert info

    def acq():
        got = tx.cli("status", "--session", info.session, "--json", timeout=60)
        if got.returncode:
            return None
        member = json.loads(got.stdout)["members"].get("node:acq")
        return member if member and member["state"] == "running" and member["window"] > 40 else None
    member = tx.wait_for(acq, 120, 0.3)
    assert member, "the session did not get going"
    os.kill(member["pid"], signal.SIGSTOP)            # the producer hangs for 0.6 s (less than the lease)
    time.sleep(0.6)
    os.kill(member["pid"], signal.SIGCONT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    late = int(stdout.split("late frames ")[1].split(",")[0])
    assert late > 0, stdout                           # the frames of the pause came, too late
    assert "missing at its deadline" in stderr and policy in stderr
    saved = np.load(out)
    src, g = saved["src.out"], saved["g.out"]
    assert len(src) == len(g) == 600
    normal = g == 3.0 * src
    replaced = ~normal
    assert 5 <= replaced.sum() <= 300, replaced.sum()          # the pause, window by window
    windows = np.flatnonzero(replaced.reshape(-1, 5).all(axis=1))
    assert np.array_equal(np.flatnonzero(replaced.reshape(-1, 5).any(axis=1)), windows)
    for w in windows:                                           # what the policy says
        block = g[5 * w:5 * w + 5]
        if policy == "zeros":
            assert np.all(block == 0.0)
            continue
        # hold: the last sample of the newest frame that had arrived (late ones too), so the
        # last sample of a window before w, no earlier than the last window computed normally
        assert np.all(block == block[0])
        before = [v for v in range(w) if v not in set(windows)]
        ends = 3.0 * src[4::5][before[-1] if before else 0:w]
        assert block[0] in ends, (w, block[0])
    # and the recorded g.out frames carry the flag exactly there
    with open(rec, "rb") as f:
        frames = [decode(m.data) for _, c, m in make_reader(f).iter_messages() if c.topic.endswith("/g/out")]
    flagged = [fr.seq for fr in frames if fr.flags & flag]
    assert flagged == list(windows)
