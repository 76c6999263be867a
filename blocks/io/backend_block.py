"""An I/O block that runs through a backend object it picks in open() (a real device or stream,
or its simulated stand-in): status() and close() are the backend's."""
from __future__ import annotations

from pipeline.block import IOBlock


class BackendBlock(IOBlock):
    """The common edge of lsl_in and lsl_out: `self.backend` is set in open(); until then, and
    if open() failed before choosing one, the block is closed and close() does nothing."""

    backend = None

    def status(self):
        return self.backend.status() if self.backend is not None else {"state": "closed"}

    def close(self):
        if self.backend is not None:
            self.backend.close()
