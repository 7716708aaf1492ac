# labkit: instructor-only
"""Every typical wrong answer gets the feedback written for it, isolated and in-process alike.

The wrong answers are patches of the reference in ``tests/fixtures/wrong/<topic>/``
(see :mod:`labkit.grading.wrong_answers`). Each is graded twice: in the student worker
(how students are graded) and in-process (``LABKIT_ISOLATION=0``). Both must fail exactly
the tests the fixture lists, with feedback that matches, and pass every other test.

By default a fixture is graded on the tests its patch can change
(:func:`~labkit.grading.wrong_answers.reached_tests`, hidden ones included): the others run
the reference's own code. The in-process half runs for a quarter of the fixtures, a
different quarter on each commit (:func:`rotation`), so four commits in a row compare every
fixture both ways. The ``full`` tier (``pytest -m full``) grades every fixture on every test
of its topic, both ways, as a student's submission is graded.
"""

from __future__ import annotations

import os
import subprocess

import pytest

from labkit.grading import wrong_answers
from labkit.grading.runner import collect, grade, graded_topics

#: time limits are stretched here: the suite grades two fixtures at once on two cores, each
#: next to a student worker, and a correct function must never race its limit
TIME_SCALE = 2.0
ANSWERS = [answer for topic in graded_topics() for answer in wrong_answers.load(topic)]
#: the in-process comparison runs for every ROTATION-th fixture (see rotation)
ROTATION = 4


def rotation() -> int:
    """Which quarter of the fixtures is also graded in-process: ``$LABKIT_ROTATION``, else the
    number of commits of the checkout (each commit the next quarter), else 0."""
    value = os.environ.get("LABKIT_ROTATION", "").strip()
    if value:
        return int(value) % ROTATION
    try:
        count = subprocess.run(
            ["git", "rev-list", "--count", "HEAD"],
            cwd=os.path.dirname(__file__),
            capture_output=True,
            text=True,
            timeout=30,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return 0
    return int(count) % ROTATION if count.isdigit() else 0


IN_PROCESS = {a.label for i, a in enumerate(ANSWERS) if i % ROTATION == rotation()}


def test_every_topic_has_ten_wrong_answers():
    counts = {topic: len(wrong_answers.load(topic)) for topic in graded_topics()}
    assert all(count >= 10 for count in counts.values()), counts


def _scale(answer) -> float:
    return answer.time_scale or TIME_SCALE


def _check(answer, folder, select=None, in_process: bool = True) -> None:
    modes = (("isolated", True), ("in-process", False))[: 2 if in_process else 1]
    reports = {
        mode: grade(
            folder,
            [answer.topic],
            isolate=isolate,
            processes=1,
            time_scale=_scale(answer),
            select=select,
        )
        for mode, isolate in modes
    }
    problems = [
        f"[{mode}] {problem}"
        for mode, report in reports.items()
        for problem in wrong_answers.check_answer(answer, report)
    ]
    died = [
        mode
        for mode, report in reports.items()
        if "process died" in report.log + "".join(r.feedback for r in report.results)
    ]
    logs = "".join(
        f"\n--- [{mode}] the end of pytest's output:\n{reports[mode].log[-4000:]}" for mode in died
    )
    assert not problems, "\n".join(problems) + logs
    verdicts = [{r.test.name: r.passed for r in report.results} for report in reports.values()]
    assert all(v == verdicts[0] for v in verdicts)


@pytest.mark.long
@pytest.mark.parametrize("answer", ANSWERS, ids=lambda a: a.label)
def test_wrong_answer_gets_its_feedback(answer, tmp_path):
    # collected at the scale grade() collects them at: one collection per topic and scale
    tests = [t.name for t in collect([answer.topic], time_scale=_scale(answer))]
    reached = wrong_answers.reached_tests(answer, tests)
    folder = wrong_answers.build(answer, tmp_path / answer.name)
    _check(answer, folder, reached, in_process=answer.label in IN_PROCESS)


@pytest.mark.full
@pytest.mark.long
@pytest.mark.parametrize("answer", ANSWERS, ids=lambda a: a.label)
def test_wrong_answer_on_every_test_both_ways(answer, tmp_path):
    _check(answer, wrong_answers.build(answer, tmp_path / answer.name))
