"""Grading at scale: the Gradescope bundle run against a fake /autograder, and grade-all.

The bundle is built and laid out as Gradescope lays it out, with
``LABKIT_AUTOGRADER_ROOT`` standing for ``/autograder``: unzipped into
``ROOT/source``, its ``setup.sh`` run as written (a virtual environment and a
real pip install), ``run_autograder`` copied to ``ROOT/`` and run. Submissions are made from the fixture
patches of ``tests/fixtures/submissions/`` (see ``tests/test_grading.py``).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import stat
import subprocess
import zipfile
from pathlib import Path

import pytest

from labkit.grading import release
from labkit.grading.archive import open_submission
from labkit.grading.autograder import VENV, build_autograder, validate_results
from labkit.grading.cli import main
from labkit.grading.patch import apply_patch
from labkit.grading.runner import collect, graded_topics
from labkit.submission import ROOT

FIXTURES = ROOT / "tests" / "fixtures" / "submissions"
#: points of the gravity_compensation tests, which the nan fixture loses
GRAVITY = sum(t.points for t in collect(["warmup"]) if t.name.startswith("test_gravity_"))
MAX_SCORE = sum(t.points for t in collect(["warmup"]))
TRAJOPT = sum(t.points for t in collect(["trajopt"]))


def _fixture_source(name: str) -> str:
    patch = FIXTURES / name / "warmup.py"
    return apply_patch((ROOT / "solutions" / "warmup.py").read_text(), patch.read_text())


@pytest.mark.long
def test_the_gradescope_bundle_grades_a_submission(tmp_path):
    """Gradescope's layout end to end, with the real bundle of every topic: the zip unpacked
    into ROOT/source, setup.sh run as written (a real virtual environment and pip install of
    what grading needs), run_autograder copied to ROOT/ and run on a submission of two files:
    the warm-up with a NaN in gravity compensation, and the reference trajopt (its hidden tests
    read their problem's warm start from the bundle's hidden data). Measured on 2 idle cores:
    setup.sh 46 s (venv 6, pip 3 + 16, bytecode and numba's passes side by side 21)."""
    root = tmp_path / "autograder"
    bundle = build_autograder(tmp_path / "autograder.zip")
    with zipfile.ZipFile(bundle) as archive:
        names = archive.namelist()
        modes = {i.filename: i.external_attr >> 16 for i in archive.infolist()}
        archive.extractall(root / "source")
    for name, mode in modes.items():  # as unzip does: the modes the zip records
        if mode:
            (root / "source" / name).chmod(mode)
    topics = graded_topics(ROOT)
    assert {"setup.sh", "run_autograder", "pyproject.toml"} <= set(names)
    assert {f"tests/graded/test_{t}.py" for t in topics} <= set(names)
    assert f"{release.HIDDEN_DATA}/trajopt_warm_starts.npz" in names
    assert modes["run_autograder"] & stat.S_IXUSR and modes["setup.sh"] & stat.S_IXUSR
    assert not any(n.startswith("solutions") or "/fixtures/" in n for n in names)
    for topic in topics:  # every hidden test is in the bundle
        graded = (root / "source" / "tests" / "graded" / f"test_{topic}.py").read_text()
        hidden = [t for t in collect([topic]) if t.visibility == "hidden"]
        assert hidden and all(f"def {t.name}(" in graded for t in hidden), topic
    assert not release.find_leaks(root / "source", release.solution_secrets())

    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("LABKIT_SUBMISSION", "PYTHONPATH", "VIRTUAL_ENV")
        and not k.startswith("PYTEST")
    }
    env.update(LABKIT_AUTOGRADER_ROOT=str(root), LABKIT_WORKER_USER="")
    setup = subprocess.run(  # as Gradescope runs it: bash, from anywhere, once
        ["bash", str(root / "source" / "setup.sh")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
        check=False,
    )
    assert setup.returncode == 0, setup.stdout[-3000:] + setup.stderr[-3000:]
    installed = subprocess.run(
        [str(root / VENV / "bin" / "python"), "-m", "pip", "list", "--format=freeze"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.lower()
    assert "jupyterlab" not in installed and "ipywidgets" not in installed  # grading needs neither
    # the compiled passes are cached in the image, once: a submission loads them, never compiles
    assert list((root / "source" / "labkit" / "geometry" / "__pycache__").glob("compiled.*.nbi"))
    shutil.copy2(root / "source" / "run_autograder", root / "run_autograder")

    (root / "submission" / "lab" / "exercises").mkdir(parents=True)
    (root / "submission" / "lab" / "exercises" / "warmup.py").write_text(_fixture_source("nan"))
    shutil.copy2(ROOT / "solutions" / "trajopt.py", root / "submission" / "lab" / "exercises")
    result = subprocess.run(
        [str(root / "run_autograder")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    results = json.loads((root / "results" / "results.json").read_text())
    assert validate_results(results) == [], results
    assert results["score"] == MAX_SCORE - GRAVITY + TRAJOPT, results
    assert len(results["tests"]) == len(collect(topics))
    assert {t["visibility"] for t in results["tests"]} == {"visible", "hidden"}
    for test in results["tests"]:
        topic = test["name"].split(":")[0]
        lost = test["score"] < test["max_score"]
        if topic == "warmup":
            assert lost == ("gravity_compensation" in test["name"]), test
        else:  # trajopt full marks, hidden tests included; the other topics' files are missing
            assert lost == (topic != "trajopt"), test
            assert not lost or f"no {topic}.py" in test["output"], test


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
