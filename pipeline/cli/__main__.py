"""`python -m pipeline.cli …` (how the launcher starts node processes)."""
from .app import entry_point

entry_point()
