"""A graph stepped by a device: a simulated DAQ card's lab (blocks/io/daq/), run by the engine.

A lab graph is a subsystem-style file whose ports are the device's channels (its `inputs:` the
card's outputs, its `outputs:` what the card measures). `LabModel` wraps it in a graph of three
nodes: `device` (a placeholder source per input, never run), `lab` (the lab graph) and `readout`
(a placeholder sink per output, never run); validates it and builds a Session, then steps the
`lab` node alone: it writes that node's input frames as the transport would (they come from
another node) and reads its output frames. A lab runs frame-size invariant like every graph, so
how the device cuts its steps never changes a sample. A run hands this class to its I/O blocks
as `ctx.run.lab_model` (pipeline.block.RunContext).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import UserError
from ..validation import load_model
from . import session     # (the module: the session module hands this class to the runs it makes)

#: the most lab samples one step runs (the lab session's frame)
LAB_FRAME = 256


class LabModel:
    """A lab graph, validated and compiled, stepped forward from sample 0 (see the module)."""

    def __init__(self, path: str, params: dict, device: str, ports):
        """ports: what the lab graph declares (rate, inputs, outputs: blocks.io.daq.lab.LabPorts)."""
        self.ports = ports
        self.reached = 0                 # lab samples run so far
        self.frame = LAB_FRAME           # the most samples one step may run
        model = load_model(self._wrapper(path, params, device))
        lab_session = session.Session(model, taps=[], frame=LAB_FRAME)
        self.node = lab_session.nodes["lab"]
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
