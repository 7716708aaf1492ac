"""Grade a folder of submissions: a CSV gradebook, a results.json per student, a summary.

``labkit grade-all SUBMISSIONS --jobs N --out grades.csv`` grades every entry
of ``SUBMISSIONS`` (a folder or a ``.zip`` per student; the name, without
``.zip``, is the student id) on the same tests, so that every student has the
same maximum. ``N`` submissions are graded at once (each in processes of its
own). The gradebook and the summary are sorted by student id, whatever order
the grading finished in, so the same folder always gives the same files.

Two entries for one id (``alice/`` and ``alice.zip``, also ``Alice.zip``: ids
that differ only in case) are graded neither: each gets a row whose error
names both, and the summary lists them (before issue 24 the last one graded
overwrote the other: alice's 17 became 0). A file graded under a corrected
name (``Warmup (1).py``) is noted in the gradebook's ``error`` column and the
student's ``results.json``; a submission with nothing to grade gets the reason
there, and a ``results.json`` of zeros saying it. No path of this machine is
written (:func:`~labkit.grading.feedback.scrub_paths`).

The gradebook's columns (topic subtotals, the late ones) are :mod:`labkit.grading.gradebook`'s;
``only`` and ``select`` grade some students on some tests (a regrade, see
:mod:`labkit.grading.regrade`); the progress bar ticks per test (:mod:`labkit.grading.progress`).
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import os
import statistics
import sys
from collections.abc import Callable, Collection, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from labkit.grading import forkserver, gradebook
from labkit.grading.archive import SubmissionArchiveError, open_submission
from labkit.grading.lateness import Lateness
from labkit.grading.paths import scrub_paths
from labkit.grading.progress import Progress
from labkit.grading.runner import (
    CollectedTest,
    GradeReport,
    collect,
    grade,
    graded_topics,
    select_tests,
)
from labkit.submission import ROOT

__all__ = [
    "StudentGrade",
    "duplicates",
    "grade_all",
    "students",
    "summary",
    "ungraded_results",
    "write_gradebook",
]
_COUNTS = {2: "two", 3: "three", 4: "four"}


@dataclass
class StudentGrade:
    """One student's grade, or why there is none (``error``), and the notes on its files."""

    student: str
    report: GradeReport | None
    error: str = ""
    notes: tuple[str, ...] = ()

    @property
    def remarks(self) -> str:
        """The gradebook's ``error`` column: the error, then the notes."""
        return "; ".join(text for text in (self.error, *self.notes) if text)

    def score_of(self, test: CollectedTest) -> float:
        if self.report is None:
            return 0.0
        return next((r.score for r in self.report.results if r.test.nodeid == test.nodeid), 0.0)

    @property
    def total(self) -> float:
        return self.report.score if self.report is not None else 0.0


def students(folder: str | os.PathLike) -> list[tuple[str, Path]]:
    """``(student id, path)`` of every folder and ``.zip`` file in ``folder``, sorted by id
    (then by name: ``alice/`` before ``alice.zip``; see :func:`duplicates`)."""
    found = []
    for path in Path(folder).iterdir():
        if path.name.startswith("."):
            continue
        if path.is_dir():
            found.append((path.name, path))
        elif path.suffix.lower() == ".zip":
            found.append((path.stem, path))
    return sorted(found, key=lambda entry: (entry[0], entry[1].name))


def _entry_name(path: Path) -> str:
    return f"{path.name}/" if path.is_dir() else path.name


def duplicates(entries: list[tuple[str, Path]]) -> dict[Path, str]:
    """The entries that share a student id with another (ids equal but for case count too),
    each with the error its gradebook row gets: "two submissions for alice: alice/ and
    alice.zip; keep one"."""
    groups: dict[str, list[tuple[str, Path]]] = {}
    for student, path in entries:
        groups.setdefault(student.casefold(), []).append((student, path))
    clashes = {}
    for group in groups.values():
        if len(group) < 2:
            continue
        names = [_entry_name(path) for _, path in group]
        listed = ", ".join(names[:-1]) + f" and {names[-1]}"
        ids = sorted({student for student, _ in group})
        case = " (ids that differ only in case)" if len(ids) > 1 else ""
        message = (
            f"{_COUNTS.get(len(group), len(group))} submissions for {' / '.join(ids)}: "
            f"{listed}{case}; keep one (neither was graded)"
        )
        clashes.update({path: message for _, path in group})
    return clashes


def _accepts(function: Callable, name: str) -> bool:
    """Whether ``function`` takes the keyword ``name`` (a grader of a test's own may not)."""
    try:
        parameters = inspect.signature(function).parameters
    except (TypeError, ValueError):
        return False
    return name in parameters or any(p.kind is p.VAR_KEYWORD for p in parameters.values())


def _chosen(entries: list[tuple[str, Path]], only: Collection[str]) -> set[int]:
    """The indices of the entries of the students ``only`` names; an unknown id is an error
    that lists the ids there are."""
    ids = {student for student, _ in entries}
    unknown = sorted(set(only) - ids)
    if unknown:
        known = ", ".join(sorted(ids)) or "none"
        raise ValueError(f"no submission for {', '.join(unknown)}; the students are: {known}")
    return {index for index, (student, _) in enumerate(entries) if student in only}


def grade_all(
    folder: str | os.PathLike,
    *,
    jobs: int = 1,
    topics: Sequence[str] | None = None,
    results_dir: str | os.PathLike | None = None,
    time_scale: float | None = None,
    memory_limit_mb: float | None = None,
    root: str | os.PathLike = ROOT,
    progress: TextIO | None = sys.stderr,
    grader: Callable[..., GradeReport] = grade,
    only: Collection[str] | None = None,
    select: Collection[str] | None = None,
) -> tuple[list[CollectedTest], list[StudentGrade]]:
    """Grade every submission in ``folder``; the tests and the grades (sorted by student).

    With ``results_dir``, each student's Gradescope ``results.json`` is written
    to ``results_dir/<student>/results.json`` (for a submission that could not be
    graded: zero points on every test, with the reason). Entries that share an id
    (:func:`duplicates`) are not graded. ``only`` grades just those student ids (an
    unknown one is an error that lists them), ``select`` just the tests it picks
    (:func:`~labkit.grading.runner.select_tests`; the reports hold those only). The bar on
    ``progress`` (a terminal) moves per finished test.
    """
    root = Path(root).resolve()
    topics = list(topics or graded_topics(root))
    tests = collect(topics, root, time_scale or 1.0)
    entries = students(folder)
    chosen = _chosen(entries, only) if only is not None else set(range(len(entries)))
    clashes = duplicates(entries)
    each = len(select_tests(tests, select)) if select is not None else len(tests)
    bar = Progress(len(chosen), each, progress)
    extra = {} if select is None else {"select": list(select)}

    def write(student: str, results: dict) -> None:
        if results_dir is not None:
            out = Path(results_dir) / student / "results.json"
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(results, indent=2) + "\n")

    def one(index: int, student: str, path: Path) -> StudentGrade:
        ticks = {}
        if _accepts(grader, "on_result"):
            ticks["on_result"] = lambda result: bar.test_done(index, student)
        try:
            with open_submission(path, topics) as submission:
                notes = submission.notes
                report = grader(
                    submission,
                    topics,
                    time_scale=time_scale,
                    root=root,
                    memory_limit_mb=memory_limit_mb,
                    processes=max(1, (os.cpu_count() or 1) // max(1, jobs)),
                    **extra,
                    **ticks,
                )
        except (SubmissionArchiveError, ValueError, OSError) as error:
            message = scrub_paths(str(error))
            write(student, ungraded_results(tests, message))
            return StudentGrade(student, None, message)
        # a grader of its own may not carry them
        report = dataclasses.replace(report, notes=tuple(dict.fromkeys((*report.notes, *notes))))
        write(student, report.to_gradescope())
        return StudentGrade(student, report, notes=tuple(scrub_paths(n) for n in notes))

    grades: dict[int, StudentGrade] = {}  # by entry: two entries of one id never overwrite
    for index, (student, path) in enumerate(entries):
        if index in chosen and path in clashes:  # written once here, not by two threads at once
            write(student, ungraded_results(tests, clashes[path]))
            grades[index] = StudentGrade(student, None, clashes[path])
            bar.submission_done(index, student)
    # one fork server per set of topics serves every submission's runs (forkserver.kept)
    with forkserver.kept(), ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {
            pool.submit(one, index, student, path): index
            for index, (student, path) in enumerate(entries)
            if index in chosen and index not in grades
        }
        for future in as_completed(futures):
            index = futures[future]
            grades[index] = future.result()
            bar.submission_done(index, entries[index][0])
    return tests, [grades[index] for index in sorted(grades)]


def ungraded_results(tests: list[CollectedTest], message: str) -> dict:
    """Gradescope's ``results.json`` of a submission that was not graded: 0 on every test."""
    return {
        "score": 0.0,
        "execution_time": 0.0,
        "output": f"this submission could not be graded: {message}",
        "tests": [
            {
                "name": t.title,
                "score": 0.0,
                "max_score": t.points,
                "output": message,
                "visibility": t.visibility,
            }
            for t in tests
        ],
    }


def write_gradebook(
    path: str | os.PathLike,
    tests: list[CollectedTest],
    grades: list[StudentGrade],
    lateness: Mapping[str, Lateness] | None = None,
) -> Path:
    """The CSV gradebook: ``student, total, max_score, error``, a subtotal per topic (more
    than one topic), the late columns (with ``lateness``) and one column per test; see
    :mod:`labkit.grading.gradebook` (``error`` also holds the notes on a misnamed file)."""
    return gradebook.build(tests, grades, lateness).write(path)


def topic_means(tests: list[CollectedTest], grades: list[StudentGrade]) -> list[str]:
    """The summary's mean points per topic (of the submissions, graded or not)."""
    topics = list(dict.fromkeys(t.topic for t in tests))
    if not grades or not topics:
        return []
    width = max(map(len, topics))
    lines = ["per topic (mean points):"]
    for topic in topics:
        own = [t for t in tests if t.topic == topic]
        maximum = sum(t.points for t in own)
        mean = statistics.fmean(sum(g.score_of(t) for t in own) for g in grades)
        share = f" ({100 * mean / maximum:.0f} %)" if maximum else ""
        lines.append(f"  {topic:<{width}}  {mean:6.2f} / {maximum:g}{share}")
    return lines


def _bar(fraction: float, width: int = 20) -> str:
    filled = round(width * fraction)
    return "#" * filled + "." * (width - filled)


def summary(tests: list[CollectedTest], grades: list[StudentGrade], bins: int = 10) -> str:
    """Mean, median and a histogram of the totals, and how often each test was passed."""
    if not grades:
        return "no submissions"
    maximum = sum(t.points for t in tests)
    totals = [g.total for g in grades]
    failed = [g for g in grades if g.error]
    lines = [f"{len(grades)} submissions, {len(failed)} could not be graded"]
    lines += [f"  {s}: {e}" for s, e in dict.fromkeys((g.student, g.error) for g in failed)]
    noted = [g for g in grades if g.notes]
    if noted:
        lines.append(f"{len(noted)} with notes on their files (in the gradebook's error column)")
        lines += [f"  {g.student}: {'; '.join(g.notes)}" for g in noted]
    lines += [
        f"total: mean {statistics.fmean(totals):.2f}, median {statistics.median(totals):g}, "
        f"min {min(totals):g}, max {max(totals):g} (of {maximum:g})",
        *topic_means(tests, grades),
        "histogram of totals:",
    ]
    counts = [0] * bins
    for total in totals:
        counts[min(bins - 1, int(bins * total / maximum)) if maximum else 0] += 1
    for index, count in enumerate(counts):
        low, high = maximum * index / bins, maximum * (index + 1) / bins
        closing = "]" if index == bins - 1 else ")"
        lines.append(f"  [{low:6.1f}, {high:6.1f}{closing} {count:>5}  {_bar(count / len(grades))}")
    lines.append("per test (share of submissions that passed, mean points):")
    width = max(len(t.title) for t in tests) if tests else 10
    for test in tests:
        scores = [g.score_of(test) for g in grades]
        passed = sum(1 for s in scores if s > 0 or test.points == 0) / len(grades)
        lines.append(
            f"  {test.title:<{width}}  {_bar(passed)} {100 * passed:5.1f} %  "
            f"{statistics.fmean(scores):.2f} / {test.points:g}"
        )
    return "\n".join(lines)
