"""Grade a folder of submissions: a CSV gradebook, a results.json per student, a summary.

``labkit grade-all SUBMISSIONS --jobs N --out grades.csv`` grades every entry
of ``SUBMISSIONS`` (a folder or a ``.zip`` per student; the name, without
``.zip``, is the student id) on the same tests, so that every student has the
same maximum. ``N`` submissions are graded at once (each in processes of its
own). The gradebook and the summary are sorted by student id, whatever order
the grading finished in, so the same folder always gives the same files.
"""

from __future__ import annotations

import csv
import os
import statistics
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from labkit.grading.archive import SubmissionArchiveError, open_submission
from labkit.grading.runner import CollectedTest, GradeReport, collect, grade, graded_topics
from labkit.submission import ROOT

__all__ = ["StudentGrade", "grade_all", "students", "summary", "write_gradebook"]


@dataclass
class StudentGrade:
    """One student's grade, or why there is none (``error``)."""

    student: str
    report: GradeReport | None
    error: str = ""

    def score_of(self, test: CollectedTest) -> float:
        if self.report is None:
            return 0.0
        return next((r.score for r in self.report.results if r.test.nodeid == test.nodeid), 0.0)

    @property
    def total(self) -> float:
        return self.report.score if self.report is not None else 0.0


def students(folder: str | os.PathLike) -> list[tuple[str, Path]]:
    """``(student id, path)`` of every folder and ``.zip`` file in ``folder``, sorted by id."""
    found = []
    for path in sorted(Path(folder).iterdir()):
        if path.name.startswith("."):
            continue
        if path.is_dir():
            found.append((path.name, path))
        elif path.suffix.lower() == ".zip":
            found.append((path.stem, path))
    return found


class _Progress:
    def __init__(self, total: int, stream: TextIO | None):
        self.total, self.done, self.stream = total, 0, stream

    def step(self, student: str) -> None:
        self.done += 1
        if self.stream is None:
            return
        width = 30
        filled = round(width * self.done / max(self.total, 1))
        self.stream.write(
            f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} {student[:30]:<30}"
        )
        if self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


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
) -> tuple[list[CollectedTest], list[StudentGrade]]:
    """Grade every submission in ``folder``; the tests and the grades (sorted by student).

    With ``results_dir``, each student's Gradescope ``results.json`` is written
    to ``results_dir/<student>/results.json``.
    """
    root = Path(root).resolve()
    topics = list(topics or graded_topics(root))
    tests = collect(topics, root, time_scale or 1.0)
    entries = students(folder)
    bar = _Progress(len(entries), progress)

    def one(student: str, path: Path) -> StudentGrade:
        try:
            with open_submission(path, topics) as submission:
                report = grader(
                    submission,
                    topics,
                    time_scale=time_scale,
                    root=root,
                    memory_limit_mb=memory_limit_mb,
                    processes=max(1, (os.cpu_count() or 1) // max(1, jobs)),
                )
        except (SubmissionArchiveError, ValueError, OSError) as error:
            return StudentGrade(student, None, str(error))
        if results_dir is not None:
            report.write_gradescope(Path(results_dir) / student / "results.json")
        return StudentGrade(student, report)

    grades: dict[str, StudentGrade] = {}
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {pool.submit(one, student, path): student for student, path in entries}
        for future in as_completed(futures):
            student = futures[future]
            grades[student] = future.result()
            bar.step(student)
    return tests, [grades[student] for student, _ in entries]


def write_gradebook(
    path: str | os.PathLike, tests: list[CollectedTest], grades: list[StudentGrade]
) -> Path:
    """The CSV gradebook: ``student, total, max_score, error`` and one column per test."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    maximum = sum(t.points for t in tests)
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["student", "total", "max_score", "error", *(t.title for t in tests)])
        for entry in grades:
            writer.writerow(
                [
                    entry.student,
                    f"{entry.total:g}",
                    f"{maximum:g}",
                    entry.error,
                    *(f"{entry.score_of(t):g}" for t in tests),
                ]
            )
    return path


def _bar(fraction: float, width: int = 20) -> str:
    filled = round(width * fraction)
    return "#" * filled + "." * (width - filled)


def summary(tests: list[CollectedTest], grades: list[StudentGrade], bins: int = 10) -> str:
    """Mean, median and a histogram of the totals, and how often each test was passed."""
    if not grades:
        return "no submissions"
    maximum = sum(t.points for t in tests)
    totals = [g.total for g in grades]
    lines = [
        f"{len(grades)} submissions, {sum(1 for g in grades if g.error)} could not be graded",
        f"total: mean {statistics.fmean(totals):.2f}, median {statistics.median(totals):g}, "
        f"min {min(totals):g}, max {max(totals):g} (of {maximum:g})",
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
