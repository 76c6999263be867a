"""Health: every node and the launcher see a node die. A killed node is noticed within 100 ms
(its TCP links close as soon as the kernel has torn the process down: 10–40 ms for a node here);
a hung one within about the lease (1 s). The bounds asserted leave a margin for a busy machine."""
import os
import signal
import threading
import time

from pipeline.validation import load_model
from pipeline.transport.launcher import Launcher

CHAIN = os.path.join(os.path.dirname(__file__), "graphs", "chain3.yaml")


def launch(speed=1.0):
    model = load_model(CHAIN)
    lines = []
    launcher = Launcher(model, graph=CHAIN, samples=3_600_000, speed=speed, log=lines.append)
    launcher.prepare()
    return launcher, lines


KILLED_BOUND = 0.25      # s: the 100 ms, with a margin for a shared 2-core machine


def pid_of(launcher, node):
    return int(launcher.collector.members[("node", node)].info["pid"])


def test_a_killed_node_is_noticed_within_100_ms_by_every_node_and_the_launcher():
    launcher, lines = launch()
    killed = {}

    def kill_filter():
        time.sleep(1.0)
        killed["at"] = time.monotonic()                 # CLOCK_MONOTONIC: the same for every process here
        os.kill(pid_of(launcher, "filter"), signal.SIGKILL)
    threading.Thread(target=kill_filter, daemon=True).start()
    try:
        launcher.run()
    finally:
        launcher.close()
    c = launcher.collector
    assert launcher.outcome.status == 1 and "node 'filter'" in launcher.outcome.message
    # the launcher (the CLI) saw the token go, and said so
    seen = dict((name, at) for name, at in c.lost_log)
    print(f"launcher saw it after {(seen['filter'] - killed['at']) * 1000:.1f} ms")
    assert seen["filter"] - killed["at"] < KILLED_BOUND, seen["filter"] - killed["at"]
    assert any("lost node 'filter'" in line or "node 'filter' died (SIGKILL)" in line for line in lines), lines
    # so did both other nodes (each reported when)
    by_node = {who: at for who, lost, at, host in c.seen_lost if lost == "filter"}
    assert set(by_node) == {"acquire", "control"}, c.seen_lost
    for who, at in by_node.items():
        print(f"node {who} saw it after {(at - killed['at']) * 1000:.1f} ms")
        assert at - killed["at"] < KILLED_BOUND, (who, at - killed["at"])


def test_a_hung_node_is_noticed_within_the_lease():
    launcher, lines = launch()
    hung = {}

    def stop_control():
        time.sleep(1.0)
        hung["pid"] = pid_of(launcher, "control")
        hung["at"] = time.monotonic()
        os.kill(hung["pid"], signal.SIGSTOP)           # alive, but silent: no TCP close
    threading.Thread(target=stop_control, daemon=True).start()
    try:
        launcher.run()
    finally:
        if "pid" in hung:
            os.kill(hung["pid"], signal.SIGCONT)
        launcher.close()
    c = launcher.collector
    # Who notices first varies: each peer's link to the hung node expires on its own lease, and
    # until the last one does, zenoh may route the token to the launcher again through a peer
    # that still has it ("node 'control' is back after 0.01 s"). Then the other nodes' reports
    # are what ends the run; the launcher hears them as "lost" events.
    noticed = [at for name, at in c.lost_log if name == "control"]
    noticed += [at for who, lost, at, host in c.seen_lost if lost == "control"]
    assert noticed, lines
    # lease 1 s with 4 keep-alives: about 0.75–1.5 s; the bound here leaves room for a busy machine
    assert min(noticed) - hung["at"] < 5.0
    assert launcher.outcome.status == 1 and "control" in launcher.outcome.message
