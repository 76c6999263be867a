"""`rehabflow emulate rehastim2` as a user runs it: it prints its port, a PC connects and
stimulates through it, Ctrl-C ends it with a summary and its log."""
import signal
import subprocess
import sys

from blocks.io.rehastim2.codec import ChannelEntry, InitChannelListMode, StartChannelListMode, StopChannelListMode
from blocks.io.rehastim2.emulator import load_log
from blocks.io.rehastim2.link import Rehastim2Link


def test_emulate_prints_its_port_and_runs_until_ctrl_c(tmp_path):
    log = tmp_path / "device.jsonl"
    process = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "emulate", "rehastim2", "--record", str(log)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = process.stdout.readline().strip()
        assert port.startswith("/dev/pts/")
        with Rehastim2Link.open(port) as link:
            assert link.connect() == 0
            assert link.request(InitChannelListMode(active_channels=[3], main_code=98)).ok
            assert link.request(StartChannelListMode(entries=[ChannelEntry(width_us=100, current_ma=6)])).ok
            assert link.request(StopChannelListMode()).ok
    finally:
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=10)
    assert process.returncode == 0
    assert "connected" in err and "stimulation started" in err and "stopped: StopChannelListMode" in err
    assert "rehabflow emulate" not in err and "rehastim2 emulator stopped: 5 frames received" in err
    kinds = [r["kind"] for r in load_log(log)]
    assert kinds[0] == "start" and "pulse" in kinds


def test_emulate_never_overwrites_a_log(tmp_path):
    log = tmp_path / "device.jsonl"
    log.write_text("")
    done = subprocess.run([sys.executable, "-m", "pipeline.cli", "emulate", "rehastim2", "--record", str(log)],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 1 and f"error: {log} exists; a log is never overwritten" in done.stderr
