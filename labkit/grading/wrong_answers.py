"""Typical wrong answers, and the feedback each must get: one way to build them for every topic.

A wrong answer is a *patch* (see :mod:`labkit.grading.patch`) of
``solutions/<topic>.py``, kept in ``tests/fixtures/wrong/<topic>/<name>.py``:
the faulty function(s) only, so it stays in step with the reference. Its module
docstring says what the mistake is and which graded tests it must fail, with
a regular expression the feedback of each must match::

    \"\"\"steer returns a (2, 1) column instead of a (2,) point.

    expect:
        test_steer: must return a \\(2,\\) array
    \"\"\"

A fixture whose mistake is a hang may add a line ``time scale: 0.5`` (before ``expect:``):
the factor on the time limits it is graded with in the suite, so that the wait for the
limit it must reach is short.

Every graded test of the topic that is not listed must pass — a wrong
function costs its own tests (the trees that call ``steer`` are graded with
the grader's), and where another test must use the submission's own, that
test's feedback names it ("fix prm_roadmap first"). :func:`check_answer`
grades the submission (all tests, hidden ones included) and returns what does
not hold, empty when the fixture gets exactly the feedback it expects.

From a terminal, to see the table a student would get::

    python -m labkit.grading.wrong_answers planning [NAME ...] [--in-process]
"""

from __future__ import annotations

import argparse
import ast
import functools
import re
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from labkit.grading import reach
from labkit.grading.patch import apply_patch
from labkit.submission import ROOT

__all__ = [
    "FIXTURES",
    "WrongAnswer",
    "build",
    "changed",
    "check_answer",
    "load",
    "main",
    "reached_tests",
]

#: where the wrong answers live, relative to the repository root
FIXTURES = Path("tests") / "fixtures" / "wrong"
_EXPECT = re.compile(r"^\s*(?P<test>test_\w+)\s*:\s*(?P<pattern>.+?)\s*$")
_TIME_SCALE = re.compile(r"^\s*time scale:\s*(?P<scale>[0-9.]+)\s*$", re.I)


@dataclass(frozen=True)
class WrongAnswer:
    """One wrong answer: its patch, what is wrong, and the feedback expected per failing test."""

    topic: str
    name: str
    path: Path
    summary: str
    expect: dict[str, str]
    time_scale: float | None = None

    @property
    def label(self) -> str:
        return f"{self.topic}/{self.name}"


def _parse(topic: str, path: Path) -> WrongAnswer:
    text = path.read_text()
    doc = ast.get_docstring(ast.parse(text, str(path))) or ""
    lines = doc.splitlines()
    summary = lines[0].strip() if lines else ""
    expect: dict[str, str] = {}
    inside, scale = False, None
    for line in lines[1:]:
        if not inside and (found := _TIME_SCALE.match(line)):
            scale = float(found["scale"])
            continue
        if line.strip().lower() == "expect:":
            inside = True
            continue
        if inside and line.strip():
            match = _EXPECT.match(line)
            if match is None:
                raise ValueError(
                    f"{path}: an expect line must read 'test_name: regex', got {line.strip()!r}"
                )
            expect[match["test"]] = match["pattern"]
    if not summary or not expect:
        raise ValueError(
            f"{path}: the docstring needs a first line (the mistake) and an 'expect:' block"
        )
    return WrongAnswer(topic, path.stem, path, summary, expect, scale)


def load(topic: str, root: Path = ROOT) -> list[WrongAnswer]:
    """The wrong answers of ``topic`` (sorted by name)."""
    folder = Path(root) / FIXTURES / topic
    return [_parse(topic, p) for p in sorted(folder.glob("*.py")) if not p.stem.startswith("_")]


def _patched(answer: WrongAnswer, root: Path) -> tuple[str, str]:
    reference = (Path(root) / "solutions" / f"{answer.topic}.py").read_text()
    return reference, apply_patch(reference, answer.path.read_text(), str(answer.path))


def build(answer: WrongAnswer, folder: Path, root: Path = ROOT) -> Path:
    """Write the submission (``<folder>/<topic>.py``) of ``answer``; the folder."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{answer.topic}.py").write_text(_patched(answer, root)[1])
    return folder


def changed(answer: WrongAnswer, root: Path = ROOT) -> frozenset[str]:
    """The reference's top-level names that ``answer``'s patch changes, and every function of
    the module that names one (:func:`labkit.grading.reach.affected`)."""
    return _affected(*_patched(answer, root))


@functools.lru_cache(maxsize=256)
def _affected(reference: str, patched: str) -> frozenset[str]:
    """:func:`labkit.grading.reach.affected` once per patch (40 ms; the suite asks once to
    deal the fixtures into quarters and once more to grade each)."""
    return reach.affected(reference, patched)


@functools.lru_cache(maxsize=16)
def _graded_reach(source: str) -> dict[str, frozenset[str]]:
    """:func:`labkit.grading.reach.graded_reach` once per source (0.2 s for a topic's tests;
    the suite asks once per fixture)."""
    return reach.graded_reach(source)


def reached_tests(answer: WrongAnswer, tests: Sequence[str], root: Path = ROOT) -> list[str]:
    """The names among ``tests`` (the topic's graded tests) that ``answer`` can change: those
    whose code reaches a function the patch changes (:func:`labkit.grading.reach.select`).
    Raises ``ValueError`` when a test the fixture expects to fail is not among them (the
    reading of the sources missed a way in: grade that fixture on every test)."""
    source = (Path(root) / "tests" / "graded" / f"test_{answer.topic}.py").read_text()
    picked = reach.select(tests, _graded_reach(source), changed(answer, root))
    missed = sorted(set(answer.expect) - {t.partition("[")[0] for t in picked})
    if missed:
        raise ValueError(
            f"{answer.label}: expects {', '.join(missed)} to fail, but its code reaches no "
            "function the patch changes (labkit.grading.reach)"
        )
    return picked


def check_answer(answer: WrongAnswer, report) -> list[str]:
    """What in ``report`` (a :class:`~labkit.grading.runner.GradeReport`) differs from what
    ``answer`` expects; empty when every listed test fails with matching feedback and every
    other test passes."""
    problems = []
    tests = [r.test for r in report.results] + list(report.not_run)
    seen = {t.name.partition("[")[0] for t in tests}
    for name in sorted(set(answer.expect) - seen):
        problems.append(f"{answer.label}: expects {name}, which the topic has no test of")
    for result in report.results:
        base = result.test.name.partition("[")[0]
        pattern = answer.expect.get(base)
        if pattern is None and not result.passed:
            problems.append(
                f"{answer.label}: {result.test.name} should pass but failed: {result.feedback}"
            )
        elif pattern is not None and result.passed:
            problems.append(f"{answer.label}: {result.test.name} should fail but passed")
        elif pattern is not None and not re.search(pattern, result.feedback, re.S):
            problems.append(
                f"{answer.label}: {result.test.name}: feedback does not match {pattern!r}: "
                f"{result.feedback}"
            )
    return problems


def main(argv: Sequence[str] | None = None) -> int:
    """Grade wrong answers and print their tables and what does not hold."""
    from labkit.grading.runner import grade

    parser = argparse.ArgumentParser(prog="python -m labkit.grading.wrong_answers")
    parser.add_argument("topic")
    parser.add_argument("names", nargs="*", help="wrong answers to grade (default: all)")
    parser.add_argument("--in-process", action="store_true", help="grade with LABKIT_ISOLATION=0")
    args = parser.parse_args(argv)
    answers = [a for a in load(args.topic) if not args.names or a.name in args.names]
    failures = 0
    for answer in answers:
        with tempfile.TemporaryDirectory(prefix=f"labkit-wrong-{answer.name}-") as tmp:
            report = grade(build(answer, Path(tmp)), [answer.topic], isolate=not args.in_process)
        problems = check_answer(answer, report)
        failures += bool(problems)
        print(f"== {answer.label}: {answer.summary}")
        print(report.table(full=True))
        print("\n".join(problems) if problems else "as expected")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
