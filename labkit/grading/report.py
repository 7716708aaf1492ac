"""What grading produces: the collected tests, their results, and the report of a submission
(a terminal table with the whole feedback, and Gradescope's ``results.json``)."""

from __future__ import annotations

import json
import os
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

from labkit.grading.feedback import truncate

__all__ = ["CollectedTest", "GradeReport", "GradingError", "TestResult"]


class GradingError(RuntimeError):
    """The graded tests themselves could not be collected or run (not the submission's fault)."""


@dataclass(frozen=True)
class CollectedTest:
    """A graded test as the collection saw it."""

    nodeid: str
    topic: str
    name: str
    description: str
    points: float
    visibility: str
    time_limit: float

    @property
    def title(self) -> str:
        """The name shown to students: ``topic: description`` (or the test's name)."""
        return f"{self.topic}: {self.description or self.name}"


@dataclass(frozen=True)
class TestResult:
    """The outcome of one graded test."""

    __test__ = False  # not a pytest test class

    test: CollectedTest
    passed: bool
    feedback: str
    duration: float

    @property
    def score(self) -> float:
        return self.test.points if self.passed else 0.0


@dataclass
class GradeReport:
    """The grade of one submission: per-test results and the tests that were not run."""

    submission: str
    results: list[TestResult]
    not_run: list[CollectedTest] = field(default_factory=list)
    execution_time: float = 0.0
    log: str = ""
    #: what the grader says about the submission's files (a misnamed file graded as which
    #: topic), above the table and at the top of Gradescope's ``output``
    notes: tuple[str, ...] = ()

    @property
    def score(self) -> float:
        return sum(result.score for result in self.results)

    @property
    def max_score(self) -> float:
        return sum(result.test.points for result in self.results)

    def __repr__(self) -> str:
        return f"GradeReport(score={self.score:g}, max_score={self.max_score:g}, tests={len(self.results)})"

    def table(self, width: int = 100, full: bool = True) -> str:
        """A plain-text table (test, points, max, the first line of the feedback) and, with
        ``full``, every failed test's whole feedback below it, wrapped to ``width``."""
        notes = [f"note: {note}" for note in self.notes]
        if notes:
            return "\n".join([*notes, "", self._table(width, full)])
        return self._table(width, full)

    def _table(self, width: int, full: bool) -> str:
        if not self.results:
            return "no tests were run"
        name_width = max(len(r.test.name) for r in self.results) + 2
        lines = [f"{'test':<{name_width}}{'points':>7}{'max':>5}  feedback"]
        room = max(20, width - name_width - 14)
        for topic in dict.fromkeys(r.test.topic for r in self.results):
            lines.append(f"[{topic}]")
            for r in (r for r in self.results if r.test.topic == topic):
                first = (r.feedback.splitlines() or [""])[0] if not r.passed else "ok"
                if full and len(first) > room:
                    first = first[: room - 12].rstrip() + " … (below)"
                lines.append(
                    f"  {r.test.name:<{name_width - 2}}{r.score:>7g}{r.test.points:>5g}  {first}"
                )
        lines.append(f"{'total':<{name_width}}{self.score:>7g}{self.max_score:>5g}")
        failed = [r for r in self.results if not r.passed]
        if full and failed:
            lines += ["", "What to fix:"]
            for r in failed:
                lines.append(f"- {r.test.name} ({r.test.topic}, {r.test.points:g} points):")
                for paragraph in r.feedback.splitlines() or [""]:
                    lines += textwrap.wrap(
                        paragraph, width, initial_indent="    ", subsequent_indent="    "
                    ) or [""]
        return "\n".join(lines)

    def to_gradescope(self) -> dict:
        """Gradescope's ``results.json`` structure."""
        tests = []
        for r in self.results:
            output = r.test.description or r.test.name
            if not r.passed:
                output = f"{output}\n{r.feedback}" if r.test.description else r.feedback
            tests.append(
                {
                    "name": r.test.title,
                    "score": r.score,
                    "max_score": r.test.points,
                    "output": truncate(output),
                    "visibility": r.test.visibility,
                }
            )
        return {
            "score": self.score,
            "execution_time": round(self.execution_time, 3),
            "output": "\n".join([*self.notes, f"{self.score:g} / {self.max_score:g} points"]),
            "tests": tests,
        }

    def write_gradescope(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_gradescope(), indent=2) + "\n")
        return path
