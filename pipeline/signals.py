"""SIGTERM as an exception: how a service manager's stop reaches a run (like Ctrl-C's
KeyboardInterrupt), so that it ends the same clean way. A bottom-layer module: the command line
catches it without loading the engine."""
from __future__ import annotations

import signal
import socket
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


class SignalWatch:
    """Sets `event` the moment SIGINT or SIGTERM arrives, from a thread of its own: Python runs
    its own handlers (KeyboardInterrupt, Terminated) only between the main thread's bytecodes,
    which may be after a long kernel call; an actuator that must stop at once watches the event.
    It reads the wakeup fd that CPython's C-level handler writes each signal's number to."""

    def __init__(self, event: threading.Event):
        self.event = event
        self._reader = self._previous = None

    def __enter__(self) -> "SignalWatch":
        if threading.current_thread() is not threading.main_thread():
            return self                 # only the main thread may set the wakeup fd
        self._reader, writer = socket.socketpair()
        writer.setblocking(False)
        self._writer = writer
        self._previous = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        threading.Thread(target=self._watch, name="rehabflow-signal-watch", daemon=True).start()
        return self

    def _watch(self) -> None:
        stopping = {signal.SIGINT, signal.SIGTERM}
        while True:
            try:
                data = self._reader.recv(64)
            except OSError:
                return
            if not data:
                return
            if stopping & set(data):
                self.event.set()

    def __exit__(self, *exc) -> None:
        if self._reader is None:
            return
        signal.set_wakeup_fd(self._previous if self._previous is not None else -1)
        self._writer.close()
        self._reader.close()
