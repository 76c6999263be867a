"""Where rehabflow keeps what it writes for itself: the kernel cache, session files."""
from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """`$REHABFLOW_CACHE_DIR`, else `$XDG_CACHE_HOME/rehabflow` (default `~/.cache/rehabflow`)."""
    root = os.environ.get("REHABFLOW_CACHE_DIR")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rehabflow"
