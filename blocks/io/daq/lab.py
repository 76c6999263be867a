"""A simulated device's lab: a graph of plant blocks, run by the engine itself, step by step.

A lab graph is a subsystem-style file whose ports are the device's channels:

    graph: reach_arm_lab
    rate: 1000              # Hz: the device's sample clock (the lab runs at it)
    params: {...}           # set by the blocks' lab_params
    inputs: [ao0, ao1]      # what the device's analogue outputs drive (V)
    outputs: [ai0, ctr0]    # what its analogue inputs see (V), its encoders' positions (lines)

This module reads what a lab graph declares (`lab_ports`); running it is the engine's:
pipeline.runtime.lab.LabModel, which a run hands its I/O blocks as `ctx.run.lab_model` (blocks
never import the runtime: the layers run one way).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from pipeline.block import ParamError
from pipeline.errors import UserError
from pipeline.graph import load_file

#: lab port names by the kind of channel they stand for (the NI-DAQmx physical names)
PREFIX = {"ai": "ai", "ci": "ctr", "ao": "ao"}


@dataclass(frozen=True)
class LabPorts:
    """What a lab graph file declares: its rate and its channels."""

    rate: float
    inputs: tuple[str, ...]          # analogue outputs of the device (ao…)
    outputs: tuple[str, ...]         # analogue inputs (ai…) and counters (ctr…)

    def channels(self, kind: str) -> list[str]:
        names = self.inputs if kind == "ao" else self.outputs
        return [n for n in names if _kind_of(n) == kind]


def _kind_of(port: str) -> str | None:
    for kind in ("ci", "ai", "ao"):       # ctr before the others: no overlap, but explicit
        prefix = PREFIX[kind]
        if port.startswith(prefix) and port[len(prefix):].isdigit():
            return kind
    return None


@lru_cache(maxsize=32)
def lab_ports(path: str) -> LabPorts:
    """The rate and ports of a lab graph file, or a ParamError('lab', …) saying what is wrong."""
    file = Path(path)
    if not file.is_file():
        raise ParamError("lab", f"lab graph not found: {path}", "a lab graph file (e.g. graphs/lab/*.yaml)")
    try:
        data = load_file(file).data
    except UserError as exc:
        raise ParamError("lab", f"{path}: {exc.diagnostics[0].message}", "a readable graph file") from None
    if not isinstance(data, dict):
        raise ParamError("lab", f"{path} is not a graph file", "a graph file with rate, inputs, outputs")
    rate = data.get("rate")
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 0 < rate < math.inf:
        raise ParamError("lab", f"{path}: a lab graph needs rate: (its sample clock, Hz), got {rate!r}",
                         "rate: a positive number [Hz]")
    inputs, outputs = tuple(data.get("inputs") or ()), tuple(data.get("outputs") or ())
    wrong_in = [p for p in inputs if _kind_of(p) != "ao"]
    wrong_out = [p for p in outputs if _kind_of(p) not in ("ai", "ci")]
    if wrong_in or wrong_out:
        listing = ", ".join(map(str, wrong_in + wrong_out))
        raise ParamError("lab", f"{path}: the ports of a lab graph are the device's channels; "
                         f"{listing} is none", "inputs: ao0, ao1 …; outputs: ai0 … and ctr0 …")
    return LabPorts(float(rate), inputs, outputs)
