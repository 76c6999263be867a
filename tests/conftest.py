import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GRAPHS = ROOT / "graphs"
# tests import the project as installed (pip install -e .); tests/ itself is never on sys.path
# (only the project root, for tests.<folder>.<module> helpers), so tests/blocks cannot shadow blocks
os.environ.setdefault("REHABFLOW_CACHE_DIR", str(Path.home() / ".cache" / "rehabflow-tests"))
