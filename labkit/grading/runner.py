"""Grade a submission: run its graded tests in a subprocess, survive crashes, score them.

:func:`grade` works in two steps, each in a fresh ``python -m pytest``:

1. **collect** ``tests/graded/test_<topic>.py`` (no submission code runs) to
   learn the tests, their points, visibility and time limits — the scoring
   side's own list, so the maximum score never depends on the submission;
2. **run** the selected tests with ``LABKIT_SUBMISSION`` pointing at the
   submission; the plugin streams a ``start`` and a ``result`` line per test
   through a pipe that only that pytest process holds. With isolation (the
   default; ``LABKIT_ISOLATION=0`` turns it off) the pytest process never
   imports the submission: it runs in a student worker
   (:mod:`labkit.grading.isolation`), so crashes, hangs and memory exhaustion
   there cost the running test only and cannot touch the results.

If the run dies before every test reported (without isolation: ``os._exit``,
a segfault; or a kill by the watchdog for a test far past its limit), the test that was running is
recorded as failed — "the Python process died while running this test: exit
code 1" — and pytest is started again on the tests that remain. Only results
for collected tests count, and points always come from the collection.

The subprocess runs at the repository root with plugin autoloading off (no
xdist, no cache), output unbuffered into a pipe of which only the tail is
kept, and in a session of its own so that everything it started is killed
when it ends (:mod:`labkit.grading.pytest_runs` starts each one).
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable, Collection, Sequence
from pathlib import Path

from labkit.grading.archive import nothing_to_grade
from labkit.grading.feedback import describe_exit, time_limit_message, truncate
from labkit.grading.forkserver import ForkServer, keeping
from labkit.grading.process import isolation_enabled
from labkit.grading.pytest_runs import (
    LOG_TAIL,
    command_line,
    environment,
    fork_server,
    graded_files,
    graded_topics,
    start,
    submission_topics,
)
from labkit.grading.report import CollectedTest, GradeReport, GradingError, TestResult
from labkit.grading.stream import event_channel
from labkit.submission import ENV_VAR, ROOT

__all__ = [
    "CollectedTest",
    "GradeReport",
    "GradingError",
    "TestResult",
    "collect",
    "default_processes",
    "grade",
    "graded_topics",
    "select_tests",
    "submission_topics",
]

#: extra seconds the watchdog allows past a test's limit before it kills the run
WATCHDOG_GRACE = 3.0
#: longest the run may go without any test running (start-up, collection)
IDLE_LIMIT = 120.0
#: how long a run may linger after its last result (a thread left running) before it is killed
EXIT_GRACE = 10.0
_POLL = 0.02


# -------------------------------------------------------------- collection
_collected: dict[tuple, list[CollectedTest]] = {}


def collect(
    topics: Sequence[str],
    root: Path = ROOT,
    time_scale: float = 1.0,
    server: ForkServer | None = None,
) -> list[CollectedTest]:
    """The graded tests of ``topics``, collected in a subprocess (cached while the files are
    unchanged; forked from ``server``, or from a kept one: a server started for one collection
    alone would only add its fork, and its warm-up compiled numba's passes in a fresh clone)."""
    root = Path(root).resolve()
    files = graded_files(topics, root)
    key = (
        str(root),
        time_scale,
        tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files),
    )
    if key in _collected:
        return list(_collected[key])
    stream = event_channel()
    command = command_line(root, stream.argument, time_scale, ["--collect-only", *map(str, files)])
    with contextlib.ExitStack() as stack:
        if server is None and keeping():
            server = stack.enter_context(fork_server(topics, root, time_scale))
        try:
            process = start(
                command,
                root,
                environment(None, time_scale),
                pass_fds=[stream.write_fd] if stream.write_fd is not None else [],
                server=server,
            )
        finally:
            stream.started()
        code = process.finish(timeout=IDLE_LIMIT)
    events = stream.close()
    tests = [
        CollectedTest(
            nodeid=e["nodeid"],
            topic=e["topic"],
            name=e["name"],
            description=e["description"],
            points=float(e["points"]),
            visibility=e["visibility"],
            time_limit=float(e["time_limit"]),
        )
        for e in events
        if e["event"] == "collected"
    ]
    if code != 0 or not tests:
        raise GradingError(
            f"collecting the graded tests failed ({describe_exit(code)}):\n{process.output()}"
        )
    _collected[key] = tests
    return list(tests)


# ----------------------------------------------------------------- running
def _submission_value(submission: str | os.PathLike | None) -> str:
    if submission is None:
        submission = os.environ.get(ENV_VAR, "").strip() or "exercises"
    text = str(submission)
    if text in ("solutions", "exercises"):
        return text
    folder = Path(text).expanduser().resolve()
    if not folder.is_dir():  # by its name only: the message may reach a student (issue 24)
        raise ValueError(
            f"the submission {folder.name} is not a folder "
            "(a folder of <topic>.py files, 'solutions' or 'exercises')"
        )
    return str(folder)


def select_tests(tests: Sequence[CollectedTest], names: Collection[str]) -> list[CollectedTest]:
    """The tests that ``names`` pick, in collection order: by name, by name without the
    parameters (``test_steer`` picks ``test_steer[2d]``), by node id or by title. A name that
    picks nothing is an error listing the names there are (a typo must not regrade nothing)."""

    def keys(test: CollectedTest) -> set[str]:
        return {test.name, test.name.partition("[")[0], test.nodeid, test.title}

    picked = [t for t in tests if set(names) & keys(t)]
    unknown = sorted(set(names).difference(*map(keys, picked)))
    if unknown:
        valid = ", ".join(dict.fromkeys(t.name.partition("[")[0] for t in tests)) or "none"
        raise ValueError(f"no graded test named {', '.join(unknown)}; the tests are: {valid}")
    return picked


class _Attempt:
    """One pytest run over the tests that remain; feeds ``results`` from the stream (and
    ``on_result``, once per test, as each one is recorded: the progress bar's tick)."""

    def __init__(
        self,
        by_id: dict[str, CollectedTest],
        results: dict[str, TestResult],
        on_result: Callable[[TestResult], None] | None = None,
    ):
        self.by_id, self.results, self.on_result = by_id, results, on_result
        self.running: str | None = None
        self.since = time.monotonic()
        self.killed_for: str | None = None

    def record(self, result: TestResult) -> None:
        self.results[result.test.nodeid] = result
        if self.on_result is not None:
            self.on_result(result)

    def handle(self, events: list[dict]) -> None:
        for event in events:
            nodeid = event.get("nodeid")
            if nodeid not in self.by_id or nodeid in self.results:
                continue
            if event["event"] == "start":
                self.running, self.since = nodeid, time.monotonic()
            elif event["event"] == "result":
                self.record(
                    TestResult(
                        self.by_id[nodeid],
                        passed=event.get("outcome") == "passed",
                        feedback=truncate(str(event.get("feedback") or "")),
                        duration=float(event.get("duration") or 0.0),
                    )
                )
                self.running, self.since = None, time.monotonic()

    def overdue(self) -> bool:
        """Whether the running test is far past its limit, or nothing has run for too long."""
        elapsed = time.monotonic() - self.since
        if self.running is None:
            finished = len(self.results) == len(self.by_id)
            return elapsed > (EXIT_GRACE if finished else IDLE_LIMIT)
        if elapsed > self.by_id[self.running].time_limit + WATCHDOG_GRACE:
            self.killed_for = self.running
            return True
        return False

    def record_lost(self, code: int) -> None:
        """The running test when the process ended without reporting it."""
        if self.running is None or self.running in self.results:
            return
        test = self.by_id[self.running]
        if self.killed_for == self.running:
            feedback = time_limit_message(test.time_limit)
        else:
            feedback = f"the Python process died while running this test: {describe_exit(code)}"
        self.record(TestResult(test, False, feedback, time.monotonic() - self.since))


def _run(
    tests: list[CollectedTest],
    submission: str,
    root: Path,
    scale: float,
    isolate: bool | None = None,
    memory_limit_mb: float | None = None,
    on_result: Callable[[TestResult], None] | None = None,
    server: ForkServer | None = None,
) -> tuple[dict[str, TestResult], str]:
    by_id = {t.nodeid: t for t in tests}
    results: dict[str, TestResult] = {}
    logs = []
    if isolate is None:
        isolate = isolation_enabled()
    options = ["-p", "no:cacheprovider"]
    if isolate:
        options.append("--labkit-isolate")
        if memory_limit_mb:
            options.append(f"--labkit-memory-limit={memory_limit_mb!r}")
    while len(results) < len(tests):
        remaining = [t.nodeid for t in tests if t.nodeid not in results]
        # The results travel through a pipe that only the grader process holds.
        stream = event_channel()
        command = command_line(root, stream.argument, scale, [*options, *remaining])
        try:
            env = environment(submission, scale)
            env["LABKIT_ISOLATION"] = "1" if isolate else "0"
            process = start(
                command,
                root,
                env,
                pass_fds=[stream.write_fd] if stream.write_fd is not None else [],
                server=server,
            )
        finally:
            stream.started()
        attempt, before = _Attempt(by_id, results, on_result), len(results)
        while process.proc.poll() is None:
            attempt.handle(stream.take())
            if attempt.overdue():
                process.kill_group()
                break
            time.sleep(_POLL)
        code = process.finish()
        attempt.handle(stream.close())
        attempt.record_lost(code)
        logs.append(process.output())
        if len(results) == before:  # no progress: give up on the rest rather than loop
            feedback = f"the grader could not run this test (pytest {describe_exit(code)})"
            for nodeid in remaining:
                if nodeid not in results:
                    attempt.record(TestResult(by_id[nodeid], False, feedback, 0.0))
    return results, "\n".join(logs)[-LOG_TAIL:]


def _groups(tests: list[CollectedTest], count: int) -> list[list[CollectedTest]]:
    """``tests`` dealt into at most ``count`` groups of about equal time limits (longest
    first, each to the group with the least so far), each group in collection order."""
    count = max(1, min(count, len(tests)))
    loads, groups = [0.0] * count, [[] for _ in range(count)]
    for test in sorted(tests, key=lambda t: -t.time_limit):
        index = loads.index(min(loads))
        loads[index] += test.time_limit
        groups[index].append(test)
    order = {t.nodeid: i for i, t in enumerate(tests)}
    return [sorted(g, key=lambda t: order[t.nodeid]) for g in groups if g]


def default_processes() -> int:
    """How many pytest processes grade one submission at once: ``$LABKIT_GRADING_PROCESSES``,
    else one per core, at most two (a laptop's check uses both cores)."""
    value = os.environ.get("LABKIT_GRADING_PROCESSES", "").strip()
    if value:
        try:
            return max(1, int(value))
        except ValueError:
            raise ValueError(
                f"LABKIT_GRADING_PROCESSES must be a whole number, got {value!r}"
            ) from None
    return max(1, min(2, os.cpu_count() or 1))


def grade(
    submission: str | os.PathLike | None = None,
    topics: Sequence[str] | None = None,
    *,
    visibility: Collection[str] | None = None,
    time_scale: float | None = None,
    root: str | os.PathLike = ROOT,
    memory_limit_mb: float | None = None,
    isolate: bool | None = None,
    processes: int | None = None,
    select: Collection[str] | None = None,
    on_result: Callable[[TestResult], None] | None = None,
) -> GradeReport:
    """Grade ``submission`` on the graded tests of ``topics``.

    Args:
        submission: ``"solutions"``, ``"exercises"`` or a folder holding
            ``<topic>.py`` files (default: ``$LABKIT_SUBMISSION``, else ``exercises``).
        topics: the topics to grade (default: the graded topics the
            submission has a file for; for ``solutions``/``exercises``, all).
        visibility: run only the tests with one of these visibilities
            (default: all); the others are listed in ``GradeReport.not_run``.
        time_scale: factor on every time limit (default ``$LABKIT_TIME_SCALE`` or 1).
        root: the repository (or student bundle) root.
        memory_limit_mb: the student worker's memory limit (default
            ``$LABKIT_MEMORY_LIMIT_MB`` or 4096).
        isolate: run the submission in a student worker (default: yes, unless
            ``LABKIT_ISOLATION=0``); without it the submission is imported by
            the pytest process, as before issue 5.
        processes: how many pytest processes (each with its own worker) share the tests
            (default :func:`default_processes`); every test is seeded by its name, so the
            split never changes a verdict.
        select: run only the tests these names pick (:func:`select_tests`: a test's name,
            its name without parameters, or its node id; the others are in ``not_run``):
            regrading one test.
        on_result: called with each :class:`TestResult` as soon as it is known (from the
            grading threads, so it must be thread-safe): ``grade-all``'s progress bar.
    """
    started = time.monotonic()
    root = Path(root).resolve()
    notes = tuple(getattr(submission, "notes", ()))  # open_submission's, on misnamed files
    value = _submission_value(submission)
    if time_scale is None:
        time_scale = float(os.environ.get("LABKIT_TIME_SCALE", "1") or 1)
    if topics is None:
        topics = (
            graded_topics(root)
            if value in ("solutions", "exercises")
            else submission_topics(value, root)
        )
        if not topics:
            found = [p.name for p in Path(value).iterdir() if p.is_file()]
            raise ValueError(nothing_to_grade(f"{Path(value).name}/", graded_topics(root), found))
    with fork_server(list(topics), root, time_scale) as server:
        tests = collect(list(topics), root, time_scale, server)
        selected = [t for t in tests if visibility is None or t.visibility in visibility]
        if select is not None:
            picked = {t.nodeid for t in select_tests(tests, select)}
            selected = [t for t in selected if t.nodeid in picked]
        groups = _groups(selected, processes or default_processes())
        outcomes: list[tuple[dict[str, TestResult], str]] = [({}, "")] * len(groups)
        errors: list[BaseException] = []

        def run_group(index: int) -> None:
            try:
                outcomes[index] = _run(
                    groups[index],
                    value,
                    root,
                    time_scale,
                    isolate,
                    memory_limit_mb,
                    on_result,
                    server,
                )
            except BaseException as error:  # raised again below, in the caller's thread
                errors.append(error)

        threads = [threading.Thread(target=run_group, args=(i,)) for i in range(1, len(groups))]
        for thread in threads:
            thread.start()
        if groups:
            run_group(0)
        for thread in threads:
            thread.join()
    if errors:
        raise errors[0]
    results = {k: v for found, _ in outcomes for k, v in found.items()}
    log = "\n".join(text for _, text in outcomes if text)[-LOG_TAIL:]
    return GradeReport(
        submission=value,
        results=[results[t.nodeid] for t in selected],
        not_run=[t for t in tests if t not in selected],
        execution_time=time.monotonic() - started,
        log=log,
        notes=notes,
    )
