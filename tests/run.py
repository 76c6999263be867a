"""The whole test suite, as the README runs it: `python -m tests.run [pytest options]`.

Most of the suite's time is numba compiling kernels from a cold cache, on one CPU per pytest
process: those tests run in pytest-xdist workers, one more than the CPUs (compiling_workers).
The tests marked `serial` are live runs paced by the wall clock against the emulated Rehastim2,
and a frame that starts late because compiles hold every CPU fails them. So they run beside the others, in one
pytest process of their own at the ordinary priority, while the compiling workers run at a lower
one (nice 10): the scheduler gives the live runs a CPU whenever they need one, the compiles the
rest. Run one after the other instead, the suite took about 1.4 times as long on a 2-core machine
(551-562 s against 392-408 s from a cold cache).

The compiling phase prints as it goes; the serial one's output follows once it has finished. The
exit status is pytest's: 0 when both phases passed, else the first failing phase's.
"""
from __future__ import annotations

import compileall
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from pipeline.cpus import usable_cpus

#: how much lower than the live runs' the compiling workers' priority is (nice increment)
COMPILING_NICENESS = 10
NO_TESTS_COLLECTED = 5         # pytest's exit status when an option selected none of a phase's tests
ROOT = Path(__file__).resolve().parent.parent


def write_project_bytecode() -> None:
    """The project's bytecode, written once: the suite starts hundreds of Python processes
    (nodes, `rehabflow` commands), and where PYTHONDONTWRITEBYTECODE is set (as on the CI
    machine) nothing writes it, so each compiled the ~170 modules it imports from source
    again (0.2-0.3 s of CPU per process). Up-to-date files are only checked."""
    for folder in ("pipeline", "blocks", "tests"):
        compileall.compile_dir(ROOT / folder, quiet=1)


def compiling_workers() -> int:
    """One worker more than the CPUs this process may run on: some tests wait on the wall clock
    (live runs, a browser, a cut link, stream resolves) and leave their worker's CPU idle, which
    the extra worker fills with compiling. On 2 CPUs, from a cold cache, three workers took 326 and
    309 s against 343 and 336 s for two, interleaved (four: 320 s)."""
    return usable_cpus() + 1


def pytest_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "pytest", "-q", *args]


def main(options: list[str]) -> int:
    write_project_bytecode()           # once, before both phases (each would write it at its start)
    with tempfile.TemporaryFile(mode="w+", encoding="utf-8") as serial_output:
        serial = subprocess.Popen(pytest_command("-m", "serial", *options), stdout=serial_output,
                                  stderr=subprocess.STDOUT)
        try:
            compiling = subprocess.run(pytest_command("-n", str(compiling_workers()), "-m", "not serial",
                                                      *options),
                                       preexec_fn=lambda: os.nice(COMPILING_NICENESS)).returncode
            serial.wait()
        finally:                       # interrupted: the serial phase stops too
            if serial.poll() is None:
                serial.terminate()
                serial.wait()
        serial_output.seek(0)
        print("\nthe tests marked serial (live runs against the emulated Rehastim2), run beside them:",
              flush=True)
        sys.stdout.write(serial_output.read())
    return exit_status(compiling, serial.returncode)


def exit_status(*phases: int) -> int:
    """0 if every phase passed (or an option left it no test), else the first failure's status."""
    failed = [status for status in phases if status not in (0, NO_TESTS_COLLECTED)]
    if failed:
        return failed[0]
    return NO_TESTS_COLLECTED if all(status == NO_TESTS_COLLECTED for status in phases) else 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except KeyboardInterrupt:
        sys.exit(130)
