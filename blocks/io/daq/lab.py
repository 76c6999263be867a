"""A simulated device's lab: a graph of plant blocks, run by the engine itself, step by step.

A lab graph is a subsystem-style file whose ports are the device's channels:

    graph: reach_arm_lab
    rate: 1000              # Hz: the device's sample clock (the lab runs at it)
    params: {...}           # set by the blocks' lab_params
    inputs: [ao0, ao1]      # what the device's analogue outputs drive (V)
    outputs: [ai0, ctr0]    # what its analogue inputs see (V), its encoders' positions (lines)

`LabModel` wraps it in a graph of three nodes: `device` (a placeholder source per input, never
run), `lab` (the lab graph) and `readout` (a placeholder sink per output, never run); validates
it (pipeline.validation) and builds a Session (pipeline.runtime), then steps the `lab` node
alone: it writes that node's input frames as the transport would (they come from another node)
and reads its output frames. A lab runs frame-size invariant like every graph, so how the
device cuts its steps never changes a sample. (This module is the one place in blocks/ that
uses the engine beyond the block contract: a simulated device is a small session of its own.)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from pipeline.block import ParamError
from pipeline.errors import UserError
from pipeline.runtime import Session
from pipeline.validation import load_model
from pipeline.yamlsource import load_file

#: the most lab samples one step runs (the lab session's frame)
LAB_FRAME = 256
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


class LabModel:
    """A lab graph, validated and compiled, stepped forward from sample 0 (see the module)."""

    def __init__(self, path: str, params: dict, device: str):
        self.ports = lab_ports(path)
        self.reached = 0                 # lab samples run so far
        model = load_model(self._wrapper(path, params, device))
        session = Session(model, taps=[], frame=LAB_FRAME)
        self.node = session.nodes["lab"]
        where = f"the lab graph {path} of simulated device '{device}'"
        if self.node.plan.uses_stop or self.node.plan.io_blocks:
            raise UserError(f"{where} has a stop_simulation or an I/O block; a lab only models the "
                            "world the device is wired to", hint="leave stopping and I/O to the graph "
                            "that uses the device")
        feeds = {p.signal[0]: p for p in self.node.remote_inputs}
        self.inputs = {name: feeds[f"feed_{name}"] for name in self.ports.inputs}
        outputs = {p.signal: p for p in self.node.outputs}
        self.outputs = {}
        for name in self.ports.outputs:
            signal = model.driver[(f"take_{name}", "in")]
            port = outputs.get(signal)
            if port is None or port.width != 1 or port.ratio != 1:
                raise UserError(f"{where}: output {name} must come from a block of the lab, one "
                                f"channel wide, at the lab's rate ({self.ports.rate:g} Hz)",
                                hint=f"'{'.'.join(signal)}' gives it")
            self.outputs[name] = port
        if self.node.plan.ahead:
            self.node.step(0, 0)         # as a session does: frames a delay sends ahead

    def _wrapper(self, path: str, params: dict, device: str) -> dict:
        blocks = {"lab": {"type": str(Path(path).resolve()), **params}}
        wires = []
        for name in self.ports.inputs:
            blocks[f"feed_{name}"] = {"type": "from_workspace", "data": np.zeros((1, 1))}
            wires.append(f"feed_{name} -> lab.{name}")
        for name in self.ports.outputs:
            blocks[f"take_{name}"] = {"type": "unit_delay"}
            wires.append(f"lab.{name} -> take_{name}")
        nodes = {"device": [f"feed_{n}" for n in self.ports.inputs], "lab": ["lab"],
                 "readout": [f"take_{n}" for n in self.ports.outputs]}
        return {"graph": f"lab_{device}", "rate": self.ports.rate, "frame": LAB_FRAME,
                "blocks": blocks, "wires": wires, "nodes": {k: v for k, v in nodes.items() if v}}

    def step(self, n: int, inputs: dict) -> dict:
        """Run the lab's next n ≤ LAB_FRAME samples with these inputs (name → n values); its
        outputs for them (name → n values)."""
        for name, port in self.inputs.items():
            self.node.input_frame(port)[:n, 0] = inputs[name]
        self.node.step(self.reached, n)
        self.reached += n
        return {name: self.node.output_frame(port)[:n, 0].copy() for name, port in self.outputs.items()}
