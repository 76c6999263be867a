"""Exporting a recording's signals as a .npz archive or as CSV files (one per signal).

The .npz holds, for every signal `block.port`, its samples under that name, its rate under
`block.port@rate` and its sample indices under `block.port@index`. A CSV file `block.port.csv`
has the columns index, t (seconds of sample clock) and one column per element of the signal.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .reader import Recording


def selected(rec: Recording, names=()) -> list[str]:
    """The signals to export: `names`, each checked (an unknown one is a UserError naming the
    closest), or every signal of the recording."""
    names = list(names) or list(rec)
    for name in names:
        rec[name]      # a clear error for an unknown signal
    return names


def default_output(recording, fmt: str) -> Path:
    """Beside the recording: NAME.npz, or the folder NAME-csv."""
    stem = Path(recording).with_suffix("")
    return stem.with_suffix(".npz") if fmt == "npz" else Path(f"{stem}-csv")


def write_npz(rec: Recording, out, names=()) -> list[str]:
    """Write the signals (default: all) into the .npz archive `out`; the names written."""
    names = selected(rec, names)
    arrays = {}
    for name in names:
        sig = rec[name]
        arrays[name] = sig.data
        arrays[f"{name}@rate"] = np.float64(sig.rate)
        arrays[f"{name}@index"] = sig.index
    np.savez(out, **arrays)
    return names


def write_csv(rec: Recording, folder, names=()) -> list[str]:
    """Write each signal (default: all) as `folder`/block.port.csv; the names written."""
    names = selected(rec, names)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        sig = rec[name]
        data = sig.data.reshape(len(sig.data), -1)
        cols = [name] if sig.width == 1 else [f"{name}[{j}]" for j in range(sig.width)]
        table = np.column_stack([sig.index, sig.t, data.astype(np.float64)])
        np.savetxt(folder / f"{name}.csv", table, delimiter=",", header=",".join(["index", "t"] + cols),
                   comments="", fmt=["%d", "%.9g"] + ["%.17g"] * sig.width)
    return names
