"""SIGTERM as an exception: how a service manager's stop reaches a run (like Ctrl-C's
KeyboardInterrupt), so that it ends the same clean way; and the emergency stop, which every
stimulator of a run watches from its own thread; and a helper process's lifetime tied to its
parent's (`die_with_parent`). A bottom-layer module: the command line catches Terminated without
loading the engine."""
from __future__ import annotations

import ctypes
import os
import signal
import socket
import threading


class Terminated(BaseException):
    """SIGTERM arrived (raised in the main thread, as KeyboardInterrupt is for SIGINT)."""


class EmergencyStop(threading.Event):
    """Set once, by whatever stops stimulation first (Space, `rehabflow estop`, a signal, a lost
    node, a device error); `reason` says which. Stimulators poll it from their own threads, so
    that a stop never waits for the control loop. Callbacks given to `on_trip` run once, in the
    thread that tripped it (a node publishes the stop to the rest of its session)."""

    def __init__(self):
        super().__init__()
        self.reason = ""
        self._lock = threading.Lock()
        self._callbacks: list = []

    def trip(self, reason: str) -> None:
        with self._lock:
            if self.is_set():
                return
            self.reason = reason
            self.set()
            callbacks = list(self._callbacks)
        for callback in callbacks:
            try:
                callback(reason)
            except Exception:     # telling others must never keep the stop from this process
                pass

    def on_trip(self, callback) -> None:
        with self._lock:
            self._callbacks.append(callback)


def terminate_on_sigterm():
    """From now on SIGTERM raises Terminated in the main thread, and SIGINT KeyboardInterrupt
    even in a process started with SIGINT ignored (nohup, a script's background job: a run that
    may drive a stimulator stops on either); returns the SIGTERM handler it replaced (None
    outside the main thread, where Python cannot set one)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)

    def handler(signum, frame):
        raise Terminated()
    return signal.signal(signal.SIGTERM, handler)


class SignalWatch:
    """Trips `event` (an EmergencyStop) the moment SIGINT or SIGTERM arrives, from a thread of its own: Python runs
    its own handlers (KeyboardInterrupt, Terminated) only between the main thread's bytecodes,
    which may be after a long kernel call; an actuator that must stop at once watches the event.
    It reads the wakeup fd that CPython's C-level handler writes each signal's number to."""

    def __init__(self, event: EmergencyStop):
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
            arrived = stopping & set(data)
            if arrived:
                self.event.trip(f"{signal.Signals(min(arrived)).name} arrived")

    def __exit__(self, *exc) -> None:
        if self._reader is None:
            return
        signal.set_wakeup_fd(self._previous if self._previous is not None else -1)
        self._writer.close()
        self._reader.close()


def die_with_parent(parent: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies, however it dies; leave at
    once if that already happened. A parent stops its helpers gracefully itself (the launcher
    its nodes on Ctrl-C or SIGTERM); this is for when it cannot (SIGKILL, a crash)."""
    PR_SET_PDEATHSIG = 1
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):       # not Linux: the launcher's own clean-up remains
        pass
    if os.getppid() != parent:
        os._exit(1)
