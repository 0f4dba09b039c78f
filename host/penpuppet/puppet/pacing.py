"""What keeps the output loop on time: real-time scheduling where the system permits it, and a
signal between threads that costs as little as a lock."""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Iterator

REALTIME_PRIORITY = 10  # SCHED_FIFO, where permitted: above every ordinary process, low among
#                         the kernel's own real-time threads


def realtime() -> bool:
    """Give the calling thread real-time priority, where the system permits (root, or
    CAP_SYS_NICE, or an rtprio limit): its ticks then wake on time on a busy machine."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
    except (AttributeError, OSError):  # not Linux, or not permitted: ordinary scheduling
        return False
    return True


@contextlib.contextmanager
def realtime_priority() -> Iterator[bool]:
    """The calling thread at real-time priority for the block, where permitted (yields whether
    it is), then as it was. For the thread that feeds an output (``live``, ``play``): the output
    loop needs the interpreter's lock to tick, and a feeder preempted while holding it would
    make the loop late by the lock's switch interval (5 ms) on a busy machine."""
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    except (AttributeError, OSError):
        yield False
        return
    raised = policy != os.SCHED_FIFO and realtime()
    try:
        yield raised or policy == os.SCHED_FIFO
    finally:
        if raised:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, policy, param)


class Signal:
    """``threading.Event``'s set, clear, is_set and wait over one raw lock (held: nothing
    signalled): a set is a flag and a lock's release, a wait a lock's acquire, both C; an Event
    runs a Condition's Python on each side of the pose it hands over, and every microsecond of
    it is the puppet's latency."""

    def __init__(self) -> None:
        self._flag = False
        self._lock = threading.Lock()
        self._lock.acquire()

    def set(self) -> None:
        self._flag = True
        with contextlib.suppress(RuntimeError):  # released already: a signal is pending
            self._lock.release()

    def is_set(self) -> bool:
        return self._flag

    def clear(self) -> None:
        self._flag = False
        self._lock.acquire(blocking=False)  # a pending signal taken back

    def wait(self, timeout: float | None = None) -> bool:
        if not self._flag:
            self._lock.acquire(timeout=-1 if timeout is None else max(0.0, timeout))
        return self._flag
