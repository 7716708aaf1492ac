"""Regrade one student, or one test, or both, and update the gradebook and results in place.

``labkit grade-all SUBMISSIONS --out grades.csv --results results/ --only alice [--test
test_steer]`` grades just alice (``--only``, repeatable) on just the tests ``--test`` picks
(repeatable; a test's name, its name without parameters, or its node id; see
:func:`~labkit.grading.runner.select_tests`), then:

- **the gradebook** (``--out``, which must exist) gets the new points in those cells only;
  ``total``, the topic subtotals and ``final`` of the changed rows are recomputed from
  their test cells (:meth:`~labkit.grading.gradebook.Gradebook.recompute`), and every
  other row and cell is written back as it was read. A student not in it yet (a late
  submission) gets a row of its own. The ``error`` cell is the regrade's (on a regrade of
  some tests, the old one stays when the regrade has nothing to say);
- **results.json** (``--results``): on a regrade of every test it is written anew; of
  some tests, those tests' entries are replaced in the old file, its score is the sum of
  its tests again and its last line says the new score;
- **lateness**: the late columns stay as they were unless ``--due`` is given again, which
  recomputes them for the regraded students (with ``--late-penalty`` when the gradebook
  has a ``final`` column: a regrade must not drop a penalty the others got).

It refuses a gradebook whose test columns are not the graded tests any more (they
changed since it was written: grade the class again), and names what it changed.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from labkit.grading import batch
from labkit.grading.gradebook import Gradebook, points
from labkit.grading.lateness import LatePolicy, class_lateness
from labkit.grading.runner import CollectedTest, GradeReport, collect, grade, select_tests
from labkit.submission import ROOT

__all__ = ["Regrade", "merge_results", "regrade"]


@dataclass
class Regrade:
    """What a regrade did: the updated gradebook and one line per change."""

    book: Gradebook
    students: list[str]
    tests: int
    changes: list[str] = field(default_factory=list)

    def summary(self) -> str:
        head = (
            f"regraded {len(self.students)} student{'s' * (len(self.students) != 1)} "
            f"({', '.join(self.students)}) on {self.tests} test{'s' * (self.tests != 1)}"
        )
        if not self.changes:
            return head + ": nothing changed"
        return "\n".join([head + ":", *(f"  {line}" for line in self.changes)])


def merge_results(old: dict, new: dict, report: GradeReport | None) -> dict:
    """``old`` (a results.json) with the tests of ``new`` (same names) put in, its score the
    sum of its tests, and its output ``new``'s notes and the new score (or ``new``'s reason
    when the regrade could not grade the submission)."""
    fresh = {t["name"]: t for t in new["tests"]}
    tests = [fresh.pop(t["name"], t) for t in old.get("tests", [])] + list(fresh.values())
    score = sum(float(t.get("score", 0)) for t in tests)
    maximum = sum(float(t.get("max_score", 0)) for t in tests)
    output = (
        "\n".join([*report.notes, f"{score:g} / {maximum:g} points"])
        if report is not None
        else new["output"]
    )
    return {**old, "score": score, "output": output, "tests": tests}


def _check_columns(book: Gradebook, titles: Collection[str], name: str) -> None:
    stale = [c for c in book.test_columns if c not in titles]
    if stale:
        raise ValueError(
            f"{name} has columns that are not graded tests any more ({'; '.join(stale[:3])}"
            f"{'; ...' if len(stale) > 3 else ''}): the tests changed since it was written; "
            "grade the class again (without --only/--test)"
        )


def _results_path(results_dir: str | os.PathLike, student: str) -> Path:
    return Path(results_dir) / student / "results.json"


def regrade(
    folder: str | os.PathLike,
    gradebook_path: str | os.PathLike,
    *,
    only: Sequence[str] | None = None,
    select: Sequence[str] | None = None,
    topics: Sequence[str] | None = None,
    results_dir: str | os.PathLike | None = None,
    policy: LatePolicy | None = None,
    jobs: int = 1,
    time_scale: float | None = None,
    memory_limit_mb: float | None = None,
    root: str | os.PathLike = ROOT,
    progress: TextIO | None = sys.stderr,
    grader: Callable[..., GradeReport] = grade,
) -> Regrade:
    """Regrade ``only`` (student ids; default all) on ``select`` (test names; default all)
    and update ``gradebook_path`` and ``results_dir`` in place (see the module docstring)."""
    root = Path(root).resolve()
    book = Gradebook.read(gradebook_path)
    name = Path(gradebook_path).name
    if not book.topics:
        raise ValueError(f"{name} has no test columns: grade the class first")
    tests = collect(list(dict.fromkeys([*book.topics, *(topics or ())])), root, time_scale or 1.0)
    _check_columns(book, {t.title for t in tests}, name)
    tests = [t for t in tests if t.topic in book.topics or t.topic in (topics or ())]
    picked = select_tests(tests, select) if select is not None else tests
    picked = [t for t in picked if not topics or t.topic in topics]
    if not picked:
        raise ValueError(
            f"--test {' '.join(select or ())} picks no test of --topic {' '.join(topics or ())}"
        )
    whole = len(picked) == len(tests)  # else results.json are merged, not replaced
    if policy is not None and policy.per_day is None and "final" in book.columns:
        raise ValueError(
            f"{name} has a final column (a late penalty): give --late-penalty again with "
            "--due, or leave both out to keep the lateness as it was"
        )
    entries = batch.students(folder)
    chosen = set(only) if only is not None else {s for s, _ in entries}
    for student in sorted(chosen) if results_dir is not None and not whole else ():
        if book.rows_of(student) and not _results_path(results_dir, student).is_file():
            raise ValueError(
                f"{student} has no results.json under {Path(results_dir).name}: regrade "
                f"{student} on every test (--only {student} without --test or --topic)"
            )
    lateness = {}
    if policy is not None:
        lateness, _ = class_lateness([e for e in entries if e[0] in chosen], policy)
    _, grades = batch.grade_all(
        folder,
        jobs=jobs,
        topics=list(dict.fromkeys(t.topic for t in picked)),
        time_scale=time_scale,
        memory_limit_mb=memory_limit_mb,
        root=root,
        progress=progress,
        grader=grader,
        only=only,
        select=None if whole else [t.nodeid for t in picked],
    )
    book.add_columns([t.title for t in picked])
    if lateness:
        book.add_columns(next(iter(lateness.values())).cells())
    maximum = points(sum(t.points for t in tests if t.title in book.columns))
    done = Regrade(book, list(dict.fromkeys(g.student for g in grades)), len(picked))
    used: set[int] = set()
    for entry in grades:
        rows = [r for r in book.rows_of(entry.student) if id(r) not in used]
        if rows:
            row = rows[0]
        else:
            row = dict.fromkeys(book.columns, "")
            row["student"] = entry.student
            book.rows.append(row)
            done.changes.append(f"{entry.student}: not in {name} before: added")
        used.add(id(row))
        before = {c: row.get(c, "") for c in book.columns}
        for test in picked:
            row[test.title] = points(entry.score_of(test))
        row["error"] = entry.remarks if whole else (entry.remarks or row["error"])
        row["max_score"] = maximum
        if entry.student in lateness:
            row.update(lateness[entry.student].cells())
        book.recompute(row)
        changed = [
            f"{c} {before[c] or 'blank'} -> {row[c] or 'blank'}"
            for c in book.columns
            if c not in ("student", "max_score") and before[c] != row[c]
        ]
        if changed and rows:
            done.changes.append(f"{entry.student}: " + "; ".join(changed))
        if results_dir is not None:
            _write_results(results_dir, entry, tests, picked, whole)
    book.rows.sort(key=lambda r: r["student"])
    book.write(gradebook_path)
    return done


def _write_results(
    results_dir: str | os.PathLike,
    entry: batch.StudentGrade,
    tests: list[CollectedTest],
    picked: list[CollectedTest],
    whole: bool,
) -> None:
    report = entry.report
    new = (
        report.to_gradescope()
        if report is not None
        else batch.ungraded_results(picked, entry.error)
    )
    out = _results_path(results_dir, entry.student)
    if not whole and out.is_file():
        new = merge_results(json.loads(out.read_text()), new, report)
    elif not whole:  # a new student graded on some tests: the others count 0
        new = merge_results(batch.ungraded_results(tests, "not graded yet"), new, report)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(new, indent=2) + "\n")
