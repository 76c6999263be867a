"""A parameter change at a sample: the one description of "this value, from this sample on".

`--change T:BLOCK.PARAM=VALUE`, the changes a recording holds and replay applies again, and
(later) a value tuned while a session runs are all `ParamChange`s. It sits at the bottom of the
engine's layers: a recording reader needs it without the runtime.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ParamChange:
    """A parameter value that takes effect at a base-rate sample index."""

    sample: int
    block: str
    param: str
    value: object

    def describe(self) -> str:
        return f"{self.block}.{self.param} = {self.value!r} at sample {self.sample}"
