"""Submissions as students hand them in (issue 24): misnamed files, nothing to grade,
machine paths in feedback, two entries for one student id.

Only one submission is really graded (the ``warmup`` topic's visible tests, once, in a
module-scoped class folder); everything else is decided before grading starts.
"""

from __future__ import annotations

import csv
import functools
import json
import tempfile
import zipfile
from pathlib import Path

import pytest

from labkit.grading import autograder, batch
from labkit.grading.archive import SubmissionArchiveError, near_topic, open_submission
from labkit.grading.patch import apply_patch
from labkit.grading.paths import scrub_paths
from labkit.grading.runner import grade, graded_topics
from labkit.submission import ROOT

NEAR_MISSES = [
    "Warmup (1).py",
    "warmup (2).py",
    "warmup.py.txt",
    "warmup.txt",
    "WarmUp.py",
    "WARMUP.PY",
    "warmup-1.py",
    "warmup_copy.py",
    "warmup - Copy.py",
]
#: a warm-up whose panda_fk fails inside numpy (after printing the traceback) and whose
#: numerical_jacobian fails to import from labkit: both showed this machine's paths
#: (the worker's temporary folder, .venv/.../site-packages) before issue 24
FAILING = """
import numpy as np


def panda_fk(q):
    import traceback

    try:
        np.linalg.inv(np.zeros((2, 3)))
    except np.linalg.LinAlgError:
        traceback.print_exc()
    raise ValueError(f"raised in {__file__}")


def numerical_jacobian(f, q, eps=1e-6):
    from labkit.robots import no_such_name  # noqa: F401
"""


def _zip(path: Path, files: dict[str, str]) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name, text in files.items():
            archive.writestr(name, text)
    return path


def _machine_paths() -> list[str]:
    """What no student-facing text may contain."""
    paths = ["/tmp/", tempfile.gettempdir(), str(ROOT), "site-packages", ".venv", "labkit-"]
    home = str(Path.home())
    return [*paths, home] if home not in ("", "/") else paths


def _assert_no_paths(text: str, *extra: str) -> None:
    for path in [*_machine_paths(), *extra]:
        assert path not in text, (path, text)


# ------------------------------------------------------------- file names
@pytest.mark.parametrize("name", NEAR_MISSES)
def test_a_near_miss_is_graded_under_its_name_with_a_note(tmp_path, name):
    archive = _zip(tmp_path / "student.zip", {f"lab/{name}": "x = 1\n"})
    with open_submission(archive, ["warmup", "planning"]) as folder:
        assert (folder / "warmup.py").read_text() == "x = 1\n"
        assert folder.notes == (f"graded `{name}` as warmup.py; name it warmup.py next time",)


def test_a_folder_submission_is_copied_not_renamed(tmp_path):
    student = tmp_path / "alice"
    student.mkdir()
    (student / "Warmup (1).py").write_text("x = 1\n")
    (student / "helpers.py").write_text("y = 2\n")
    with open_submission(student, ["warmup"]) as folder:
        assert (folder / "warmup.py").read_text() == "x = 1\n"
        assert (folder / "helpers.py").is_file()  # its own modules come along
    assert sorted(p.name for p in student.iterdir()) == ["Warmup (1).py", "helpers.py"]


def test_names_that_are_not_near_misses():
    topics = graded_topics()
    assert near_topic("Potential Fields (2).py", topics) == "potential_fields"
    for name in ["warmup.py", "my_warmup.py", "warmups.py", "warmup_solution.py", "notes.txt"]:
        assert near_topic(name, topics) is None, name


def test_the_exact_name_wins_and_the_other_is_ignored(tmp_path):
    student = tmp_path / "bob"
    student.mkdir()
    (student / "warmup.py").write_text("exact = True\n")
    (student / "Warmup (1).py").write_text("exact = False\n")
    with open_submission(student, ["warmup"]) as folder:
        assert (folder / "warmup.py").read_text() == "exact = True\n"
        assert folder.notes == (
            "graded warmup.py and ignored `Warmup (1).py` "
            "(only a file named exactly warmup.py is graded as warmup)",
        )


def test_two_near_misses_are_refused(tmp_path):
    archive = _zip(tmp_path / "carol.zip", {"Warmup (1).py": "a = 1\n", "warmup (2).py": "a = 2\n"})
    with pytest.raises(SubmissionArchiveError) as caught:
        with open_submission(archive, ["warmup"]):
            pass
    message = str(caught.value)
    assert "`Warmup (1).py` and `warmup (2).py` could each be it" in message
    assert "hand in one file named warmup.py" in message
    _assert_no_paths(message)


# -------------------------------------------------------- nothing to grade
def test_nothing_to_grade_says_what_was_expected_and_found(tmp_path):
    archive = _zip(tmp_path / "dan.zip", {"notes.txt": "hi", "lab/README.md": "", "__MACOSX/x": ""})
    with pytest.raises(SubmissionArchiveError) as caught:
        with open_submission(archive, ["warmup", "planning"]):
            pass
    assert str(caught.value) == (
        "nothing to grade in dan.zip: expected one of warmup.py, planning.py "
        "(at its top or in a folder); found notes.txt, README.md"
    )
    (tmp_path / "empty").mkdir()
    with pytest.raises(
        SubmissionArchiveError, match="nothing to grade in empty/: .*found no files"
    ):
        with open_submission(tmp_path / "empty", ["warmup"]):
            pass


def test_gradescope_output_says_there_is_nothing_to_grade(tmp_path):
    root = tmp_path / "autograder"
    (root / "submission").mkdir(parents=True)
    (root / "submission" / "notes.txt").write_text("not Python")
    results = autograder.run(root, source=ROOT)  # raises before any grading
    expected = ", ".join(f"{t}.py" for t in graded_topics())
    assert results["score"] == 0.0
    assert f"nothing to grade in submission/: expected one of {expected}" in results["output"]
    assert "found notes.txt" in results["output"]
    _assert_no_paths(results["output"], str(root))


# ------------------------------------------------------------------ paths
def test_paths_are_scrubbed():
    site = "/opt/venv/lib/python3.11/site-packages"
    text = (
        f"from /tmp/labkit-worker-ab12/submission/warmup.py in {site}/numpy/__init__.py, "
        "/tmp/labkit-worker-ab12/lib/labkit/robots/arm.py and "
        f'"{ROOT}/tests/graded/test_warmup.py" (looked in /tmp/labkit-zip-x1/lab/exercises). '
        f"{Path.home()}/secret/file.py; 1/2 m/s at https://example.org/a/b"
    )
    assert scrub_paths(text) == (
        "from warmup.py in numpy/__init__.py, labkit/robots/arm.py and "
        '"tests/graded/test_warmup.py" (looked in lab/exercises). '
        "file.py; 1/2 m/s at https://example.org/a/b"
    )


# --------------------------------------------------------------- a class
@pytest.fixture(scope="module")
def graded_class(tmp_path_factory):
    """grade-all over a class folder in which only dave's submission is graded."""
    base = tmp_path_factory.mktemp("class")
    folder = base / "submissions"
    (folder / "alice").mkdir(parents=True)
    (folder / "alice" / "warmup.py").write_text("x = 1\n")
    _zip(folder / "alice.zip", {"warmup.py": "x = 1\n"})
    (folder / "bob").mkdir()
    (folder / "bob" / "warmup.py").write_text("x = 1\n")
    _zip(folder / "Bob.zip", {"warmup.py": "x = 1\n"})
    source = apply_patch((ROOT / "solutions" / "warmup.py").read_text(), FAILING)
    _zip(folder / "dave.zip", {"lab/Warmup (1).py": source})
    _zip(folder / "erin.zip", {"notes.txt": "not Python"})
    reports = []

    def grader(*args, **kwargs):  # the real grader, on the visible tests only
        reports.append(functools.partial(grade, visibility={"visible"})(*args, **kwargs))
        return reports[-1]

    tests, grades = batch.grade_all(
        folder, topics=["warmup"], results_dir=base / "results", progress=None, grader=grader
    )
    gradebook = batch.write_gradebook(base / "grades.csv", tests, grades)
    return {
        "base": base,
        "tests": tests,
        "grades": grades,
        "reports": reports,
        "rows": list(csv.DictReader(gradebook.open())),
        "gradebook": gradebook.read_text(),
        "summary": batch.summary(tests, grades),
    }


def _results(graded_class, student: str) -> dict:
    return json.loads((graded_class["base"] / "results" / student / "results.json").read_text())


def test_only_the_one_submission_is_graded(graded_class):
    assert len(graded_class["reports"]) == 1
    rows = graded_class["rows"]
    assert [r["student"] for r in rows] == ["Bob", "alice", "alice", "bob", "dave", "erin"]
    assert float(next(r for r in rows if r["student"] == "dave")["total"]) > 0


def test_two_entries_for_one_id_name_both(graded_class):
    by_entry = [r for r in graded_class["rows"] if r["student"] == "alice"]
    message = "two submissions for alice: alice/ and alice.zip; keep one (neither was graded)"
    assert [(r["error"], float(r["total"])) for r in by_entry] == [(message, 0.0)] * 2
    cased = [r["error"] for r in graded_class["rows"] if r["student"].lower() == "bob"]
    assert (
        cased
        == [
            "two submissions for Bob / bob: Bob.zip and bob/ (ids that differ only in case); "
            "keep one (neither was graded)"
        ]
        * 2
    )
    assert f"alice: {message}" in graded_class["summary"]
    assert "6 submissions, 5 could not be graded" in graded_class["summary"]
    assert _results(graded_class, "alice")["output"].endswith(message)


def test_the_note_reaches_student_and_instructor(graded_class):
    note = "graded `Warmup (1).py` as warmup.py; name it warmup.py next time"
    dave = next(g for g in graded_class["grades"] if g.student == "dave")
    assert dave.notes == (note,) and not dave.error
    assert next(r for r in graded_class["rows"] if r["student"] == "dave")["error"] == note
    output = _results(graded_class, "dave")["output"]
    assert output.splitlines()[0] == note  # Gradescope's results.json, above the score
    assert graded_class["reports"][0].to_gradescope()["output"] == output  # the runner's own
    assert dave.report.table().splitlines()[0] == f"note: {note}"  # the terminal report
    assert f"dave: {note}" in graded_class["summary"]


def test_nothing_to_grade_reaches_the_gradebook(graded_class):
    message = (
        "nothing to grade in erin.zip: expected warmup.py (at its top or in a folder); "
        "found notes.txt"
    )
    assert next(r for r in graded_class["rows"] if r["student"] == "erin")["error"] == message
    results = _results(graded_class, "erin")
    assert results["output"] == f"this submission could not be graded: {message}"
    assert {t["max_score"] for t in results["tests"]} == {t.points for t in graded_class["tests"]}


def test_no_machine_path_reaches_anyone(graded_class):
    dave = next(g for g in graded_class["grades"] if g.student == "dave").report
    feedback = "\n".join(r.feedback for r in dave.results)
    # the library files are named as modules: the scrubbing kept what helps a student
    assert "numpy/linalg/" in feedback and "labkit/robots/__init__.py" in feedback
    assert "raised in warmup.py" in feedback
    base = str(graded_class["base"])
    texts = [feedback, dave.table(), graded_class["gradebook"], graded_class["summary"]]
    for student in ("alice", "bob", "dave", "erin"):
        texts.append(json.dumps(_results(graded_class, student)))
    for text in texts:
        _assert_no_paths(text, base)
