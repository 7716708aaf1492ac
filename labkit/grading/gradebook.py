"""The CSV gradebook of ``labkit grade-all``: its columns, and the rule that keeps them in step.

One row per submission (sorted by student id), these columns, in this order:

- ``student``, ``total``, ``max_score``, ``error`` (the reason a submission was not graded,
  then the notes on its files);
- one column per **topic** (the sum of its tests' points), when more than one topic is
  graded: with one topic it would repeat ``total``;
- with ``--due``: ``submitted`` (ISO time, in the due date's time zone), ``late_hours``
  and ``late_days`` (see :mod:`labkit.grading.lateness`); with ``--late-penalty`` also
  ``late_penalty`` (the fraction taken off) and ``final`` = ``total`` x (1 - penalty):
  ``total`` is never changed by lateness, so a late student's points stay readable;
- one column per test, headed by its title (``topic: description``), with the points.

The test columns are the truth: :meth:`Gradebook.recompute` derives ``total``, the topic
subtotals and ``final`` from them (a test column's topic is the part of its title before
``": "``), which is what lets a regrade change one cell and keep the row consistent, and
lets ``labkit export`` read a gradebook written by an earlier run. Every other cell is
kept as text, exactly as read: rewriting a gradebook changes only the cells it must.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from labkit.grading.report import CollectedTest

if TYPE_CHECKING:  # batch imports this module
    from labkit.grading.batch import StudentGrade
    from labkit.grading.lateness import Lateness

__all__ = [
    "FIXED_COLUMNS",
    "LATE_COLUMNS",
    "PENALTY_COLUMNS",
    "Gradebook",
    "build",
    "number",
    "points",
    "topic_of",
]

FIXED_COLUMNS = ("student", "total", "max_score", "error")
#: with ``--due``
LATE_COLUMNS = ("submitted", "late_hours", "late_days")
#: with ``--late-penalty``
PENALTY_COLUMNS = ("late_penalty", "final")


def points(value: float) -> str:
    """A number of points as the gradebook writes it: ``17``, ``15.3`` (two decimals at most)."""
    return f"{round(value, 2) + 0.0:g}"


def number(text: str | None) -> float:
    """A gradebook cell as a number: a blank cell is 0 (a test the row was not graded on)."""
    text = (text or "").strip()
    if not text:
        return 0.0
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"a gradebook cell must be a number or blank, got {text!r}") from None


def topic_of(column: str) -> str | None:
    """The topic of a test column (``planning: steer moves ...`` -> ``planning``), else None."""
    topic, separator, _ = column.partition(": ")
    return topic if separator and topic.isidentifier() else None


@dataclass
class Gradebook:
    """A gradebook's header and rows (each a dict of the cells' text, by column)."""

    columns: list[str]
    rows: list[dict[str, str]] = field(default_factory=list)

    @property
    def test_columns(self) -> list[str]:
        return [c for c in self.columns if topic_of(c) is not None]

    @property
    def topics(self) -> list[str]:
        """The topics of the test columns, in the order they first appear."""
        return list(dict.fromkeys(topic_of(c) for c in self.test_columns))

    @property
    def score_column(self) -> str:
        """What goes to Canvas and Gradescope: ``final`` when there is a late penalty."""
        return "final" if "final" in self.columns else "total"

    def rows_of(self, student: str) -> list[dict[str, str]]:
        """The rows of ``student`` (two when two entries clashed, see ``batch.duplicates``)."""
        return [r for r in self.rows if r.get("student") == student]

    def add_columns(self, names: Sequence[str]) -> None:
        """Add ``names`` that are missing, where the column order above puts them (test
        columns last, topic and late columns before the first test column)."""
        for name in names:
            if name in self.columns:
                continue
            if topic_of(name) is not None or not self.test_columns:
                self.columns.append(name)
            else:
                self.columns.insert(self.columns.index(self.test_columns[0]), name)
            for row in self.rows:
                row.setdefault(name, "")

    def recompute(self, row: dict[str, str]) -> None:
        """``total``, the topic subtotals and ``final`` of ``row`` from its test cells and
        its ``late_penalty`` (blank cells count 0)."""
        sums = dict.fromkeys(self.topics, 0.0)
        for column in self.test_columns:
            sums[topic_of(column)] += number(row.get(column))
        total = sum(sums.values())
        row["total"] = points(total)
        for topic, value in sums.items():
            if topic in self.columns:
                row[topic] = points(value)
        if "final" in self.columns:
            row["final"] = points(total * (1.0 - number(row.get("late_penalty"))))

    @classmethod
    def read(cls, path: str | os.PathLike) -> Gradebook:
        """The gradebook in ``path`` (an error that says what is missing when it is not one)."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"there is no gradebook {path.name}: run `labkit grade-all` first")
        with path.open(newline="") as stream:
            reader = csv.DictReader(stream)
            columns = list(reader.fieldnames or [])
            rows = [{c: row.get(c) or "" for c in columns} for row in reader]
        missing = [c for c in ("student", "total", "max_score") if c not in columns]
        if missing:
            raise ValueError(
                f"{path.name} is not a labkit gradebook: it has no {', '.join(missing)} column "
                f"(its columns: {', '.join(columns[:8]) or 'none'})"
            )
        return cls(columns, rows)

    def write(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as stream:
            writer = csv.DictWriter(stream, self.columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(self.rows)
        return path


def _topic_columns(tests: Sequence[CollectedTest]) -> list[str]:
    topics = list(dict.fromkeys(t.topic for t in tests))
    return topics if len(topics) > 1 else []


def build(
    tests: Sequence[CollectedTest],
    grades: Sequence[StudentGrade],
    lateness: Mapping[str, Lateness] | None = None,
) -> Gradebook:
    """The gradebook of ``grades`` (see the module docstring for the columns). ``lateness``
    (by student id) adds the late columns; the penalty ones when any has a penalty."""
    late: list[str] = []
    if lateness is not None:
        late = list(LATE_COLUMNS)
        if any(entry.penalty is not None for entry in lateness.values()):
            late += PENALTY_COLUMNS
    titles = [t.title for t in tests]
    book = Gradebook([*FIXED_COLUMNS, *_topic_columns(tests), *late, *titles])
    maximum = points(sum(t.points for t in tests))
    for entry in grades:
        row = dict.fromkeys(book.columns, "")
        row.update(student=entry.student, max_score=maximum, error=entry.remarks)
        row.update({t.title: points(entry.score_of(t)) for t in tests})
        if lateness is not None and entry.student in lateness:
            row.update(lateness[entry.student].cells())
        book.recompute(row)
        book.rows.append(row)
    return book
