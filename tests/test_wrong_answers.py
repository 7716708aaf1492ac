# labkit: instructor-only
"""Every typical wrong answer gets the feedback written for it, isolated and in-process alike.

The wrong answers are patches of the reference in ``tests/fixtures/wrong/<topic>/``
(see :mod:`labkit.grading.wrong_answers`). Graded in the student worker (how students are
graded) and in-process (``LABKIT_ISOLATION=0``), a fixture must fail exactly the tests it
lists, with feedback that matches, and pass every other test, with the same verdicts both ways.

By default a fixture is graded on the tests its patch can change
(:func:`~labkit.grading.wrong_answers.reached_tests`, hidden ones included): the others run
the reference's own code. It is graded in-process on all of them and isolated on the ones it
expects to fail (the feedback a student reads), and a quarter of the fixtures, a different
quarter on each commit (:func:`rotation`), isolated on all of them as well: four commits in a
row grade every fixture both ways on every test it reaches. The ``full`` tier (``pytest -m
full``) grades every fixture on every test of its topic, both ways, as a student's submission
is graded.

The gradings share one fork server per topic (:func:`labkit.grading.forkserver.kept`): each
pytest run is forked from a process that has already imported the topic.
"""

from __future__ import annotations

import os
import subprocess

import pytest

from labkit.grading import forkserver, wrong_answers
from labkit.grading.runner import collect, grade, graded_topics

#: time limits are stretched here: the suite grades two fixtures at once on two cores, each
#: next to a student worker, and a correct function must never race its limit
TIME_SCALE = 2.0
MODES = ("isolated", "in-process")
ANSWERS = [answer for topic in graded_topics() for answer in wrong_answers.load(topic)]
#: every ROTATION-th fixture is graded both ways on every test it reaches (see rotation)
ROTATION = 4


def rotation() -> int:
    """Which quarter of the fixtures is graded both ways on every test it reaches:
    ``$LABKIT_ROTATION``, else the number of commits of the checkout (each commit the next
    quarter), else 0."""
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


BOTH_WAYS = {a.label for i, a in enumerate(ANSWERS) if i % ROTATION == rotation()}


@pytest.fixture(scope="module", autouse=True)
def _fork_servers():
    """One fork server per topic for all of this module's gradings (in each xdist worker)."""
    with forkserver.kept():
        yield


def test_every_topic_has_ten_wrong_answers():
    counts = {topic: len(wrong_answers.load(topic)) for topic in graded_topics()}
    assert all(count >= 10 for count in counts.values()), counts


def _scale(answer) -> float:
    return answer.time_scale or TIME_SCALE


def _check(answer, folder, selections: dict[str, list[str] | None]) -> None:
    """Grade ``answer`` (built in ``folder``) in each mode of ``selections`` ("isolated",
    "in-process") on the tests it names (None: all); every report must be as the fixture
    expects, and the verdicts of the tests graded both ways must agree."""
    reports = {
        mode: grade(
            folder,
            [answer.topic],
            isolate=mode == "isolated",
            processes=1,
            time_scale=_scale(answer),
            select=names,
        )
        for mode, names in selections.items()
        if names is None or names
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
    both = set.intersection(*(set(v) for v in verdicts))
    assert all({n: v[n] for n in both} == {n: verdicts[0][n] for n in both} for v in verdicts)


@pytest.mark.long
@pytest.mark.parametrize("answer", ANSWERS, ids=lambda a: a.label)
def test_wrong_answer_gets_its_feedback(answer, tmp_path):
    # collected at the scale grade() collects them at: one collection per topic and scale
    tests = [t.name for t in collect([answer.topic], time_scale=_scale(answer))]
    reached = wrong_answers.reached_tests(answer, tests)
    failing = [name for name in reached if name.partition("[")[0] in answer.expect]
    folder = wrong_answers.build(answer, tmp_path / answer.name)
    isolated = reached if answer.label in BOTH_WAYS else failing
    _check(answer, folder, {"in-process": reached, "isolated": isolated})


@pytest.mark.full
@pytest.mark.long
@pytest.mark.parametrize("answer", ANSWERS, ids=lambda a: a.label)
def test_wrong_answer_on_every_test_both_ways(answer, tmp_path):
    _check(answer, wrong_answers.build(answer, tmp_path / answer.name), dict.fromkeys(MODES))
