import os
from pathlib import Path

import pytest

from pipeline.block import registry
from tests.engine import scratch_blocks

ROOT = Path(__file__).resolve().parent.parent
GRAPHS = ROOT / "graphs"
# tests import the project as installed (pip install -e .); tests/ itself is never on sys.path
# (only the project root, for tests.<folder>.<module> helpers), so tests/blocks cannot shadow blocks
os.environ.setdefault("REHABFLOW_CACHE_DIR", str(Path.home() / ".cache" / "rehabflow-tests"))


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
