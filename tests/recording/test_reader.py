"""Reading recordings: a Recording is a mapping of signal names, and reading needs numpy and mcap only."""
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path

import pytest

from pipeline.errors import UserError
from pipeline.recording import Signal, load

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "recordings" / "emg_intent-sample.mcap"
CHANNELS = 18          # `rehabflow inspect` of the sample lists 18 channels


@pytest.fixture(scope="module")
def rec():
    return load(SAMPLE)


def test_a_recording_is_a_mapping(rec):
    assert isinstance(rec, Mapping)


def test_iterating_a_recording_gives_its_signal_names(rec):
    names = [name for name in rec]
    assert names == list(rec.signals) and len(names) == CHANNELS
    assert "chain.normalize.out" in names and "stimulator.out" in names


def test_keys_values_and_items_are_the_signals(rec):
    assert list(rec.keys()) == list(rec.signals)
    assert all(isinstance(sig, Signal) for sig in rec.values())
    assert [sig.name for sig in rec.values()] == list(rec.signals)
    assert all(sig is rec.signals[name] for name, sig in rec.items())
    assert list(dict(rec)) == list(rec.signals)


def test_in_and_len(rec):
    assert len(rec) == CHANNELS
    assert "chain.normalize.out" in rec
    assert "chain.normalise.out" not in rec and 0 not in rec


def test_a_signal_by_name_and_get(rec):
    sig = rec["chain.normalize.out"]
    assert sig is rec.signals["chain.normalize.out"]
    assert sig.block == "chain.normalize" and sig.port == "out" and sig.rate == 2000.0
    assert rec.get("chain.normalize.out") is sig
    assert rec.get("nope.out") is None and rec.get("nope.out", 7) == 7


def test_an_unknown_name_is_a_user_error_with_the_closest_name(rec):
    with pytest.raises(UserError) as err:
        rec["chain.normalise.out"]
    text = err.value.render()
    assert f"{SAMPLE} has no signal 'chain.normalise.out'" in text
    assert "did you mean 'chain.normalize.out'?" in text


def test_reading_a_recording_needs_neither_numba_nor_the_runtime():
    code = ("import sys\n"
            "import pipeline.recording\n"
            "rec = pipeline.recording.load(sys.argv[1])\n"
            "assert rec['chain.normalize.out'].data.size and rec.resolved\n"
            "print(' '.join(m for m in ('numba', 'llvmlite', 'pipeline.runtime', 'pipeline.compiler',\n"
            "                            'pipeline.validation') if m in sys.modules) or 'none')\n")
    proc = subprocess.run([sys.executable, "-c", code, str(SAMPLE)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["none"]
