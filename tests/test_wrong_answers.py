# labkit: instructor-only
"""Every typical wrong answer gets the feedback written for it, isolated and in-process alike.

The wrong answers are patches of the reference in ``tests/fixtures/wrong/<topic>/``
(see :mod:`labkit.grading.wrong_answers`). Graded in the student worker (how students are
graded) and in-process (``LABKIT_ISOLATION=0``), a fixture must fail exactly the tests it
lists, with feedback that matches, and pass every other test, with the same verdicts both ways.

By default a fixture is graded on the tests its patch can change
(:func:`~labkit.grading.wrong_answers.reached_tests`, hidden ones included): the others run
the reference's own code. Every fixture is graded both ways on the tests it expects to fail
(the feedback a student reads). A quarter of the fixtures, a different quarter on each commit
(:func:`turn`), is graded both ways on every test it reaches as well, the tests it must pass
included: four commits in a row grade every fixture both ways on every test it reaches.

The tests a fixture reaches but must pass (an ``ars`` run graded with the grader's
``ars_step``) are the same for every fixture that changes the same functions, and they cost
the most (four ARS runs, 22 s). Such a *group* (:func:`group`) has them graded in-process on
every commit by one fixture: its member in this commit's quarter, or, where none is, the
member whose turn it is. So every commit grades, for each set of changed functions, the
tests one fixture that changes them must pass, and every fixture on all of them within four
commits. The ``full`` tier (``pytest -m full``) grades every fixture on every test of its
topic, both ways, as a student's submission is graded.

The gradings share one fork server per topic (:func:`labkit.grading.forkserver.kept`): each
pytest run is forked from a process that has already imported the topic.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
from pathlib import Path

import pytest

from labkit.grading import forkserver, wrong_answers
from labkit.grading.runner import collect, grade, graded_topics

#: time limits are stretched here: the suite grades two fixtures at once on two cores, each
#: next to a student worker, and a correct function must never race its limit
TIME_SCALE = 2.0
MODES = ("isolated", "in-process")
ANSWERS = [answer for topic in graded_topics() for answer in wrong_answers.load(topic)]
#: every ROTATION-th fixture is graded both ways on every test it reaches (see turn)
ROTATION = 4


@functools.cache
def turn() -> int:
    """This run's turn in every rotation: ``$LABKIT_ROTATION``, else the number of commits of
    the checkout (each commit the next turn), else 0."""
    value = os.environ.get("LABKIT_ROTATION", "").strip()
    if value:
        return int(value)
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
    return int(count) if count.isdigit() else 0


#: seconds per graded test on the reference (scripts/time_graded_tests.py writes it)
DURATIONS = json.loads(
    (Path(__file__).parent / "fixtures" / "wrong" / "durations.json").read_text()
)


def weight(answer) -> float:
    """What a commit's quarter adds by holding ``answer``, in seconds of the reference: the
    tests it reaches but must pass (those it must fail are graded both ways on every commit),
    and a second for the runs they need (a forked pytest run takes 0.3-0.5 s)."""
    times = DURATIONS.get(answer.topic, {})
    reached = wrong_answers.reached_tests(answer, list(times))
    return 1.0 + sum(times[name] for name in reached if name not in answer.expect)


@functools.cache
def weights() -> dict[str, float]:
    """:func:`weight` of every fixture, by label."""
    return {answer.label: weight(answer) for answer in ANSWERS}


@functools.cache
def _quarters() -> dict[str, int]:
    """Each fixture's quarter: the costliest first, each into the quarter that weighs least so
    far (and, among equals, the one with fewest). Dealt in their order instead, both ARS
    groups had a member in two quarters of the four (each four ARS runs more, both ways), and
    a clean-clone CI run took 849 s on one commit and 963 s three commits later."""
    loads, counts, quarters = [0.0] * ROTATION, [0] * ROTATION, {}
    for label, cost in sorted(weights().items(), key=lambda item: (-item[1], item[0])):
        lightest = min(range(ROTATION), key=lambda k: (loads[k], counts[k], k))
        quarters[label] = lightest
        loads[lightest] += cost
        counts[lightest] += 1
    return quarters


@functools.cache
def quarter(at: int) -> frozenset[str]:
    """The fixtures graded both ways on every test they reach at turn ``at``."""
    return frozenset(label for label, q in _quarters().items() if q == at % ROTATION)


BOTH_WAYS = quarter(turn())


@functools.cache
def _groups(topic: str) -> dict[str, tuple[str, ...]]:
    """Per fixture label of ``topic``, its group's labels."""
    groups: dict[frozenset[str], tuple[str, ...]] = {}
    for answer in wrong_answers.load(topic):
        key = wrong_answers.changed(answer)
        groups[key] = (*groups.get(key, ()), answer.label)
    return {label: members for members in groups.values() for label in members}


def group(answer) -> tuple[str, ...]:
    """The labels of the fixtures of ``answer``'s topic that change the same functions
    (:func:`~labkit.grading.wrong_answers.changed`): they reach the same tests."""
    return _groups(answer.topic)[answer.label]


def grades_what_it_must_pass(answer, at: int) -> bool:
    """Whether the run at turn ``at`` grades ``answer`` on the reached tests it must pass: a
    fixture of that turn's quarter always; else the member of its group whose turn it is,
    where no member of the group is in the quarter."""
    both_ways = quarter(at)
    if answer.label in both_ways:
        return True
    members = group(answer)
    if any(label in both_ways for label in members):
        return False
    return members[at % len(members)] == answer.label


@pytest.fixture(scope="module", autouse=True)
def _fork_servers():
    """One fork server per topic for all of this module's gradings (in each xdist worker)."""
    with forkserver.kept():
        yield


def test_every_topic_has_ten_wrong_answers():
    counts = {topic: len(wrong_answers.load(topic)) for topic in graded_topics()}
    assert all(count >= 10 for count in counts.values()), counts


@pytest.mark.long  # reads every fixture's changes: 3 s
def test_every_commit_grades_each_group_on_what_it_must_pass():
    """Each turn, one fixture or more of every group; within ROTATION turns, every fixture."""
    for at in range(ROTATION):
        for answer in ANSWERS:
            members = [a for a in ANSWERS if a.label in group(answer)]
            assert any(grades_what_it_must_pass(a, at) for a in members), (at, answer.label)
    for answer in ANSWERS:
        assert any(grades_what_it_must_pass(answer, at) for at in range(ROTATION)), answer.label
    loads = [sum(weights()[label] for label in quarter(at)) for at in range(ROTATION)]
    assert max(loads) <= 1.1 * min(loads), loads  # every commit grades about as much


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
    in_process = reached if grades_what_it_must_pass(answer, turn()) else failing
    isolated = reached if answer.label in BOTH_WAYS else failing
    _check(answer, folder, {"in-process": in_process, "isolated": isolated})


@pytest.mark.full
@pytest.mark.long
@pytest.mark.parametrize("answer", ANSWERS, ids=lambda a: a.label)
def test_wrong_answer_on_every_test_both_ways(answer, tmp_path):
    _check(answer, wrong_answers.build(answer, tmp_path / answer.name), dict.fromkeys(MODES))
