"""pytest plugin for graded tests: points, visibility, time limits, student feedback.

Markers (on a graded test, i.e. one with ``points`` or one in a ``graded/`` folder):

- ``@pytest.mark.points(n)`` — what the test is worth (required in ``graded/``);
- ``@pytest.mark.visibility(v)`` — Gradescope visibility: ``visible`` (default),
  ``hidden``, ``after_due_date``, ``after_published``;
- ``@pytest.mark.time_limit(seconds)`` — wall-clock limit of setup + call +
  teardown (default :data:`DEFAULT_TIME_LIMIT`), enforced inside the test with
  ``setitimer`` so that an endless Python loop fails that test alone. Scaled by
  ``--labkit-time-scale`` (or ``LABKIT_TIME_SCALE``).

Before each graded test the global random generators (numpy's legacy one and
``random``) are seeded from the test's name, here and in the student worker, so
that a submission that draws from them still gets the same score every run.

Feedback is written for students (see :mod:`labkit.grading.feedback`). With
``--labkit-results PATH`` (or ``fd:N``, an inherited pipe) every graded test is
streamed as JSON lines (see :mod:`labkit.grading.stream`); a table of points
and feedback is printed at the end of the run (:mod:`labkit.grading.grades_table`).

With ``--labkit-isolate`` (implied when ``LABKIT_SUBMISSION`` names a
submission folder, unless ``LABKIT_ISOLATION=0``) the submission runs in a
student worker process and ``labkit.exercise()`` returns proxies of it (see
:mod:`labkit.grading.isolation`): this process never imports student code.

The time limit (:mod:`labkit.grading.alarm`) needs ``SIGALRM`` (Linux, macOS) and the
main thread; elsewhere only :mod:`labkit.grading.runner`'s watchdog applies. Do not combine
it with pytest-timeout's ``signal`` method, which uses the same signal.
"""

from __future__ import annotations

import gc
import os
import random
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from labkit import submission
from labkit.grading.alarm import Alarm
from labkit.grading.feedback import (
    TimeLimitExceeded,
    describe,
    innermost,
    truncate,
    with_line_numbers,
)
from labkit.grading.grades_table import GradesTable
from labkit.grading.process import isolation_enabled
from labkit.grading.stream import EventWriter

__all__ = ["DEFAULT_TIME_LIMIT", "VISIBILITIES", "GradedInfo", "graded_info", "seed_for"]

DEFAULT_TIME_LIMIT = 60.0
VISIBILITIES = ("visible", "hidden", "after_due_date", "after_published")
_MARKERS = (
    "points(n): points a graded test is worth",
    "visibility(v): Gradescope visibility: visible, hidden, after_due_date, after_published",
    "time_limit(seconds): wall-clock limit of a graded test",
)
_INFO = pytest.StashKey["GradedInfo"]()
_OUTCOME = pytest.StashKey["_Outcome"]()


@dataclass(frozen=True)
class GradedInfo:
    """What the markers of a graded test say (time limit already scaled)."""

    topic: str
    points: float
    visibility: str
    time_limit: float


@dataclass
class _Outcome:
    start: float
    deadline: float
    failure: str | None = None
    skipped: str | None = None
    phases: list[str] = field(default_factory=list)


def graded_info(item: pytest.Item) -> GradedInfo | None:
    """The :class:`GradedInfo` of a collected item, or None for an ordinary test."""
    return item.stash.get(_INFO, None)


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("labkit", "labkit grading")
    group.addoption(
        "--labkit-results",
        metavar="PATH",
        default=None,
        help="append one JSON line per graded test to PATH",
    )
    group.addoption(
        "--labkit-time-scale",
        metavar="FACTOR",
        type=float,
        default=None,
        help="multiply every time limit by FACTOR (default: $LABKIT_TIME_SCALE or 1)",
    )
    group.addoption(
        "--labkit-isolate",
        action="store_true",
        default=False,
        help="run the submission in a separate worker process (never import it here)",
    )
    group.addoption(
        "--labkit-memory-limit",
        metavar="MB",
        type=float,
        default=None,
        help="memory limit of the worker in MB (default: $LABKIT_MEMORY_LIMIT_MB or 4096)",
    )


def pytest_configure(config: pytest.Config) -> None:
    for line in _MARKERS:
        config.addinivalue_line("markers", line)
    config.pluginmanager.register(_Grading(config), "labkit-grading")


def _marker_value(item: pytest.Item, name: str, default):
    marker = item.get_closest_marker(name)
    if marker is None:
        return default
    if len(marker.args) != 1 or marker.kwargs:
        raise pytest.UsageError(f"{item.nodeid}: @pytest.mark.{name} takes one argument")
    return marker.args[0]


def _number(item: pytest.Item, name: str, value, positive: bool) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or (value <= 0 if positive else value < 0)
    ):
        raise pytest.UsageError(
            f"{item.nodeid}: @pytest.mark.{name} needs a {'positive' if positive else 'non-negative'} number, got {value!r}"
        )
    return float(value)


def _wants_isolation(config: pytest.Config) -> bool:
    """``--labkit-isolate``, or ``LABKIT_SUBMISSION`` naming a submission folder (someone's
    work, never imported here) unless ``LABKIT_ISOLATION=0``."""
    if config.getoption("labkit_isolate"):
        return True
    source = os.environ.get(submission.ENV_VAR, "").strip()
    return source not in ("", "solutions", "exercises") and isolation_enabled()


class _Grading:
    def __init__(self, config: pytest.Config):
        self.config = config
        scale = config.getoption("labkit_time_scale")
        if scale is None:
            scale = float(os.environ.get("LABKIT_TIME_SCALE", "1") or 1)
        if not scale > 0:
            raise pytest.UsageError(f"the time scale must be positive, got {scale}")
        self.scale = scale
        path = config.getoption("labkit_results")
        self.writer = EventWriter(path) if path else None
        self.table = GradesTable()
        self.session = None
        self.alarm = Alarm(lambda: self.session is not None and self.session.locating)
        if _wants_isolation(config) and not config.getoption("collectonly"):
            self._isolate(config)

    def _isolate(self, config: pytest.Config) -> None:
        from labkit.grading import isolation

        isolation.protect_process()
        megabytes = config.getoption("labkit_memory_limit") or float(
            os.environ.get("LABKIT_MEMORY_LIMIT_MB", "0") or 0
        )
        source = os.environ.get(submission.ENV_VAR, "").strip() or "exercises"
        self.session = isolation.Session(
            source, memory_limit=int(megabytes * 2**20) if megabytes else None
        )
        submission._resolver = self.session.module
        self.session.start()  # its imports overlap the collection

    # ---------------------------------------------------------- collection
    @pytest.hookimpl(trylast=True)
    def pytest_collection_modifyitems(self, items: list[pytest.Item]) -> None:
        for item in items:
            points = _marker_value(item, "points", None)
            graded_folder = "graded" in Path(str(item.path)).parts
            if points is None and not graded_folder:
                continue
            if points is None:
                raise pytest.UsageError(
                    f"{item.nodeid}: a graded test needs @pytest.mark.points(n)"
                )
            visibility = _marker_value(item, "visibility", "visible")
            if visibility not in VISIBILITIES:
                raise pytest.UsageError(
                    f"{item.nodeid}: visibility must be one of {', '.join(VISIBILITIES)}, got {visibility!r}"
                )
            limit = _number(
                item, "time_limit", _marker_value(item, "time_limit", DEFAULT_TIME_LIMIT), True
            )
            topic = item.path.stem.removeprefix("test_")
            item.stash[_INFO] = GradedInfo(
                topic, _number(item, "points", points, False), visibility, limit * self.scale
            )

    def pytest_collection_finish(self, session: pytest.Session) -> None:
        if self.writer is None:
            return
        # What is loaded by now (pytest, the libraries, the graded tests) lives for the whole
        # run: the collector need not walk it again and again. Measured on two whole-body
        # closed loops, 6,000 calls into the worker: 5.96 s → 4.27 s with this and the
        # worker's own freeze (labkit.grading.worker.main).
        gc.collect()
        gc.freeze()
        for item in session.items:
            info = graded_info(item)
            if info is None:
                continue
            function = getattr(item, "function", None)
            doc = (getattr(function, "__doc__", None) or "").strip().splitlines()
            self.writer.write(
                "collected",
                nodeid=item.nodeid,
                topic=info.topic,
                name=item.name,
                description=doc[0].strip() if doc else "",
                points=info.points,
                visibility=info.visibility,
                time_limit=info.time_limit,
            )

    # ---------------------------------------------------------- time limit
    def _arm(self, item: pytest.Item, phase: str) -> None:
        outcome = item.stash.get(_OUTCOME, None)
        if outcome is None or not self.alarm.available:
            return
        self.alarm.arm(outcome.deadline, graded_info(item).time_limit, phase)

    @pytest.hookimpl(wrapper=True)
    def pytest_runtest_protocol(self, item: pytest.Item, nextitem):
        info = graded_info(item)
        if info is None:
            return (yield)
        now = time.monotonic()
        item.stash[_OUTCOME] = _Outcome(start=now, deadline=now + info.time_limit)
        seed = seed_for(item.name)
        _seed_globals(seed)  # code run in this process (in-process grading, the tests' own)
        if self.session is not None:
            self.session.seed(seed)  # the student worker's globals, before its next call
        mark = self.session.mark() if self.session is not None else None
        if self.writer is not None:
            self.writer.write("start", nodeid=item.nodeid)
        try:
            return (yield)
        finally:
            self.alarm.disarm()
            outcome = item.stash[_OUTCOME]
            if self.session is not None:
                printed = self.session.printed_since(mark)
                if printed and outcome.failure is not None:
                    outcome.failure = (
                        f"{outcome.failure}\nyour code printed (the end of it):\n{printed}"
                    )
                if nextitem is not None:
                    self.session.start()  # a worker killed by this test is replaced outside the next
            if self.writer is not None and "teardown" in outcome.phases:
                passed = outcome.failure is None and outcome.skipped is None
                feedback = outcome.failure or (
                    f"skipped: {outcome.skipped}" if outcome.skipped else ""
                )
                self.writer.write(
                    "result",
                    nodeid=item.nodeid,
                    outcome="passed" if passed else "failed",
                    feedback=feedback,
                    duration=round(time.monotonic() - outcome.start, 4),
                )

    @pytest.hookimpl(wrapper=True)
    def pytest_runtest_setup(self, item: pytest.Item):
        self._arm(item, "setup")
        try:
            return (yield)
        finally:
            self.alarm.disarm()

    @pytest.hookimpl(wrapper=True)
    def pytest_runtest_call(self, item: pytest.Item):
        self._arm(item, "call")
        try:
            return (yield)
        finally:
            self.alarm.disarm()

    @pytest.hookimpl(wrapper=True)
    def pytest_runtest_teardown(self, item: pytest.Item, nextitem):
        self._arm(item, "teardown")
        try:
            return (yield)
        finally:
            self.alarm.disarm()

    # ------------------------------------------------------------ feedback
    @pytest.hookimpl(wrapper=True)
    def pytest_runtest_makereport(self, item: pytest.Item, call: pytest.CallInfo):
        if call.excinfo is not None:  # before pytest formats it (see with_line_numbers)
            call.excinfo = pytest.ExceptionInfo.from_exception(
                with_line_numbers(call.excinfo.value)
            )
            error = call.excinfo.value
            if isinstance(error, TimeLimitExceeded):
                if error.where is None:  # in-process: the traceback runs through the submission
                    error.locate(innermost(error.__traceback__))
                if (
                    error.where is not None
                    and call.when == "call"
                    and error.where.called.isidentifier()
                ):
                    self._refuse(error, item.name)
        report = yield
        outcome = item.stash.get(_OUTCOME, None)
        if outcome is None:
            return report
        outcome.phases.append(call.when)
        message = None
        if call.excinfo is not None and report.failed:
            message = _feedback(call.excinfo)
            outcome.failure = outcome.failure or message
        elif report.skipped and outcome.skipped is None:
            longrepr = report.longrepr
            outcome.skipped = str(
                longrepr[2] if isinstance(longrepr, tuple) else longrepr
            ).removeprefix("Skipped: ")
        info = graded_info(item)
        report.user_properties.append(
            ("labkit", {"points": info.points, "visibility": info.visibility, "feedback": message})
        )
        return report

    def _refuse(self, error: TimeLimitExceeded, test: str) -> None:
        """The first hang of a function spares its other tests the wait: from now on a call to
        the exercise function that was running when ``test`` reached its limit raises at
        once (from the grader and from the submission's other functions alike), in the
        worker and in process the same way."""
        where = error.where
        message = (
            f"{where.called} did not finish within the time limit of {test} ({error.limit:g} s; "
            f"it was in {where.function}, {where.display}, line {where.line}), so it is not run "
            f"again in this submission's other tests, to spare them the wait: fix the endless "
            f"loop in {where.called} first"
        )

        if self.session is not None:
            self.session.refuse(where.topic, where.called, message)
            return

        def refused(*args, **kwargs):
            raise submission.SubmissionError(message)

        module = submission.exercise(where.topic)
        if callable(getattr(module, where.called, None)):
            setattr(module, where.called, refused)

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        self.table.record(report)

    def pytest_terminal_summary(self, terminalreporter) -> None:
        self.table.write(terminalreporter)

    def pytest_unconfigure(self, config: pytest.Config) -> None:
        self.alarm.disarm()
        if self.session is not None:
            self.session.close()
            submission._resolver = None
        self.alarm.close()
        if self.writer is not None:
            self.writer.close()


def seed_for(name: str) -> int:
    """The seed of the global random generators for the graded test ``name`` (stable)."""
    return zlib.crc32(name.encode()) & 0x7FFFFFFF


def _seed_globals(seed: int) -> None:
    np = sys.modules.get("numpy")
    if np is not None:
        np.random.seed(seed)
    random.seed(seed)


def _feedback(excinfo: pytest.ExceptionInfo) -> str:
    error = excinfo.value
    if isinstance(error, pytest.fail.Exception):
        return truncate(str(error.msg))
    return describe(error)
