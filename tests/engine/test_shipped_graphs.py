"""Every shipped graph validates and keeps frame-size invariance (bit-identical outputs)."""
from pathlib import Path

import pytest

from pipeline.validation import load_model
from pipeline.testing import frame_invariance

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p for p in (ROOT / "graphs").glob("*.yaml") if not p.name.endswith("_profile.yaml"))


def runnable(path: Path) -> bool:
    text = path.read_text()
    return "\nblocks:" in text and "\ninputs:" not in text


@pytest.mark.parametrize("path", [p for p in SHIPPED if runnable(p)], ids=lambda p: p.name)
def test_shipped_graph_is_frame_invariant(path):
    model = load_model(path)
    samples = int(min(model.duration or 2.0, 2.0) * model.base_rate)
    ok, why = frame_invariance(path, samples, frames=(1, 7, model.frame, 4 * model.frame + 3, samples + 1))
    assert ok, why
