"""Progress bars (rich): drawn with an ETA when standard error is a terminal, never with -q
or into a pipe (a log, a test, CI)."""
import os
import pty
import subprocess
import sys
from pathlib import Path

from pipeline.progress import SampleProgress, progress_bar

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "recordings" / "emg_intent-sample.mcap"


def export_on_a_terminal(tmp_path, *extra) -> tuple[int, str, str]:
    """Run an export with standard error on a pseudo-terminal: (status, stdout, what the terminal got)."""
    master, slave = pty.openpty()
    env = {**os.environ, "TERM": "xterm", "COLUMNS": "120", "PYTHONWARNINGS": "ignore"}
    env.pop("NO_COLOR", None)
    child = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "export", str(SAMPLE), "--format", "foxglove",
                              "-o", str(tmp_path / f"out{len(extra)}.mcap"), *extra],
                             stdout=subprocess.PIPE, stderr=slave, env=env)
    os.close(slave)
    screen = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:          # the child closed the terminal
            break
        if not chunk:
            break
        screen += chunk
    out = child.stdout.read().decode()
    status = child.wait()
    os.close(master)
    return status, out, screen.decode(errors="replace")


def test_a_terminal_gets_a_bar_with_an_eta(tmp_path):
    status, out, screen = export_on_a_terminal(tmp_path)
    assert status == 0 and "JSON messages" in out
    assert "exporting emg_intent-sample.mcap" in screen and "ETA" in screen and "%" in screen


def test_quiet_and_pipes_get_none(tmp_path):
    status, out, screen = export_on_a_terminal(tmp_path, "-q")
    assert status == 0 and "ETA" not in screen and "exporting" not in screen
    piped = subprocess.run([sys.executable, "-m", "pipeline.cli", "export", str(SAMPLE), "--format", "foxglove",
                            "-o", str(tmp_path / "piped.mcap")], capture_output=True, text=True)
    assert piped.returncode == 0 and "ETA" not in piped.stderr and piped.stderr.strip() == ""


def test_the_sample_listener_reports_samples_run():
    seen = []
    SampleProgress(seen.append).frame(200, 100, {})
    assert seen == [300]
    with progress_bar("nothing", quiet=True) as advance:
        advance(0.5)        # a no-op
