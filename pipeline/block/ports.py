"""Block ports: inputs and outputs with their width, dtype and rate rule, and the names they
bind to in a block's compiled functions."""
from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import one_of

DTYPES = ("float64", "int64", "bool")


@dataclass(frozen=True)
class In:
    """An input port.

    width: None = any (inherited from the driving signal), an int = fixed, or the name of a
    parameter whose length it must have. dtype: a signal dtype or "any". rate: "block" = the
    signal must run at the block's rate; "any" = the block samples (or holds) it at its own ticks.
    group: numbered ports passed together to the numba functions as one tuple argument.
    """

    name: str
    width: int | str | None = None
    dtype: str = "float64"
    rate: str = "block"
    group: str | None = None
    doc: str = ""
    unit: str = ""


@dataclass(frozen=True)
class Out:
    """An output port. width: None = broadcast of the inputs' widths, an int, or a parameter's
    length. dtype: a signal dtype, or "same" = the dtype of the (first) input. group: numbered
    outputs passed together to the numba functions as one tuple argument."""

    name: str
    width: int | str | None = None
    dtype: str = "float64"
    group: str | None = None
    doc: str = ""
    unit: str = ""


def port_arg(port_name: str, is_input: bool) -> str:
    """The argument name a port is bound to in the numba functions."""
    if port_name in ("in", "out"):
        return "u" if is_input else "y"
    m = re.fullmatch(r"(in|out)(\d+)", port_name)
    if m and (m.group(1) == "in") == is_input:
        return ("u" if is_input else "y") + m.group(2)
    return port_name


def numbered_inputs(n: int, group: str = "u", **kwargs) -> list[In]:
    """Simulink-style numbered inputs in1..inN, passed to the numba functions as one tuple."""
    return [In(f"in{i + 1}", group=group, **kwargs) for i in range(n)]


def numbered_outputs(n: int, group: str = "y", **kwargs) -> list[Out]:
    """Numbered outputs out1..outN, passed to the numba functions as one tuple."""
    return [Out(f"out{i + 1}", group=group, **kwargs) for i in range(n)]


def allowed_dtypes() -> str:
    return one_of(DTYPES)
