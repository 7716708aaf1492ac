"""The autograder: which implementation runs, the plugin's feedback, the runner's scores.

Grading runs in subprocesses (as it does for real); the fault fixtures in
``tests/fixtures/submissions/`` are patches that each break one function of
the warm-up (applied to ``solutions/warmup.py`` by :func:`fixture_submission`),
and exactly the tests of that function must fail, with the feedback a student
should see. Typical wrong answers are in ``tests/fixtures/wrong/`` (graded by
``tests/test_wrong_answers.py``); the adversarial fixtures are in
``tests/test_isolation.py``.
"""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

import labkit
from labkit import submission
from labkit.grading import grade_topic, runner
from labkit.grading.cli import main
from labkit.grading.patch import apply_patch
from labkit.grading.runner import collect, grade
from labkit.submission import ROOT, SubmissionError

FIXTURES = ROOT / "tests" / "fixtures" / "submissions"
#: graded test name prefix → the function of the warm-up it grades
FUNCTION_OF = {
    "test_fk_": "panda_fk",
    "test_jacobian_": "numerical_jacobian",
    "test_gravity_": "gravity_compensation",
}
#: fixture → (faulted function, feedback every one of its tests must give); {line} is the
#: line of the built submission that holds the statement in FAULT_LINES
FAULTS = {
    "raises": (
        "panda_fk",
        r"your code raised ValueError: shapes \(3,\) and \(7,\) not aligned.*\(warmup\.py, line {line}\)",
    ),
    "wrong_shape": (
        "numerical_jacobian",
        r"numerical_jacobian must return a \(\d, \d\) array, got shape \(\d, \d\)",
    ),
    "nan": ("gravity_compensation", r"the result of gravity_compensation contains NaN"),
    "loop": (  # the first of its tests in a grading process waits for its limit, the rest not
        "gravity_compensation",
        r"time limit of \d+(\.\d+)? s exceeded — an infinite loop\? When it was reached, "
        r"gravity_compensation was running.*\(warmup\.py, line \d+\)\."
        r"|gravity_compensation did not finish within the time limit of test_gravity_\w+ .*, "
        r"so it is not run again in this submission's other tests, to spare them the wait: "
        r"fix the endless loop in gravity_compensation first",
    ),
    "sys_exit": (
        "numerical_jacobian",
        r"your code called sys\.exit\(\) \(warmup\.py, line {line}\)",
    ),
    "os_exit": ("panda_fk", r"the Python process died while running this test: exit code 1"),
}
FAULT_LINES = {"raises": "return np.dot(offsets, q)", "sys_exit": "sys.exit(1)"}
#: the loop fixture runs under a fifth of the time limits, so that it costs seconds
LOOP_TIME_SCALE = 0.2


def fixture_submission(name: str, folder: Path) -> Path:
    """The submission of fixture ``name``: its patch applied to ``solutions/warmup.py``."""
    patch = FIXTURES / name / "warmup.py"
    folder.mkdir(parents=True, exist_ok=True)
    source = apply_patch(
        (ROOT / "solutions" / "warmup.py").read_text(), patch.read_text(), str(patch)
    )
    (folder / "warmup.py").write_text(source)
    return folder


def _line_of(source: str, text: str) -> int:
    return next(i for i, line in enumerate(source.splitlines(), 1) if text in line)


def _function(test_name: str) -> str:
    return next(
        function for prefix, function in FUNCTION_OF.items() if test_name.startswith(prefix)
    )


def _outcomes(report) -> list[tuple[str, bool, str]]:
    return [(r.test.nodeid, r.passed, r.feedback) for r in report.results]


# -------------------------------------------------------- which implementation runs
def test_exercise_picks_the_source(monkeypatch):
    monkeypatch.setenv("LABKIT_SUBMISSION", "solutions")
    assert Path(labkit.exercise("warmup").__file__) == ROOT / "solutions" / "warmup.py"
    monkeypatch.delenv("LABKIT_SUBMISSION")
    assert Path(labkit.exercise("warmup").__file__) == ROOT / "exercises" / "warmup.py"
    monkeypatch.setenv("LABKIT_SUBMISSION", str(FIXTURES / "nan"))
    module = labkit.exercise("warmup")
    assert (
        module.__name__.startswith("_labkit_submission_") and module.__name__ != "exercises.warmup"
    )
    assert np.isnan(module.gravity_compensation(None, np.zeros(7))).all()


def test_exercise_errors_are_clear(monkeypatch, tmp_path):
    with pytest.raises(ValueError, match="unknown topic 'nope'; valid topics: .*warmup"):
        labkit.exercise("nope")
    monkeypatch.setenv("LABKIT_SUBMISSION", str(tmp_path / "missing"))
    with pytest.raises(SubmissionError, match="no such directory"):
        labkit.exercise("warmup")
    monkeypatch.setenv("LABKIT_SUBMISSION", str(tmp_path))
    with pytest.raises(SubmissionError, match=r"the submission has no warmup\.py"):
        labkit.exercise("warmup")
    (tmp_path / "warmup.py").write_text("import numpy as np\n\ndef panda_fk(q)\n    return q\n")
    with pytest.raises(SubmissionError, match=r"syntax error in warmup\.py, line 3"):
        labkit.exercise("warmup")
    (tmp_path / "warmup.py").write_text("import numpy as np\nimport not_a_module_of_labkit\n")
    with pytest.raises(SubmissionError, match=r"ModuleNotFoundError.*\(warmup\.py, line 2\)"):
        labkit.exercise("warmup")
    (tmp_path / "warmup.py").write_text("import sys\nsys.exit(3)\n")
    with pytest.raises(SubmissionError, match=r"called sys\.exit\(\)"):
        labkit.exercise("warmup")


def test_exercise_reloads_an_edited_file(monkeypatch, tmp_path):
    monkeypatch.setenv("LABKIT_SUBMISSION", str(tmp_path))
    (tmp_path / "warmup.py").write_text("def panda_fk(q):\n    return 1\n")
    first = labkit.exercise("warmup")
    assert first.panda_fk(None) == 1
    assert labkit.exercise("warmup") is first
    (tmp_path / "warmup.py").write_text("def panda_fk(q):\n    return 2\n")
    again = labkit.exercise("warmup")
    assert again is first and first.panda_fk(None) == 2  # a notebook's reference sees the edit
    (tmp_path / "warmup.py").write_text("def panda_fk(q):\n    return 3 +\n")
    with pytest.raises(SubmissionError, match="syntax error"):
        labkit.exercise("warmup")
    (tmp_path / "warmup.py").write_text("def panda_fk(q):\n    return 3\n")
    assert labkit.exercise("warmup") is first and first.panda_fk(None) == 3  # still the same module


def test_stub_message_is_one_line(monkeypatch):
    monkeypatch.delenv("LABKIT_SUBMISSION", raising=False)
    stub = labkit.exercise("warmup")
    with pytest.raises(NotImplementedError) as caught:
        stub.numerical_jacobian(np.sin, np.zeros(1))
    line = submission.not_implemented_line(caught.value)
    assert (
        line
        == "warmup.numerical_jacobian is not implemented yet: implement it in exercises/warmup.py"
    )
    with pytest.raises(NotImplementedError) as caught:
        stub.panda_fk(np.zeros(7))
    assert submission.not_implemented_line(caught.value).startswith(
        "warmup.panda_fk is not implemented yet: implement it in exercises/warmup.py (hint: "
    )
    assert submission.not_implemented_line(NotImplementedError("elsewhere")) is None


def test_ipython_shows_one_line(monkeypatch, capsys, tmp_path):
    interactiveshell = pytest.importorskip("IPython.core.interactiveshell")
    from traitlets.config import Config

    monkeypatch.delenv("LABKIT_SUBMISSION", raising=False)
    monkeypatch.setenv("IPYTHONDIR", str(tmp_path))
    config = Config()
    config.HistoryManager.enabled = False
    shell = interactiveshell.InteractiveShell.instance(config=config)
    try:
        submission._install_ipython_handler()
        submission._install_ipython_handler()  # once only
        assert shell.custom_exceptions == (NotImplementedError,)
        shell.run_cell(
            "import labkit, numpy as np\nlabkit.exercise('warmup').panda_fk(np.zeros(7))"
        )
        out = capsys.readouterr()
        text = out.out + out.err
        assert "warmup.panda_fk is not implemented yet: implement it in exercises/warmup.py" in text
        assert "Traceback" not in text
        shell.run_cell("raise NotImplementedError('not a stub')")
        assert "not a stub" in capsys.readouterr().out
    finally:
        interactiveshell.InteractiveShell.clear_instance()


# ----------------------------------------------------------------- grading
def test_collection_is_independent_of_the_submission():
    tests = collect(["warmup"])
    assert len(tests) == len({t.nodeid for t in tests}) >= 9
    assert {t.visibility for t in tests} == {"visible", "hidden"}
    assert all(t.points > 0 and t.time_limit > 0 for t in tests)
    assert all(t.name.startswith(tuple(FUNCTION_OF)) for t in tests)


@pytest.mark.long  # grades the warm-up twice, isolated and through the command line: 7 s
def test_solutions_get_full_marks_deterministically(tmp_path):
    report = grade("solutions", ["warmup"])
    failed = [(r.test.name, r.feedback) for r in report.results if not r.passed]
    assert not failed, failed
    assert report.score == report.max_score == sum(t.points for t in collect(["warmup"]))
    # again, through the command line, with Gradescope's results.json
    out = tmp_path / "results.json"
    assert main(["grade", "solutions", "--topic", "warmup", "--out", str(out)]) == 0
    results = json.loads(out.read_text())
    assert set(results) >= {"score", "execution_time", "tests"}
    assert results["score"] == report.score == sum(t["score"] for t in results["tests"])
    assert [(t["name"], t["score"], t["max_score"], t["visibility"]) for t in results["tests"]] == [
        (r.test.title, r.score, r.test.points, r.test.visibility) for r in report.results
    ]
    for entry in results["tests"]:
        assert set(entry) == {"name", "score", "max_score", "output", "visibility"}
        assert isinstance(entry["output"], str) and len(entry["output"]) <= 2000
        assert entry["visibility"] in ("visible", "hidden", "after_due_date", "after_published")
    assert len({t["name"] for t in results["tests"]}) == len(results["tests"])


def test_stubs_complete_with_zero_points():
    report = grade("exercises", ["warmup"])
    assert report.score == 0 and report.max_score > 0
    assert len(report.results) == len(collect(["warmup"]))
    for r in report.results:
        function = _function(r.test.name)
        assert r.feedback.startswith(
            f"not implemented: implement {function} in exercises/warmup.py"
        ), r


#: the faults that wait for a limit or a process's end (4-7 s each): the quick tier skips them
SLOW_FAULTS = ("loop", "os_exit")


@pytest.mark.parametrize(
    "fault",
    [pytest.param(f, marks=pytest.mark.long) if f in SLOW_FAULTS else f for f in sorted(FAULTS)],
)
def test_a_fault_costs_only_its_function(fault, tmp_path):
    faulted, feedback = FAULTS[fault]
    scale = LOOP_TIME_SCALE if fault == "loop" else 1.0
    folder = fixture_submission(fault, tmp_path / fault)
    if fault in FAULT_LINES:
        line = _line_of((folder / "warmup.py").read_text(), FAULT_LINES[fault])
        feedback = feedback.replace("{line}", str(line))
    report = grade(folder, ["warmup"], time_scale=scale)
    assert len(report.results) == len(collect(["warmup"]))
    for r in report.results:
        if _function(r.test.name) == faulted:
            assert not r.passed and re.fullmatch(feedback, r.feedback), (r.test.name, r.feedback)
        else:
            assert r.passed, (r.test.name, r.feedback)
    lost = sum(r.test.points for r in report.results if _function(r.test.name) == faulted)
    assert report.score == report.max_score - lost


@pytest.mark.long
def test_a_loop_at_import_costs_one_time_limit(tmp_path):
    (tmp_path / "warmup.py").write_text("import numpy as np\n\nwhile True:\n    pass\n")
    for processes in (1, 2):  # one time limit per grading process, the rest fail fast
        report = grade(tmp_path, time_scale=LOOP_TIME_SCALE, processes=processes)
        timed_out = [r for r in report.results if r.feedback.startswith("time limit of")]
        assert len(timed_out) == processes, [r.feedback for r in report.results]
        for r in timed_out:
            assert re.fullmatch(
                r"time limit of \d+ s exceeded — an infinite loop\? When it was reached, "
                r"warmup\.py was being imported \(line [34]\)\.",  # the loop's two lines
                r.feedback,
            )
        for r in report.results:
            if r not in timed_out:
                assert r.feedback.startswith("importing warmup.py did not finish: time limit of"), (
                    r.feedback
                )
        assert report.score == 0


@pytest.mark.long
def test_watchdog_kills_what_the_time_limit_cannot_stop(tmp_path, monkeypatch):
    """A loop with SIGALRM ignored, and a thread that keeps the process alive after the last test."""
    """In-process grading (no student worker), where only the runner's watchdog helps."""
    patch = textwrap.dedent(
        """\
        import signal
        import threading
        import time

        threading.Thread(target=time.sleep, args=(3600,)).start()


        def panda_fk(q):
            signal.signal(signal.SIGALRM, signal.SIG_IGN)
            while True:
                pass
        """
    )
    reference = (ROOT / "solutions" / "warmup.py").read_text()
    (tmp_path / "warmup.py").write_text(apply_patch(reference, patch))
    monkeypatch.setattr(runner, "WATCHDOG_GRACE", 0.5)
    monkeypatch.setattr(runner, "EXIT_GRACE", 0.5)
    chosen = {"test_fk_homogeneous_transform", "test_jacobian_shape_and_values"}
    tests = [t for t in collect(["warmup"], time_scale=LOOP_TIME_SCALE) if t.name in chosen]
    results, _ = runner._run(tests, str(tmp_path), ROOT, LOOP_TIME_SCALE, isolate=False)
    by_name = {r.test.name: r for r in results.values()}
    assert not by_name["test_fk_homogeneous_transform"].passed
    limit = next(t.time_limit for t in tests if t.name == "test_fk_homogeneous_transform")
    assert (
        f"time limit of {limit:g} s exceeded" in by_name["test_fk_homogeneous_transform"].feedback
    )
    assert by_name["test_jacobian_shape_and_values"].passed


def test_check_runs_the_visible_tests_only(capsys):
    tests = collect(["warmup"])
    hidden = [t for t in tests if t.visibility != "visible"]
    report = grade_topic("warmup", submission="solutions")
    assert (
        report.score
        == report.max_score
        == sum(t.points for t in tests if t.visibility == "visible")
    )
    assert {t.nodeid for t in report.not_run} == {t.nodeid for t in hidden}
    out = capsys.readouterr().out
    assert "total" in out
    assert (
        f"{len(hidden)} more tests ({sum(t.points for t in hidden):g} points) are run by the autograder only"
        in out
    )


def test_check_prints_the_table_and_returns_nothing(monkeypatch, capsys):
    # a notebook cell shows its last value as Out[]: check must leave only the table
    import labkit.grading

    class Report:
        not_run = ()

        def table(self):
            return "the table"

    calls = []
    monkeypatch.setattr(
        labkit.grading, "grade", lambda *args, **kwargs: calls.append(args) or Report()
    )
    assert labkit.check("warmup", submission="solutions") is None
    assert labkit.grading.check("warmup") is None
    assert len(calls) == 2 and "the table" in capsys.readouterr().out


def test_cli_usage_errors(capsys):
    assert main(["grade", str(FIXTURES / "does-not-exist")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["check", "nope"]) == 2
    assert "no graded tests for nope" in capsys.readouterr().err


#: a panda_fk that raises an exception whose traceback has an entry without a line number,
#: as CPython 3.11 makes when a signal handler raises at a loop's backward jump (the time
#: limit's SIGALRM in a student's loop did so in 8 of 300 hits: pytest's report then crashed)
_NO_LINE_NUMBER = """\
import signal


class Interrupted(BaseException):
    pass


def _interrupt(signum, frame):
    raise Interrupted("interrupted")


def _never(x):
    return False


def _scan(rows):
    for i, row in enumerate(rows):
        if row and _never(row):
            return i
    return -1


def panda_fk(q):
    previous = signal.signal(signal.SIGALRM, _interrupt)
    try:
        for _ in range(100000):
            try:
                signal.setitimer(signal.ITIMER_REAL, 0.0002)
                while True:
                    _scan([1] * 1000)
            except Interrupted as error:
                signal.setitimer(signal.ITIMER_REAL, 0)
                entries, tb = [], error.__traceback__
                while tb is not None:
                    entries.append(tb.tb_lineno)
                    tb = tb.tb_next
                if None in entries:
                    raise ValueError("provoked") from error
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    raise RuntimeError("could not provoke a traceback without line numbers")
"""


@pytest.mark.parametrize("isolate", [True, False], ids=["isolated", "in-process"])
def test_a_traceback_without_line_numbers_is_reported(tmp_path, isolate):
    reference = (ROOT / "solutions" / "warmup.py").read_text()
    (tmp_path / "warmup.py").write_text(apply_patch(reference, _NO_LINE_NUMBER))
    chosen = {"test_fk_homogeneous_transform", "test_jacobian_shape_and_values"}
    tests = [t for t in collect(["warmup"]) if t.name in chosen]
    results, log = runner._run(tests, str(tmp_path), ROOT, 1.0, isolate=isolate)
    by_name = {r.test.name: r for r in results.values()}
    feedback = by_name["test_fk_homogeneous_transform"].feedback
    assert re.fullmatch(
        r"your code raised ValueError: provoked \(warmup\.py, line \d+\)", feedback
    ), feedback + "\n" + log[-3000:]
    assert by_name["test_jacobian_shape_and_values"].passed
