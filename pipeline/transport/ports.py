"""A member's ends of the signals it exchanges: the inputs it receives (a node's remote
inputs, the collector's collected signals) and a node's outputs."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class InputPort:
    """A signal this member receives from another node, and what it has received of it."""

    port: object              # compiler.Port
    index: int
    name: str                 # "block.port"
    producer: str             # node name
    rate: float
    dtype: np.dtype
    attachment: bytes         # what its producer's frames carry
    frames: dict = field(default_factory=dict)   # seq -> checks.Arrived, until its window is computed
    last_seq: int = -1        # highest sequence number received
    last_frame: object = None                    # the last frame received with samples (hold policy: its last row)
    check: object = None                         # checks.EntryCheck of its frames
    gap: bool = False         # a gap seen since the last window computed
    target: np.ndarray | None = None             # the kernel's input frame (a view)
    channel: object = None                       # event_loop.Channel

    def __post_init__(self):
        # the kernel's input frame as bytes, and a sample's size: received samples are copied in as
        # bytes, and a frame's size is checked against its rows
        self.target_bytes = memoryview(self.target).cast("B") if self.target is not None else None
        self.row_bytes = self.port.width * self.dtype.itemsize

    @property
    def ratio(self) -> int:
        return self.port.ratio


@dataclass
class OutputPort:
    """A signal a node produces, and the publisher that sends its frames."""

    port: object
    name: str
    publisher: object
    rate: float
    ahead: bool               # a delay's output sent a window ahead
    matched: list             # [bool]: someone subscribes, kept current by a matching listener
    consumed: bool            # another node reads it
    published: int = 0        # frames sent on its own topic
    #: collected by an observer: its entry's start in the node's tap bundle (bundle.entry_prefix)
    bundle_prefix: bytes | None = None
    bundled: int = 0          # frames sent in tap bundles
    held: list = field(default_factory=list)     # its frames for the next tap bundle
    #: a delay's output sent ahead and bundled: window -> the bytes sent ahead, until that
    #: window's bundle goes out (the same bytes, not computed twice)
    sent_ahead: dict = field(default_factory=dict)
