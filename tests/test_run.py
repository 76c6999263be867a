"""The README's test command, tests/run.py: the tests marked serial run beside the others, in a
process of their own at the ordinary priority, the others in workers (one more than the CPUs)
at a lower one."""
import os
import subprocess
import sys
from pathlib import Path

from tests.run import COMPILING_NICENESS, NO_TESTS_COLLECTED, compiling_workers, exit_status

ROOT = Path(__file__).resolve().parents[1]
MAX_NICENESS = 19               # Linux: the lowest priority

PHASES = '''
import os
import time

import pytest

ORDINARY = int(os.environ["ORDINARY_NICENESS"])
LOWER = int(os.environ["LOWER_NICENESS"])


def wait_for(name, timeout=60):
    """Each phase leaves a file and waits for the other's: they run at the same time."""
    end = time.monotonic() + timeout
    while not os.path.exists(name) and time.monotonic() < end:
        time.sleep(0.05)
    return os.path.exists(name)


@pytest.mark.serial
def test_serial_at_the_ordinary_priority_beside_the_others():
    open("serial-started", "w").close()
    assert os.nice(0) == ORDINARY
    assert wait_for("compiling-started")


def test_compiling_at_a_lower_priority():
    open("compiling-started", "w").close()
    assert os.nice(0) == LOWER
    assert os.environ["PYTEST_XDIST_WORKER_COUNT"] == os.environ["COMPILING_WORKERS"]
    assert wait_for("serial-started")


@pytest.mark.serial
def test_a_serial_failure():
    assert os.environ.get("FAIL_SERIAL") != "1"
'''


def run_phases(folder: Path, fail_serial: bool) -> subprocess.CompletedProcess:
    (folder / "test_phases.py").write_text(PHASES, encoding="utf-8")
    (folder / "pytest.ini").write_text("[pytest]\nmarkers =\n    serial: the serial phase\n", encoding="utf-8")
    ordinary = os.nice(0)           # this test runs in a compiling worker itself under tests/run.py
    lower = min(ordinary + COMPILING_NICENESS, MAX_NICENESS)
    env = dict(os.environ, ORDINARY_NICENESS=str(ordinary), LOWER_NICENESS=str(lower),
               COMPILING_WORKERS=str(compiling_workers()),
               FAIL_SERIAL="1" if fail_serial else "0",
               PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "tests.run", "-p", "no:cacheprovider",
                           "--rootdir", str(folder), "-c", str(folder / "pytest.ini"), str(folder)],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=300)


def test_the_serial_tests_run_beside_the_others_at_the_ordinary_priority(tmp_path):
    proc = run_phases(tmp_path, fail_serial=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    compiling, serial = proc.stdout.split("the tests marked serial")
    assert "\n1 passed in" in compiling                  # xdist's summary counts no deselected tests
    assert "2 passed, 1 deselected" in serial


def test_a_failure_in_the_serial_phase_fails_the_command(tmp_path):
    proc = run_phases(tmp_path, fail_serial=True)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "FAILED test_phases.py::test_a_serial_failure" in proc.stdout


def test_the_exit_status_is_the_first_failing_phases():
    assert exit_status(0, 0) == 0
    assert exit_status(1, 0) == 1
    assert exit_status(0, 2) == 2
    assert exit_status(NO_TESTS_COLLECTED, 0) == 0               # an option left one phase no test
    assert exit_status(NO_TESTS_COLLECTED, NO_TESTS_COLLECTED) == NO_TESTS_COLLECTED
    assert exit_status(NO_TESTS_COLLECTED, 1) == 1
