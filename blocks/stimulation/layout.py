"""The layout of a surface electrode array: pad labels and where each pad is (paper section 3.1).

A pad is named by its row and column, row first: rows A, B, C, D and columns 1 … 4 give the
labels A1 … D4 (the paper's FPL array; its EDC array has rows E … H). Pad p sits at grid
position (row index, column index), in units of the pad pitch; pads are numbered row by row,
which is the order of every per-pad signal (A1, A2, …, A4, B1, …).

Shared by `electrode_array` (which routes a channel to a set of pads) and `hand_model` (whose
muscles lie under the pads), so both read a layout and a pad set the same way and refuse the
same mistakes: labels that collide, pads that are not on the array.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.block import Param, ParamError


def rows_param(name: str, default: str, doc: str) -> Param:
    """A parameter naming an array's rows: a string of one-letter rows ("ABCD") or a list."""
    return Param(name, "data", default=default, doc=doc + ": a string of one-letter row names "
                 "(ABCD) or a list of names")


def columns_param(name: str, doc: str) -> Param:
    return Param(name, "int", default=4, range="[1, 64]", doc=doc + ": numbered from 1")


@dataclass(frozen=True)
class Layout:
    """An array's pads: their labels (row by row) and grid positions (row, column)."""

    rows: tuple
    columns: int

    @property
    def labels(self) -> tuple:
        return tuple(f"{row}{column + 1}" for row in self.rows for column in range(self.columns))

    @property
    def positions(self) -> np.ndarray:
        """pads × 2: (row index, column index) of each pad, in pad pitches."""
        return np.array([(r, c) for r in range(len(self.rows)) for c in range(self.columns)], dtype=np.float64)

    @property
    def size(self) -> int:
        return len(self.rows) * self.columns

    def describe(self) -> str:
        labels = self.labels
        return f"{len(self.rows)} × {self.columns} pads, {labels[0]} … {labels[-1]}"


def read_layout(rows, columns: int, rows_name: str = "rows") -> Layout:
    """The Layout of these rows and columns, or a ParamError: a row that is not a name, or two
    pads with the same label (rows A and A1 with 11 columns both make 'A11')."""
    names = list(rows) if isinstance(rows, str) else rows
    if not isinstance(names, (list, tuple)) or not names:
        raise ParamError(rows_name, f"expected the names of the rows, got {rows!r}",
                         "a string of one-letter row names (ABCD) or a list of names")
    for name in names:
        if not isinstance(name, str) or not name.strip() or name != name.strip():
            raise ParamError(rows_name, f"row name {name!r} is not a name",
                             "letters or words without spaces, e.g. A, B, C or EDC1")
    layout = Layout(tuple(names), int(columns))
    seen = {}
    for index, label in enumerate(layout.labels):
        row = index // layout.columns
        where = f"row {row + 1} ({layout.rows[row]}) column {index % layout.columns + 1}"
        if label in seen:
            raise ParamError(rows_name, f"the pad labels collide: '{label}' is {seen[label]} and {where}",
                             "rows whose labels are all different (each row name once, and no row name "
                             "that is another row's name followed by digits)")
        seen[label] = where
    return layout


def read_pad_set(layout: Layout, value, param: str) -> tuple:
    """The pad indices of a set given by labels ([A1, B2]), or a ParamError naming the pad that
    is not on the array (with the array's labels) or appears twice."""
    if not isinstance(value, (list, tuple)) or not value:
        raise ParamError(param, f"expected a list of pad labels, got {value!r}",
                         f"labels of this array ({layout.describe()}), e.g. [{', '.join(layout.labels[:2])}]")
    labels = layout.labels
    indices = []
    for label in value:
        if label not in labels:
            raise ParamError(param, f"pad {label!r} is not on the array ({layout.describe()})",
                             "one of " + ", ".join(labels))
        if labels.index(label) in indices:
            raise ParamError(param, f"pad {label} is in the set twice", "each pad once")
        indices.append(labels.index(label))
    return tuple(indices)
