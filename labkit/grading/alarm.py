"""A graded test's time limit, enforced inside the test by a signal.

The alarm is ``SIGALRM`` from ``setitimer(ITIMER_REAL, remaining, 0.25)``: its handler
raises :class:`~labkit.grading.feedback.TimeLimitExceeded` in the main thread, wherever the
test's code is, and then again every 0.25 s in case student code swallows it. The plugin arms
it for each phase of a graded test (setup, call, teardown) with what remains of the test's one
deadline, and disarms it after the phase. In setup and teardown it raises
:class:`~labkit.grading.feedback.FixtureTimeLimitExceeded`, and a teardown gets at least 1 s
to clean up, even after the limit. While the grader reads where the student worker's code was
(``waiting``), the repeated alarm does nothing: the limit has been raised already.

A signal and not a watchdog thread: its handler runs in the main thread, which runs the test,
and raises there between two bytecodes, so an endless Python loop fails its own test alone
and the run goes on. It needs ``setitimer`` (Linux, macOS) and the main thread; elsewhere only
:mod:`labkit.grading.runner`'s watchdog applies. It holds ``SIGALRM`` for the whole run
(giving it back to the handler before at :meth:`Alarm.close`), so it cannot be combined with
pytest-timeout's ``signal`` method, which uses the same signal.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable

from labkit.grading.feedback import FixtureTimeLimitExceeded, TimeLimitExceeded

__all__ = ["Alarm"]

#: how often the alarm repeats once the limit is up (in case student code swallows it)
_REPEAT = 0.25


class Alarm:
    """The time-limit alarm of one pytest run (see the module docstring); ``waiting``: whether
    the grader is reading where the worker was (the repeated alarm then does nothing)."""

    def __init__(self, waiting: Callable[[], bool]):
        self.waiting = waiting
        self.armed = False
        self.limit = 0.0
        self.error: type[TimeLimitExceeded] = TimeLimitExceeded
        self.previous = None
        #: whether this process can have the alarm at all (``setitimer``, the main thread)
        self.available = (
            hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
        )
        if self.available:
            self.previous = signal.signal(signal.SIGALRM, self._on_alarm)

    def _on_alarm(self, signum, frame) -> None:
        if self.waiting():
            return  # the session is reading where the worker was: the limit is already raised
        if self.armed:
            raise self.error(self.limit)

    def arm(self, deadline: float, limit: float, phase: str) -> None:
        """Raise at ``deadline`` (:func:`time.monotonic`) in ``phase`` (``"setup"``, ``"call"``
        or ``"teardown"``) of a test whose limit is ``limit`` s; at once where it has passed."""
        # fixtures get to clean up even after the limit
        remaining = max(deadline - time.monotonic(), 1.0 if phase == "teardown" else 0.0)
        self.limit = limit
        self.error = TimeLimitExceeded if phase == "call" else FixtureTimeLimitExceeded
        if remaining <= 0:
            raise self.error(self.limit)
        self.armed = True
        signal.setitimer(signal.ITIMER_REAL, remaining, _REPEAT)

    def disarm(self) -> None:
        self.armed = False
        if self.available:
            signal.setitimer(signal.ITIMER_REAL, 0)

    def close(self) -> None:
        """Give ``SIGALRM`` back to the handler it had before."""
        if self.available and self.previous is not None:
            signal.signal(signal.SIGALRM, self.previous)
