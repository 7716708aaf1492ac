"""Grading: the pytest plugin, the runner that scores a submission, release and the CLI.

From a notebook cell::

    labkit.check("warmup")   # grades exercises/warmup.py on the visible tests

runs the visible graded tests of a topic in a subprocess (so a crash or an
endless loop in the exercise cannot take the notebook down) and prints the
table; it returns None, so that the cell shows the table and nothing else.
:func:`grade_topic` does the same and returns the :class:`GradeReport`
(``score``, ``max_score``, ``results``) for code that reads it.

This package imports neither pytest nor MuJoCo; :mod:`labkit.grading.plugin`
is loaded by pytest itself.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from labkit.grading.runner import GradeReport, GradingError, grade
from labkit.submission import ROOT

__all__ = ["GradeReport", "GradingError", "check", "check_summary", "grade", "grade_topic"]


def check_summary(report: GradeReport, topic: str, root: Path = ROOT) -> str:
    """The table of a student check (each failed test's whole feedback below it) and a
    line about the tests it did not run."""
    lines = [report.table()]
    count = len(report.not_run)
    points = sum(t.points for t in report.not_run)
    stamp = Path(root) / "RELEASE.json"
    if stamp.is_file():
        try:
            entry = json.loads(stamp.read_text()).get("not_in_bundle", {}).get(topic, {})
            count += int(entry.get("tests", 0))
            points += float(entry.get("points", 0))
        except (ValueError, AttributeError, TypeError):
            pass
    if count:
        lines.append(
            f"{count} more test{'s' * (count != 1)} ({points:g} points) are run by the autograder only."
        )
    return "\n".join(lines)


def grade_topic(topic: str, submission: str | os.PathLike | None = None) -> GradeReport:
    """Grade ``topic`` on its visible tests, print the table and return the report.

    ``submission`` defaults to ``$LABKIT_SUBMISSION``, else ``exercises/``.
    """
    report = grade(submission, [topic], visibility={"visible"})
    print(check_summary(report, topic))
    return report


def check(topic: str, submission: str | os.PathLike | None = None) -> None:
    """Grade ``topic`` on its visible tests and print the table; return None.

    A notebook's last expression is shown as ``Out[]``: returning the report put a
    ``GradeReport(...)`` repr under every table. :func:`grade_topic` returns it.
    ``submission`` defaults to ``$LABKIT_SUBMISSION``, else ``exercises/``.
    """
    grade_topic(topic, submission)
