# labkit: instructor-only
"""What an instructor expects of a gradebook (issue 24): Canvas and Gradescope exports, topic
subtotals, regrading in place, lateness, similarity hints and a progress bar per test.

One small class is really graded, once (module-scoped: the reference ``warmup`` and a
wrong answer of it, ``warmup`` only); everything else works on that class's files or on
reports built from :class:`CollectedTest` and :class:`TestResult` directly.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import zipfile
from datetime import datetime, timedelta, timezone
from pathlib import Path

import pytest

from labkit.grading import batch, exports, lateness, regrade, similarity
from labkit.grading.cli import main
from labkit.grading.gradebook import Gradebook, build
from labkit.grading.progress import Progress
from labkit.grading.report import CollectedTest, GradeReport, TestResult
from labkit.grading.runner import grade, select_tests
from labkit.grading.wrong_answers import build as build_answer
from labkit.grading.wrong_answers import load
from labkit.submission import ROOT

WRONG = "gravity_sign_flipped"  # loses the visible gravity tests


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """alice (the reference, a folder) and bob (a wrong answer, a zip), graded for real on
    warmup's visible tests, with a progress bar on a terminal and every per-test tick counted."""
    base = tmp_path_factory.mktemp("gradebook")
    folder = base / "submissions"
    (folder / "alice").mkdir(parents=True)
    shutil.copy(ROOT / "solutions" / "warmup.py", folder / "alice" / "warmup.py")
    answer = next(a for a in load("warmup") if a.name == WRONG)
    source = (build_answer(answer, base / "bob") / "warmup.py").read_text()
    with zipfile.ZipFile(folder / "bob.zip", "w") as archive:
        archive.writestr("warmup.py", source)
    ticks, terminal = [], _Terminal()

    def grader(*args, on_result, **kwargs):
        def tick(result):
            ticks.append(result.test.name)
            on_result(result)

        return grade(*args, visibility={"visible"}, on_result=tick, **kwargs)

    tests, grades = batch.grade_all(
        folder,
        topics=["warmup"],
        results_dir=base / "results",
        progress=terminal,
        grader=grader,
    )
    gradebook = batch.write_gradebook(base / "grades.csv", tests, grades)
    return {
        "base": base,
        "folder": folder,
        "tests": tests,
        "grades": grades,
        "gradebook": gradebook,
        "ticks": ticks,
        "bar": terminal.getvalue(),
    }


def _copy(graded, tmp_path: Path) -> tuple[Path, Path]:
    """The class's gradebook and results, copied: a test may change them."""
    shutil.copytree(graded["base"] / "results", tmp_path / "results")
    return Path(shutil.copy(graded["gradebook"], tmp_path / "grades.csv")), tmp_path / "results"


def _test(topic: str, name: str, points: float) -> CollectedTest:
    return CollectedTest(
        f"tests/graded/test_{topic}.py::{name}", topic, name, name, points, "visible", 10.0
    )


def _grade(student: str, tests: list[CollectedTest], passed: set[str]) -> batch.StudentGrade:
    results = [
        TestResult(t, t.name in passed, "" if t.name in passed else "wrong", 0.1) for t in tests
    ]
    return batch.StudentGrade(student, GradeReport(student, results))


# ----------------------------------------------------------------- progress
def test_the_bar_moves_per_test_and_ends_at_its_total(graded):
    visible = [t for t in graded["tests"] if t.visibility == "visible"]
    assert sorted(graded["ticks"]) == sorted([t.name for t in visible] * 2)  # each test, once
    bar, total = graded["bar"], 2 * len(graded["tests"])  # hidden ones counted at the end
    assert f"1/{total} tests, 0/2 submissions" in bar  # moved before a submission finished
    assert f"{total}/{total} tests, 2/2 submissions" in bar.split("\r")[-1]
    assert bar.endswith("\n") and bar.count("\n") == 1 and bar.startswith("\r")


def test_the_bar_is_one_line_and_silent_off_a_terminal():
    now = [0.0]
    terminal = _Terminal()
    bar = Progress(2, 3, terminal, interval=0.0, clock=lambda: now[0], width=100)
    for _ in range(5):  # more ticks than tests: counted up to 3
        now[0] += 1.0
        bar.test_done(0, "alice")
    assert bar.done == 3
    bar.submission_done(1, "bob")  # not a single test reported: all of them count
    assert (bar.done, bar.finished) == (6, 1)
    bar.submission_done(0, "alice")
    frames = terminal.getvalue().split("\r")[1:]
    assert (
        frames[0] == "[#####.........................] 1/6 tests, 0/2 submissions, 5s left, alice"
    )
    assert frames[-1].startswith("[####") and "6/6 tests, 2/2 submissions, alice" in frames[-1]
    assert terminal.getvalue().count("\n") == 1 and terminal.getvalue().endswith("\n")
    narrow = _Terminal()
    Progress(1, 1, narrow, width=30).submission_done(0, "a-student-with-a-long-name")
    assert narrow.getvalue() == "\r[" + "#" * 28 + "\n"  # cut to 29 columns: never wraps
    for stream in (io.StringIO(), None):  # a log file, a pipe, pytest's capture: nothing
        quiet = Progress(1, 1, stream)
        quiet.test_done(0, "x")
        quiet.submission_done(0, "x")
        assert stream is None or stream.getvalue() == ""


# ---------------------------------------------------------------- gradebook
def test_the_real_gradebook_and_summary(graded):
    rows = list(csv.DictReader(graded["gradebook"].open()))
    visible = [t for t in graded["tests"] if t.visibility == "visible"]
    gravity = sum(t.points for t in visible if t.name.startswith("test_gravity_"))
    full = sum(t.points for t in visible)
    assert [(r["student"], float(r["total"])) for r in rows] == [
        ("alice", full),
        ("bob", full - gravity),
    ]
    header = next(csv.reader(graded["gradebook"].open()))
    assert header[:4] == ["student", "total", "max_score", "error"]  # one topic: no subtotal
    assert "warmup" not in header and len(header) == 4 + len(graded["tests"])
    text = batch.summary(graded["tests"], graded["grades"])
    assert "per topic (mean points):" in text and "warmup" in text.split("per topic")[1]


def test_topic_subtotals_beside_the_total_and_their_means():
    tests = [_test("warmup", "test_a", 2), _test("warmup", "test_b", 3), _test("rl", "test_c", 5)]
    grades = [_grade("ann", tests, {"test_a", "test_c"}), _grade("ben", tests, {"test_b"})]
    book = build(tests, grades)
    assert book.columns[:6] == ["student", "total", "max_score", "error", "warmup", "rl"]
    assert [(r["total"], r["warmup"], r["rl"], r["max_score"]) for r in book.rows] == [
        ("7", "2", "5", "10"),
        ("3", "3", "0", "10"),
    ]
    text = batch.summary(tests, grades)
    assert "  warmup    2.50 / 5 (50 %)" in text and "  rl        2.50 / 5 (50 %)" in text


def test_a_changed_cell_recomputes_its_row_only():
    tests = [_test("warmup", "test_a", 2), _test("rl", "test_c", 5)]
    book = build(tests, [_grade("ann", tests, {"test_a"}), _grade("ben", tests, set())])
    book.add_columns(["submitted", "late_penalty", "final"])  # before the test columns
    assert book.columns[-2:] == ["warmup: test_a", "rl: test_c"]
    ann = book.rows_of("ann")[0]
    ann["rl: test_c"], ann["late_penalty"] = "5", "0.5"
    book.recompute(ann)
    assert (ann["total"], ann["warmup"], ann["rl"], ann["final"]) == ("7", "2", "5", "3.5")
    assert book.rows_of("ben")[0]["total"] == "0"


# ----------------------------------------------------------------- lateness
def test_lateness_from_metadata_or_file_times(tmp_path):
    due = lateness.parse_time("2026-12-24T23:59+01:00")
    policy = lateness.LatePolicy(due, per_day=0.1, cap=0.25)
    (tmp_path / "on_time").mkdir()
    (tmp_path / "on_time" / "warmup.py").write_text("x = 1\n")
    stamp = (due - timedelta(hours=1)).timestamp()
    os.utime(tmp_path / "on_time" / "warmup.py", (stamp, stamp))
    (tmp_path / "late").mkdir()
    (tmp_path / "late" / "warmup.py").write_text("x = 1\n")  # now: the metadata wins
    late_at = (due + timedelta(hours=25, minutes=30)).astimezone(timezone.utc).isoformat()
    (tmp_path / "late" / lateness.METADATA).write_text(json.dumps({"submitted_at": late_at}))
    with zipfile.ZipFile(tmp_path / "very_late.zip", "w") as archive:
        archive.writestr(lateness.METADATA, json.dumps({"created_at": "2027-01-10T00:00:00Z"}))
    found, lines = lateness.class_lateness(batch.students(tmp_path), policy)
    assert found["on_time"].cells() == {
        "submitted": "2026-12-24T22:59:00+01:00",
        "late_hours": "0",
        "late_days": "0",
        "late_penalty": "0",
    }
    assert (found["late"].hours, found["late"].days, found["late"].penalty) == (25.5, 2, 0.2)
    assert found["very_late"].penalty == 0.25  # capped
    assert lines[0].startswith("2 of 3 submissions after the due date 2026-12-24T23:59+01:00")
    assert "late: 25.5 h late (2 days, 20 % off; submission_metadata.json)" in lines[2]
    assert lateness.parse_time("2026-12-24T23:59").tzinfo is not None  # local time
    with pytest.raises(ValueError, match=r"--due must be an ISO time such as 2026-12-24T23:59"):
        lateness.parse_time("24/12/2026")
    with pytest.raises(ValueError, match="need --due"):
        lateness.LatePolicy.parse("", 0.1)
    with pytest.raises(ValueError, match="fraction per day, 0 to 1"):
        lateness.LatePolicy(due, per_day=10)
    tests = [_test("warmup", "test_a", 10)]
    book = build(tests, [_grade("late", tests, {"test_a"})], found)
    row = book.rows[0]
    assert (row["total"], row["late_penalty"], row["final"]) == ("10", "0.2", "8")  # total kept
    assert book.score_column == "final"


# ------------------------------------------------------------------ exports
def test_canvas_and_gradescope_exports_with_a_roster(graded, tmp_path):
    roster = tmp_path / "roster.csv"
    roster.write_text(
        "\ufeffID,Name,E-mail,SIS User ID,Section\n"  # Excel's BOM and headers
        'alice,"Lovelace, Ada",ada@uni.edu,S001,L01\n'
        "carol,Carol C,carol@uni.edu,S003,L02\n"
    )
    out = tmp_path / "out"
    argv = ["export", str(graded["gradebook"]), "--roster", str(roster)]
    argv += ["--canvas", str(out / "canvas.csv"), "--assignment", "Lab 1"]
    assert main([*argv, "--gradescope", str(out / "gradescope.csv")]) == 0
    rows = list(csv.DictReader(graded["gradebook"].open()))
    total = {r["student"]: r["total"] for r in rows}
    canvas = list(csv.reader((out / "canvas.csv").open()))
    assert canvas[0] == ["Student", "ID", "SIS User ID", "SIS Login ID", "Section", "Lab 1"]
    assert canvas[1] == ["    Points Possible", "", "", "", "", rows[0]["max_score"]]
    assert canvas[2:] == [
        ["Lovelace, Ada", "", "S001", "alice", "L01", total["alice"]],
        ["Carol C", "", "S003", "carol", "L02", ""],  # on the roster, no submission: blank
        ["bob", "", "bob", "bob", "", total["bob"]],  # not on the roster: under the id
    ]
    gradescope = list(csv.reader((out / "gradescope.csv").open()))
    assert gradescope == [
        ["Name", "SID", "Email", "Score"],
        ["Lovelace, Ada", "S001", "ada@uni.edu", total["alice"]],
        ["Carol C", "S003", "carol@uni.edu", ""],
        ["bob", "bob", "", total["bob"]],
    ]
    matched = exports.match(Gradebook.read(graded["gradebook"]), exports.read_roster(roster))
    assert matched.summary() == [
        "1 on the roster without a submission (blank in the exports): carol",
        "1 submission not on the roster (exported under their id): bob",
    ]
    roster.write_text("name,email\nAda,ada@uni.edu\n")
    with pytest.raises(ValueError, match=r"needs an id column .*its columns: name, email"):
        exports.read_roster(roster)
    roster.write_text("id\nalice\nALICE\n")
    with pytest.raises(ValueError, match=r"has ALICE twice \(lines 2 and 3\)"):
        exports.read_roster(roster)


# ------------------------------------------------------------------ regrade
def _fake_grader(passing: set[str]):
    """Passes the tests named in ``passing`` and fails the others, without running any."""
    calls = []

    def grader(submission, topics, *, select=None, on_result=None, root=ROOT, **kwargs):
        from labkit.grading.runner import collect

        tests = collect(topics, root)
        picked = select_tests(tests, select) if select is not None else tests
        calls.append((Path(str(submission)).name, [t.name for t in picked]))
        results = [
            TestResult(t, t.name in passing, "" if t.name in passing else "no", 0.0) for t in picked
        ]
        return GradeReport(str(submission), results)

    return grader, calls


def test_regrading_one_test_of_one_student_updates_in_place(graded, tmp_path):
    path, results = _copy(graded, tmp_path)
    before = path.read_text().splitlines()
    gravity = next(t for t in graded["tests"] if t.name == "test_gravity_matches_mujoco")
    grader, calls = _fake_grader({gravity.name})
    done = regrade.regrade(
        graded["folder"],
        path,
        only=["bob"],
        select=[gravity.name],
        results_dir=results,
        progress=None,
        grader=grader,
    )
    assert [names for _, names in calls] == [[gravity.name]]  # only bob (a zip), only that test
    after = path.read_text().splitlines()
    assert after[:2] == before[:2]  # the header and alice's row, as they were
    header, old, new = csv.reader([before[0], before[2], after[2]])
    old, new = dict(zip(header, old, strict=True)), dict(zip(header, new, strict=True))
    changed = {c for c in old if old[c] != new[c]}
    assert changed == {"total", gravity.title}
    assert float(new["total"]) == float(old["total"]) + gravity.points
    assert f"{gravity.title} 0 -> {gravity.points:g}" in done.summary()
    data = json.loads((results / "bob" / "results.json").read_text())
    assert data["score"] == float(new["total"])
    assert data["output"].endswith(
        f"{data['score']:g} / {sum(t['max_score'] for t in data['tests']):g} points"
    )
    entry = next(t for t in data["tests"] if t["name"] == gravity.title)
    assert entry["score"] == gravity.points
    alice = (results / "alice" / "results.json").read_text()
    assert alice == (graded["base"] / "results" / "alice" / "results.json").read_text()


def test_regrade_errors_say_what_there_is(graded, tmp_path):
    path, results = _copy(graded, tmp_path)
    grader, calls = _fake_grader(set())
    with pytest.raises(ValueError, match="no submission for zed; the students are: alice, bob"):
        regrade.regrade(graded["folder"], path, only=["zed"], progress=None, grader=grader)
    with pytest.raises(
        ValueError, match=r"no graded test named test_steer; the tests are: test_fk_"
    ):
        regrade.regrade(graded["folder"], path, select=["test_steer"], progress=None, grader=grader)
    with pytest.raises(
        ValueError, match="there is no gradebook missing.csv: run `labkit grade-all`"
    ):
        regrade.regrade(graded["folder"], tmp_path / "missing.csv", only=["bob"], grader=grader)
    stale = tmp_path / "stale.csv"
    stale.write_text(path.read_text().replace("warmup: panda_fk returns", "warmup: panda_fk gave"))
    with pytest.raises(ValueError, match="not graded tests any more"):
        regrade.regrade(graded["folder"], stale, only=["bob"], progress=None, grader=grader)
    assert calls == []  # nothing was graded


def test_regrading_a_whole_student_recomputes_the_late_final(graded, tmp_path):
    path, results = _copy(graded, tmp_path)
    tests = graded["tests"]
    book = build(
        tests,
        graded["grades"],
        {"bob": lateness.Lateness(datetime.now().astimezone(), 30.0, 2, 0.2)},
    )
    book.write(path)
    grader, _ = _fake_grader({t.name for t in tests})  # bob fixed everything
    policy = lateness.LatePolicy(datetime.now().astimezone() + timedelta(days=1))
    with pytest.raises(ValueError, match="give --late-penalty again"):
        regrade.regrade(graded["folder"], path, only=["bob"], policy=policy, grader=grader)
    regrade.regrade(
        graded["folder"], path, only=["bob"], results_dir=results, progress=None, grader=grader
    )
    bob = Gradebook.read(path).rows_of("bob")[0]
    maximum = sum(t.points for t in tests)
    assert (float(bob["total"]), bob["late_penalty"]) == (maximum, "0.2")
    assert float(bob["final"]) == pytest.approx(0.8 * maximum)
    assert json.loads((results / "bob" / "results.json").read_text())["score"] == maximum


def test_the_command_line_says_what_it_expected(graded, tmp_path, capsys):
    path, _ = _copy(graded, tmp_path)
    folder = str(graded["folder"])
    assert main(["grade-all", folder, "--out", str(path), "--only", "zed"]) == 2
    assert "no submission for zed; the students are: alice, bob" in capsys.readouterr().err
    assert main(["grade-all", folder, "--due", "Dec 24"]) == 2
    assert "--due must be an ISO time such as 2026-12-24T23:59" in capsys.readouterr().err
    assert main(["grade-all", folder, "--canvas", str(tmp_path / "c.csv")]) == 2
    assert "--canvas needs --assignment" in capsys.readouterr().err
    assert main(["grade-all", folder, "--out", str(tmp_path / "none.csv"), "--test", "x"]) == 2
    assert "there is no gradebook none.csv" in capsys.readouterr().err


# --------------------------------------------------------------- similarity
def test_a_renamed_copy_is_similar_and_other_topics_are_not():
    """The threshold measured by benchmarks/similarity.py, on its two ends."""
    reference = (ROOT / "solutions" / "warmup.py").read_text()
    stub = similarity.skeleton("warmup")
    copy = similarity.disguise(reference)
    assert "def panda_fk(v" in copy and copy != reference  # renamed, reformatted
    a, b = similarity.fingerprint(reference, stub), similarity.fingerprint(copy, stub)
    assert similarity.similarity(a, b) >= similarity.THRESHOLD
    planning = (ROOT / "solutions" / "planning.py").read_text()
    both = stub | similarity.skeleton("planning")
    a, b = similarity.fingerprint(reference, both), similarity.fingerprint(planning, both)
    assert similarity.similarity(a, b) < similarity.THRESHOLD
    assert similarity.matching_functions(a, b) == [] == similarity.matching_functions(b, a)
    exercise = similarity.fingerprint((ROOT / "exercises" / "warmup.py").read_text(), stub)
    assert len(exercise.all) < similarity.MIN_FINGERPRINTS  # the stub is all skeleton


def test_the_similarity_report_of_the_class(graded, tmp_path):
    carol = graded["folder"].parent / "with_carol"
    if not carol.exists():
        shutil.copytree(graded["folder"], carol)
        (carol / "carol").mkdir()
        reference = (ROOT / "solutions" / "warmup.py").read_text()
        (carol / "carol" / "warmup.py").write_text(similarity.disguise(reference))
        (carol / "dan").mkdir()
        (carol / "dan" / "warmup.py").write_text("def panda_fk(q:\n")
    report = similarity.compare_folder(carol, ["warmup"])
    pairs = {(p.first, p.second): p for p in report.pairs}
    assert pairs[("alice", "carol")].score == 1.0
    assert "panda_fk 1.00" in pairs[("alice", "carol")].functions
    assert ("alice", "bob") in pairs and report.compared == 3
    assert any("dan/warmup.py does not parse" in s for s in report.skipped)
    out = similarity.write_report(tmp_path / "similarity.csv", report)
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0]) == ["topic", "first", "second", "score", "shared", "functions"]
    assert rows[0]["first"] == "alice" and rows[0]["score"] == "1.00"
    text = similarity.write_report(tmp_path / "similarity.txt", report).read_text()
    assert text.startswith("similarity: 3 of 3 pairs") and "    panda_fk 1.00" in text
