"""Grading at scale: the Gradescope bundle run against a fake /autograder, and grade-all.

The bundle is built, unzipped and its ``run_autograder`` run with
``LABKIT_AUTOGRADER_ROOT`` pointing at a temporary folder (no pip install: the
test machine has the dependencies). Submissions are made from the fixture
patches of ``tests/fixtures/submissions/`` (see ``tests/test_grading.py``).
"""

from __future__ import annotations

import csv
import json
import os
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

from labkit.grading import release
from labkit.grading.archive import open_submission
from labkit.grading.autograder import build_autograder, validate_results
from labkit.grading.cli import main
from labkit.grading.patch import apply_patch
from labkit.grading.runner import collect
from labkit.submission import ROOT

FIXTURES = ROOT / "tests" / "fixtures" / "submissions"
#: points of the gravity_compensation tests, which the nan fixture loses
GRAVITY = sum(t.points for t in collect(["warmup"]) if t.name.startswith("test_gravity_"))
MAX_SCORE = sum(t.points for t in collect(["warmup"]))


def _fixture_source(name: str) -> str:
    patch = FIXTURES / name / "warmup.py"
    return apply_patch((ROOT / "solutions" / "warmup.py").read_text(), patch.read_text())


def test_the_gradescope_bundle_grades_a_submission(tmp_path):
    bundle = build_autograder(tmp_path / "autograder.zip", ["warmup"])
    with zipfile.ZipFile(bundle) as archive:
        names = archive.namelist()
        modes = {i.filename: i.external_attr >> 16 for i in archive.infolist()}
        archive.extractall(tmp_path / "bundle")
    assert {"setup.sh", "run_autograder", "source/tests/graded/test_warmup.py"} <= set(names)
    assert modes["run_autograder"] & stat.S_IXUSR and modes["setup.sh"] & stat.S_IXUSR
    assert not any(n.startswith("source/solutions") or "/fixtures/" in n for n in names)
    graded = (tmp_path / "bundle" / "source" / "tests" / "graded" / "test_warmup.py").read_text()
    hidden = [t for t in collect(["warmup"]) if t.visibility == "hidden"]
    assert hidden and all(f"def {t.name}(" in graded for t in hidden)  # hidden tests are graded
    assert not release.find_leaks(tmp_path / "bundle", release.solution_secrets())
    for path in (tmp_path / "bundle").glob("*"):
        path.chmod(0o755)

    root = tmp_path / "autograder"
    (root / "submission" / "lab" / "exercises").mkdir(parents=True)
    (root / "submission" / "lab" / "exercises" / "warmup.py").write_text(_fixture_source("nan"))
    env = {k: v for k, v in os.environ.items() if k not in ("LABKIT_SUBMISSION", "PYTHONPATH")}
    env.update(
        LABKIT_AUTOGRADER_ROOT=str(root), LABKIT_PYTHON=sys.executable, LABKIT_WORKER_USER=""
    )
    result = subprocess.run(
        ["bash", str(tmp_path / "bundle" / "run_autograder")],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    results = json.loads((root / "results" / "results.json").read_text())
    assert validate_results(results) == [], results
    assert results["score"] == MAX_SCORE - GRAVITY, results
    by_name = {t["name"]: t for t in results["tests"]}
    assert len(by_name) == len(collect(["warmup"]))
    assert {t["visibility"] for t in results["tests"]} == {"visible", "hidden"}
    for name, test in by_name.items():
        assert (test["score"] == 0) == ("gravity_compensation" in name), test


def test_results_are_validated():
    assert validate_results({"score": 1, "tests": [{"score": 1, "max_score": 1}]}) == []
    problems = validate_results({"score": 2, "tests": [{"score": 1, "visibility": "secret"}]})
    assert any("visibility" in p for p in problems) and any("sum" in p for p in problems)
    assert validate_results([]) == ["results.json must hold a JSON object"]


def test_grade_all_writes_a_gradebook(tmp_path, capsys):
    submissions = tmp_path / "submissions"
    (submissions / "alice").mkdir(parents=True)
    (submissions / "alice" / "warmup.py").write_text(_fixture_source("sys_exit"))
    with zipfile.ZipFile(submissions / "bob.zip", "w") as archive:
        archive.writestr("exercises/warmup.py", _fixture_source("nan"))
        archive.writestr("../escape.py", "x = 1\n")  # never extracted outside
        archive.writestr("notes.txt", "not Python")
    (submissions / "carol").mkdir()
    out, results = tmp_path / "grades.csv", tmp_path / "results"
    argv = ["grade-all", str(submissions), "--jobs", "2", "--out", str(out)]
    assert main([*argv, "--results", str(results), "--topic", "warmup"]) == 0
    text = capsys.readouterr().out
    assert "3 submissions" in text and "histogram of totals" in text and "per test" in text
    rows = list(csv.DictReader(out.open()))
    assert [r["student"] for r in rows] == ["alice", "bob", "carol"]
    jacobian = sum(t.points for t in collect(["warmup"]) if t.name.startswith("test_jacobian_"))
    totals = {r["student"]: float(r["total"]) for r in rows}
    assert totals == {"alice": MAX_SCORE - jacobian, "bob": MAX_SCORE - GRAVITY, "carol": 0.0}
    assert len(rows[0]) == 4 + len(collect(["warmup"]))
    for student in ("alice", "bob", "carol"):
        data = json.loads((results / student / "results.json").read_text())
        assert validate_results(data) == [] and data["score"] == totals[student]
    assert not (tmp_path / "escape.py").exists()


def test_zip_submissions_are_unpacked_safely(tmp_path):
    archive_path = tmp_path / "student.zip"
    with zipfile.ZipFile(archive_path, "w") as archive:
        archive.writestr("deep/er/warmup.py", "x = 1\n")
        archive.writestr("/abs.py", "x = 1\n")
    with open_submission(archive_path, ["warmup"]) as folder:
        assert (folder / "warmup.py").read_text() == "x = 1\n" and folder.name == "er"
        assert not list(Path(folder).rglob("abs.py"))
    (tmp_path / "broken.zip").write_text("not a zip")
    try:
        with open_submission(tmp_path / "broken.zip", ["warmup"]):
            raise AssertionError("a broken zip opened")
    except ValueError as error:
        assert "not a valid zip file" in str(error)
