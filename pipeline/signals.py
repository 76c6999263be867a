"""SIGTERM as an exception: how a service manager's stop reaches a run (like Ctrl-C's
KeyboardInterrupt), so that it ends the same clean way. A bottom-layer module: the command line
catches it without loading the engine."""
from __future__ import annotations

import signal
import threading


class Terminated(BaseException):
    """SIGTERM arrived (raised in the main thread, as KeyboardInterrupt is for SIGINT)."""


def terminate_on_sigterm():
    """From now on SIGTERM raises Terminated in the main thread; returns the handler it replaced
    (None outside the main thread, where Python cannot set one)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise Terminated()
    return signal.signal(signal.SIGTERM, handler)
