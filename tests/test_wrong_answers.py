# labkit: instructor-only
"""Every typical wrong answer gets the feedback written for it, isolated and in-process alike.

The wrong answers are patches of the reference in ``tests/fixtures/wrong/<topic>/``
(see :mod:`labkit.grading.wrong_answers`). Each is graded on all tests of its
topic, hidden ones included, twice: in the student worker (how students are
graded) and in-process (``LABKIT_ISOLATION=0``). Both must fail exactly the
tests the fixture lists, with feedback that matches, and pass every other test.
"""

from __future__ import annotations

import pytest

from labkit.grading import wrong_answers
from labkit.grading.runner import grade, graded_topics

#: time limits are stretched here: the suite grades two fixtures at once on two cores, each
#: next to a student worker, and a correct function must never race its limit
TIME_SCALE = 2.0
ANSWERS = [answer for topic in graded_topics() for answer in wrong_answers.load(topic)]


def test_every_topic_has_ten_wrong_answers():
    counts = {topic: len(wrong_answers.load(topic)) for topic in graded_topics()}
    assert all(count >= 10 for count in counts.values()), counts


@pytest.mark.parametrize("answer", ANSWERS, ids=lambda a: a.label)
def test_wrong_answer_gets_its_feedback_both_ways(answer, tmp_path):
    folder = wrong_answers.build(answer, tmp_path / answer.name)
    reports = {
        mode: grade(folder, [answer.topic], isolate=isolate, processes=1, time_scale=TIME_SCALE)
        for mode, isolate in (("isolated", True), ("in-process", False))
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
    verdicts = {
        mode: {r.test.name: r.passed for r in report.results} for mode, report in reports.items()
    }
    assert verdicts["isolated"] == verdicts["in-process"]
