"""Recordings: sessions in MCAP files, and loading them back as numpy arrays.

    from pipeline.recording import load
    rec = load("recordings/emg_intent-sample.mcap")
    rec["chain.normalize.out"].data, rec["chain.normalize.out"].t

This package exports the reader, which needs numpy and mcap only. The rest, one job per module:
format (the layout every file carries), chunks (reading MCAP records, damage skipped), reader,
writer (the Recorder, which needs the runtime), repair, diff and export (.npz, CSV).
"""
from .reader import Recording, Signal, load, load_cached

__all__ = ["Recording", "Signal", "load", "load_cached"]
