"""Feedback for students: one message per failed test, never a traceback.

The rules (first match wins):

- an ``AssertionError`` raised by the graded test → its message, written for
  students (pytest's "assert …" explanation is cut off);
- ``NotImplementedError`` → ``not implemented: <message>``;
- ``SystemExit`` → ``your code called sys.exit()``;
- :class:`TimeLimitExceeded` → ``time limit of N s exceeded — an infinite loop?``;
- a :class:`~labkit.submission.SubmissionError` → its message;
- any other exception → ``your code raised ValueError: … (warmup.py, line N)``
  with the last traceback frame inside the submission's file, or "the grader
  raised …" when no frame is in the submission.

No path of the grading machine reaches a student: every feedback text passes
through :func:`truncate`, which applies :func:`~labkit.grading.paths.scrub_paths`.
"""

from __future__ import annotations

import builtins
import signal
import traceback
from dataclasses import dataclass
from types import CodeType, TracebackType

from labkit.grading.paths import scrub_paths
from labkit.submission import GraderInterrupt, SubmissionError, submission_file

__all__ = [
    "MAX_FEEDBACK",
    "FixtureTimeLimitExceeded",
    "StudentException",
    "TimeLimitExceeded",
    "Where",
    "describe",
    "describe_exit",
    "innermost",
    "student_exception",
    "time_limit_message",
    "truncate",
    "with_line_numbers",
]

#: longest feedback kept for one test (characters): a guard against a flood only — the
#: grader's own messages stay under 1,000 characters and are never cut
MAX_FEEDBACK = 8000


class TimeLimitExceeded(GraderInterrupt):
    """Raised inside a graded test when its time limit is up.

    A ``BaseException`` so that ``except Exception`` in student code does not
    swallow it.
    """

    def __init__(self, limit: float):
        super().__init__(time_limit_message(limit))
        self.limit = limit
        #: where the submission was when the limit was reached (see :meth:`locate`)
        self.where: Where | None = None

    def locate(self, where: Where | None) -> TimeLimitExceeded:
        """Say in the message where the submission's code was (nothing when ``where`` is None):
        "… rrt was running, in steer (planning.py, line 12)"."""
        self.where = where
        if where is not None and where.called == "<module>":  # a loop at import
            self.args = (
                f"{time_limit_message(self.limit)} When it was reached, {where.display} was "
                f"being imported (line {where.line}).",
            )
        elif where is not None:
            inside = "" if where.function == where.called else f", in {where.function}"
            self.args = (
                f"{time_limit_message(self.limit)} When it was reached, {where.called} was "
                f"running{inside} ({where.display}, line {where.line}).",
            )
        return self


@dataclass(frozen=True)
class Where:
    """Where a submission's code was: the exercise function the grader had called
    (``called``, the outermost frame in the submission), and the innermost frame there
    (``function``, ``display`` file, ``line``)."""

    topic: str
    called: str
    function: str
    display: str
    line: int


def innermost(tb: TracebackType | None) -> Where | None:
    """The :class:`Where` of a traceback (in-process grading): its outermost and innermost
    frames inside a submission file, or None when no frame is there."""
    frames = [
        (frame, info)
        for frame in traceback.extract_tb(tb)
        if (info := submission_file(frame.filename)) is not None
    ]
    if not frames:
        return None
    (outer, (topic, _)), (inner, (_, display)) = frames[0], frames[-1]
    return Where(topic, outer.name, inner.name, display, inner.lineno or 0)


class FixtureTimeLimitExceeded(TimeLimitExceeded, Exception):
    """:class:`TimeLimitExceeded` during fixture setup or teardown.

    Also an ``Exception``: pytest's fixture bookkeeping only survives
    ``Exception`` subclasses (a bare ``BaseException`` there corrupts the
    state of the next test's fixtures).
    """


class StudentException(Exception):
    """An exception raised by the submission in its worker, re-raised in the grader.

    Only data crosses over: the type name, the message and where in the
    submission's file it was raised. For a built-in exception type the
    grader raises a subclass of that type (so ``pytest.raises(ValueError)``
    still works in a graded test); otherwise this class itself.
    """

    remote_type: str = "Exception"
    where: tuple[str, int] | None = None
    memory_limit: str = ""

    def feedback(self) -> str:
        """What a student reads for this exception."""
        text = self.args[0].strip() if self.args and isinstance(self.args[0], str) else ""
        suffix = f" ({self.where[0]}, line {self.where[1]})" if self.where else ""
        if self.remote_type == "NotImplementedError":
            return truncate(f"not implemented: {text or 'a function is still a stub'}")
        if self.remote_type == "SystemExit":
            return f"your code called sys.exit(){suffix}"
        if self.remote_type == "MemoryError":
            limit = f" (the limit is {self.memory_limit})" if self.memory_limit else ""
            return truncate(f"your code ran out of memory{limit}{suffix}")
        message = f"{self.remote_type}: {text}" if text else self.remote_type
        return truncate(f"your code raised {message}{suffix}")


#: the subclasses of StudentException made for built-in types, by name
_exception_types: dict[str, type] = {}


def student_exception(fields: dict, memory_limit: str) -> Exception:
    """The exception to raise in the grader for the worker's ``error`` answer ``fields``
    (type, message, whether the type is built-in, where, whether the grader refused the
    call): a :class:`StudentException`, of a subclass of the built-in type where it is one,
    or the ``SubmissionError`` of a refused function. ``memory_limit`` is the worker's, as
    a :exc:`MemoryError`'s feedback names it."""
    name = str(fields.get("type") or "Exception")[:100]
    message = str(fields.get("message") or "")
    if fields.get("refused") is True:
        return SubmissionError(message)  # a refused function (Session.refuse), as in process
    cls = StudentException
    base = getattr(builtins, name, None) if fields.get("builtin") is True else None
    if isinstance(base, type) and issubclass(base, Exception) and base is not Exception:
        cls = _exception_types.get(name)
        if cls is None:
            cls = _exception_types[name] = type(
                name, (StudentException, base), {"__module__": "student"}
            )
    try:
        error = cls(message)
    except Exception:  # a built-in type with a constructor of its own (UnicodeDecodeError)
        error = StudentException(message)
    error.remote_type = name
    where = fields.get("where")
    if (
        isinstance(where, list)
        and len(where) == 2
        and isinstance(where[0], str)
        and type(where[1]) is int
    ):
        error.where = (where[0][:200], where[1])
    error.memory_limit = memory_limit
    return error


def describe_exit(code: int) -> str:
    """``exit code 1`` or ``killed by signal SIGSEGV`` for a process's return code."""
    if code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def time_limit_message(limit: float) -> str:
    return f"time limit of {limit:g} s exceeded — an infinite loop?"


def truncate(text: str, limit: int = MAX_FEEDBACK) -> str:
    """``text`` without the grading machine's paths (:func:`scrub_paths`), cut to ``limit``
    characters, saying so. Every feedback text a student reads passes through here."""
    text = scrub_paths(text)
    return text if len(text) <= limit else text[: limit - 15].rstrip() + " … (truncated)"


def _line_at(code: CodeType, offset: int) -> int:
    """The source line of the last instruction at or before ``offset`` that has one."""
    line = code.co_firstlineno
    for start, _end, number in code.co_lines():
        if start > offset:
            break
        if number is not None:
            line = number
    return line


def with_line_numbers(error: BaseException) -> BaseException:
    """``error`` (and the exceptions chained to it) with a line number in every traceback entry.

    On CPython 3.11 an exception raised by a signal handler — the time limit's
    ``SIGALRM`` — at an instruction that has no source line (a loop's backward
    jump) leaves ``tb_lineno = None`` in that entry. pytest's report formatting
    then fails with an internal error that ends the whole run, and feedback would
    say "line None". Measured: 8 of 300 time-limit hits inside the Franka's
    collision loop. Such entries get the line of the nearest instruction before.
    """
    seen: set[int] = set()
    pending = [error]
    while pending:
        current = pending.pop()
        if current is None or id(current) in seen:
            continue
        seen.add(id(current))
        pending += [current.__cause__, current.__context__]
        entries, tb = [], current.__traceback__
        while tb is not None:
            entries.append(tb)
            tb = tb.tb_next
        if all(entry.tb_lineno is not None for entry in entries):
            continue
        rebuilt = None
        for entry in reversed(entries):
            line = entry.tb_lineno
            if line is None:
                line = _line_at(entry.tb_frame.f_code, entry.tb_lasti)
            rebuilt = TracebackType(rebuilt, entry.tb_frame, entry.tb_lasti, line)
        current.with_traceback(rebuilt)
    return error


def _location(tb: TracebackType | None) -> tuple[tuple[str, int] | None, bool]:
    """(display name, line) of the last frame of ``tb`` inside a submission file, if any,
    and whether the exception was raised there (the innermost frame is in the submission)."""
    found, innermost = None, False
    for frame in traceback.extract_tb(tb):
        info = submission_file(frame.filename)
        innermost = info is not None
        if innermost:
            found = (info[1], frame.lineno)
    return found, innermost


def _assertion_text(error: AssertionError) -> str:
    text = str(error)
    # pytest's rewriting appends "\nassert <explanation>" to the message.
    cut = text.find("\nassert ")
    if cut >= 0:
        text = text[:cut]
    elif text.startswith("assert "):
        return "a check failed: " + text.splitlines()[0]
    return text.strip() or "a check failed"


def _message(error: BaseException) -> str:
    text = str(error).strip()
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def describe(error: BaseException) -> str:
    """The student-facing message for ``error`` (see the module docstring)."""
    if isinstance(error, StudentException):
        return error.feedback()
    where, raised_there = _location(error.__traceback__)
    if isinstance(error, TimeLimitExceeded | SubmissionError):
        return truncate(str(error))
    if isinstance(error, NotImplementedError):
        return truncate(f"not implemented: {str(error).strip() or 'a function is still a stub'}")
    if isinstance(error, SystemExit):
        suffix = f" ({where[0]}, line {where[1]})" if where else ""
        return f"your code called sys.exit(){suffix}"
    if isinstance(error, AssertionError) and not raised_there:
        return truncate(_assertion_text(error))
    if where is not None:
        return truncate(f"your code raised {_message(error)} ({where[0]}, line {where[1]})")
    return truncate(f"the grader raised {_message(error)} while checking your code")
