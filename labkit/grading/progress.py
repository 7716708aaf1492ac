"""``grade-all``'s progress bar: one tick per finished test, across every submission.

A class of 40 is graded in minutes, one submission in tens of seconds: a bar that moved
once per finished submission sat still for most of a run (and, with ``--jobs 2``, jumped
two at a time). This one counts *tests*: its total is the tests of one submission times
the submissions graded, and it moves as each test's result reaches the runner (the
plugin already streams every result to it through a pipe, see
:mod:`labkit.grading.runner`; :class:`Progress` is the ``on_result`` it is given).

The rules:

- it draws on one line (``\\r``) and ends it with a newline when the last submission is
  done; it never draws when the stream is None or not a terminal (a log file, a pipe,
  pytest's captured output), so nothing it writes ends up in a gradebook or a CI log;
- a submission counts all of its tests when it finishes, whether or not each was
  reported (a submission that could not be opened, a grader that does not report per
  test, tests left out by visibility): the bar always ends at exactly its total;
- the line is cut to the terminal's width (a wrapped ``\\r`` line scrolls) and redrawn
  at most every ``interval`` seconds (a test a millisecond long would flood the
  terminal), and always for the last tick;
- it is thread-safe: results arrive from every grading thread at once.
"""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["Progress"]


def _is_terminal(stream: TextIO | None) -> bool:
    try:
        return stream is not None and stream.isatty()
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    return f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds}s"


class Progress:
    """Counts finished tests of ``submissions`` submissions of ``tests_each`` tests each,
    and draws ``[####....] 37/120 tests, 1/4 submissions, 0m42s left, alice`` on ``stream``
    when it is a terminal."""

    def __init__(
        self,
        submissions: int,
        tests_each: int,
        stream: TextIO | None,
        *,
        interval: float = 0.1,
        clock: Callable[[], float] = time.monotonic,
        width: int | None = None,
    ):
        self.submissions, self.tests_each = submissions, max(0, tests_each)
        self.total = submissions * self.tests_each
        self.done = self.finished = 0
        self.stream = stream if _is_terminal(stream) else None
        self._counted: dict[int, int] = {}
        self._lock = threading.Lock()
        self._interval, self._clock, self._width = interval, clock, width
        self._started = clock()
        self._drawn_at: float | None = None
        self._last = 0

    def test_done(self, entry: int, student: str) -> None:
        """One test of submission ``entry`` (its index) finished."""
        with self._lock:
            counted = self._counted.get(entry, 0)
            if counted >= self.tests_each:
                return
            self._counted[entry] = counted + 1
            self.done += 1
            self._draw(student, force=False)

    def submission_done(self, entry: int, student: str) -> None:
        """Submission ``entry`` finished (graded or not): the tests it did not report count."""
        with self._lock:
            self.done += self.tests_each - self._counted.get(entry, 0)
            self._counted[entry] = self.tests_each
            self.finished += 1
            self._draw(student, force=True)

    def line(self, student: str) -> str:
        """The bar as it reads now (without ``\\r``)."""
        bar_width = 30
        filled = round(bar_width * self.done / max(self.total, 1))
        elapsed = self._clock() - self._started
        text = (
            f"[{'#' * filled}{'.' * (bar_width - filled)}] {self.done}/{self.total} tests, "
            f"{self.finished}/{self.submissions} submissions"
        )
        if 0 < self.done < self.total:
            text += f", {_duration(elapsed * (self.total - self.done) / self.done)} left"
        return f"{text}, {student[:30]}"

    def _draw(self, student: str, force: bool) -> None:
        if self.stream is None:
            return
        now = self._clock()
        if not force and self._drawn_at is not None and now - self._drawn_at < self._interval:
            return
        self._drawn_at = now
        columns = self._width or shutil.get_terminal_size((100, 20)).columns
        text = self.line(student)[: max(10, columns - 1)]
        self.stream.write("\r" + text + " " * max(0, self._last - len(text)))
        self._last = len(text)
        if self.finished == self.submissions:
            self.stream.write("\n")
        self.stream.flush()
