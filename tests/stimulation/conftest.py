"""Fixtures: a Rehastim2 emulator on a real pseudo-terminal, recording its JSON-lines log."""
import pytest

from blocks.io.rehastim2.device import DeviceOptions
from blocks.io.rehastim2.emulator import Rehastim2Emulator


@pytest.fixture
def rehastim2(tmp_path):
    """A Rehastim2 emulator with the default options; its log is tmp_path/rehastim2.jsonl."""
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
