import pytest

from pipeline.block import registry
from tests.engine import scratch_blocks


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
