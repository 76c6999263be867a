"""Helpers for testing blocks and graphs through the real engine (used by tests/ and notebooks).

`run_block` wires `from_workspace` sources into one block and returns its outputs;
`run_graph` runs any graph and returns every signal; `frame_invariance` runs a graph with
several frame lengths and reports the first signal that is not bit-identical.
"""
from __future__ import annotations

import numpy as np

from .validation import load_model
from .runtime import Session

FRAMES = (1, 2, 3, 7, 13, 64, 1000003)   # 1, primes, and longer than any test run


def run_graph(graph, samples: int, frame: int | None = None, taps=None, set_args=None) -> dict:
    model = load_model(graph, set_args=set_args, frame=frame)
    return Session(model, taps=taps).run(samples).signals


def block_graph(type_name: str, params: dict | None = None, inputs: dict | None = None,
                rate: float = 1000.0, frame: int = 16, block_rate: float | None = None,
                input_rates: dict | None = None) -> dict:
    """A graph of one block fed by from_workspace sources (one per input port)."""
    spec = {"type": type_name, **(params or {})}
    if block_rate is not None:
        spec["rate"] = block_rate
    blocks = {"dut": spec}
    wires = []
    for port, data in (inputs or {}).items():
        arr = np.asarray(data)
        dtype = {"f": "float64", "i": "int64", "u": "int64", "b": "bool"}[arr.dtype.kind]
        src = {"type": "from_workspace", "data": arr.reshape(len(arr), -1), "dtype": dtype}
        if input_rates and port in input_rates:
            src["rate"] = input_rates[port]
        blocks[f"src_{port}"] = src
        wires.append(f"src_{port} -> dut.{port}")
    return {"graph": f"test_{type_name}", "rate": rate, "frame": frame, "blocks": blocks, "wires": wires}


def run_block(type_name: str, params: dict | None = None, inputs: dict | None = None,
              samples: int | None = None, rate: float = 1000.0, frame: int = 16,
              block_rate: float | None = None, input_rates: dict | None = None) -> dict:
    """Outputs of one block, by port name, for the given input arrays (samples first)."""
    graph = block_graph(type_name, params, inputs, rate, frame, block_rate, input_rates)
    if samples is None:
        samples = max((len(v) for v in (inputs or {}).values()), default=100)
    signals = run_graph(graph, samples)
    return {name.split(".", 1)[1]: data for name, data in signals.items() if name.startswith("dut.")}


def frame_invariance(graph, samples: int, frames=FRAMES, set_args=None) -> tuple[bool, str]:
    """Run with each frame length; (True, "") if all signals are bit-identical."""
    reference = None
    for frame in frames:
        signals = run_graph(graph, samples, frame=frame, set_args=set_args)
        if reference is None:
            reference = signals
            continue
        for name, data in reference.items():
            other = signals[name]
            if data.shape != other.shape or data.tobytes() != other.tobytes():
                return False, f"{name} differs with frame {frame} (vs {frames[0]})"
    return True, ""
