import os
from pathlib import Path

import pytest

from blocks.io.rehastim2.device import DeviceOptions
from blocks.io.rehastim2.emulator import Rehastim2Emulator
from pipeline.block import registry
from tests.engine import scratch_blocks
from tests.run import write_project_bytecode

ROOT = Path(__file__).resolve().parent.parent
GRAPHS = ROOT / "graphs"
# tests import the project as installed (pip install -e .); tests/ itself is never on sys.path
# (only the project root, for tests.<folder>.<module> helpers), so tests/blocks cannot shadow blocks
os.environ.setdefault("REHABFLOW_CACHE_DIR", str(Path.home() / ".cache" / "rehabflow-tests"))


def pytest_sessionstart(session):
    """The project's bytecode written at the start (tests.run.write_project_bytecode); under
    pytest-xdist by the controller only, not every worker again."""
    if not hasattr(session.config, "workerinput"):
        write_project_bytecode()


@pytest.fixture
def scratch():
    """The scratch block types (tests/engine/scratch_blocks.py) registered for one test and
    removed again afterwards, so the library's registry stays the shipped one."""
    types = registry()
    for cls in scratch_blocks.SCRATCH_TYPES:
        types[cls.type] = cls
    yield scratch_blocks
    for cls in scratch_blocks.SCRATCH_TYPES:
        types.pop(cls.type, None)


@pytest.fixture
def rehastim2(tmp_path):
    """A Rehastim2 emulator on a real pseudo-terminal, with the default options; its JSON-lines
    log is tmp_path/rehastim2.jsonl (tests/stimulation, tests/scan)."""
    with Rehastim2Emulator(record=tmp_path / "rehastim2.jsonl") as emulator:
        yield emulator


@pytest.fixture
def make_rehastim2(tmp_path):
    """make_rehastim2(silent=False, **options): emulators with other options, closed at the end."""
    made = []

    def make(silent: bool = False, **options):
        emulator = Rehastim2Emulator(DeviceOptions(**options), record=tmp_path / f"rehastim2-{len(made)}.jsonl",
                                     silent=silent)
        made.append(emulator)
        return emulator
    yield make
    for emulator in made:
        emulator.close()
