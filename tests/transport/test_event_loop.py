"""A member's event loop waiting on its inbox (pipeline.transport.event_loop): it wakes for a
message from another thread, ends the wait at its deadline, and never trusts CPython's timed
SimpleQueue.get, which can wait for good once its deadline has passed."""
import queue
import threading
import time

from pipeline.transport.event_loop import BELL, EventLoop


class PreemptedPastItsDeadline(queue.SimpleQueue):
    """An inbox whose timed get() does what CPython's does when the thread loses the CPU for
    longer than the timeout between taking the queue's lock and recomputing the time left
    (Modules/_queuemodule.c, `_queue_SimpleQueue_get_impl`): it waits on with a negative time,
    which means until the next put. A race of a few instructions, so emulated here."""

    def get(self, block=True, timeout=None):
        if block and timeout is not None:
            return super().get()
        return super().get(block, timeout)


def waiting(loop: EventLoop, ready, seconds: float):
    """Run loop.wait_until(ready, now + seconds) on a thread of its own; (thread, outcome list)."""
    outcome = []
    thread = threading.Thread(target=lambda: outcome.append(loop.wait_until(ready, time.monotonic() + seconds)),
                              daemon=True)
    thread.start()
    return thread, outcome


def test_a_wait_on_the_inbox_ends_at_its_deadline_even_if_a_timed_get_would_never_return():
    handled = []
    loop = EventLoop(handled.append, None, "test")
    loop.inbox = PreemptedPastItsDeadline()
    thread, outcome = waiting(loop, lambda: False, 0.05)
    thread.join(10.0)
    try:
        assert not thread.is_alive(), "the wait outlived its deadline by 10 s"
        assert outcome == [False] and handled == []          # the deadline, and nothing to handle
    finally:
        loop.inbox.put(("release",))        # a stuck wait (the defect) ends with the test
        loop.close()


def test_a_message_from_another_thread_wakes_the_wait_and_is_handled():
    handled = []
    loop = EventLoop(handled.append, None, "test")
    thread, outcome = waiting(loop, lambda: bool(handled), 30.0)
    time.sleep(0.05)                        # the member is asleep in the inbox by now
    loop.post(("hello",))
    thread.join(10.0)
    try:
        assert outcome == [True] and handled == [("hello",)]
    finally:
        loop.close()


def test_a_bell_left_in_the_inbox_is_never_handled():
    """The alarm's bell can land after a message has ended the sleep: the next drain drops it."""
    handled = []
    loop = EventLoop(handled.append, None, "test")
    for message in (BELL, ("a",), BELL, ("b",)):
        loop.inbox.put(message)
    loop.drain()
    assert handled == [("a",), ("b",)]
    loop.close()
