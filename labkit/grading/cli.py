"""The ``labkit`` command.

::

    labkit check TOPIC                      # student: grade exercises/ on the visible tests
    labkit grade SUBMISSION [--topic T ...] [--out results.json]   # instructor: all tests
    labkit grade-all SUBMISSIONS_DIR --jobs N --out grades.csv [--results DIR]
        [--due 2026-12-24T23:59 [--late-penalty 0.1] [--late-cap 0.5]]
        [--roster roster.csv] [--canvas canvas.csv --assignment "Lab 3"] [--gradescope gs.csv]
        [--similarity similarity.csv] [--only STUDENT ...] [--test TEST ...]   # --only/--test: regrade
    labkit export grades.csv [--roster roster.csv] --canvas canvas.csv --assignment "Lab 3"
    labkit similarity SUBMISSIONS_DIR --out similarity.csv [--threshold 0.5]
    labkit autograder --out autograder.zip [--topic T ...]          # the Gradescope bundle
    labkit release [--out DIR] [--check]    # regenerate exercises/ [and write a student bundle]

A submission is a folder or a ``.zip`` with the ``<topic>.py`` files (at its
top, in ``exercises/`` or in a sub-folder). Exit status: 0 when every graded
test passed (``check``/``grade``), the release is clean or the files were
written; 1 when some test failed, ``exercises/`` is stale (``--check``) or a
release leaks solution text; 2 on a usage error.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from labkit.grading.release import ReleaseError
from labkit.grading.runner import GradingError
from labkit.submission import ROOT

if TYPE_CHECKING:  # imported by the commands that need them: `labkit check` stays light
    from labkit.grading.exports import RosterEntry
    from labkit.grading.gradebook import Gradebook

__all__ = ["find_root", "main"]


def find_root(start: Path | None = None) -> Path | None:
    """The lab's folder that holds ``start`` (default: the working directory): the nearest
    folder, ``start`` or above, with ``labkit/__init__.py`` and ``pyproject.toml``; None
    outside one."""
    start = (start or Path.cwd()).resolve()
    for folder in (start, *start.parents):
        if (folder / "labkit" / "__init__.py").is_file() and (folder / "pyproject.toml").is_file():
            return folder
    return None


def _root() -> Path:
    """The repository a command acts on: the one it is run in, else the installed one."""
    return find_root() or ROOT


def _instructors_root() -> Path:
    """``release`` and ``autograder`` act on the repository they are run in, and only there."""
    root = find_root()
    if root is None or not (root / "solutions").is_dir():
        where = f"{root} has no solutions/" if root is not None else f"{Path.cwd()} is not in one"
        raise ReleaseError(
            "run this inside the instructors' repository (the folder with solutions/): " + where
        )
    return root


def _check(args: argparse.Namespace) -> int:
    from labkit.grading import check_summary, grade

    root = _root()
    report = grade(
        args.submission,
        [args.topic],
        visibility={"visible"},
        time_scale=args.time_scale,
        root=root,
    )
    print(check_summary(report, args.topic, root))
    if args.verbose:
        print(report.log)
    return 0 if report.score == report.max_score else 1


def _grade(args: argparse.Namespace) -> int:
    from labkit.grading.archive import open_submission
    from labkit.grading.runner import grade, graded_topics

    root = _root()
    if args.submission in ("solutions", "exercises"):
        report = grade(
            args.submission,
            args.topic or None,
            time_scale=args.time_scale,
            memory_limit_mb=args.memory_limit,
            root=root,
        )
    else:
        with open_submission(args.submission, args.topic or graded_topics(root)) as folder:
            report = grade(
                folder,
                args.topic or None,
                time_scale=args.time_scale,
                memory_limit_mb=args.memory_limit,
                root=root,
            )
    print(report.table())
    if args.verbose:
        print(report.log)
    if args.out:
        print(f"wrote {report.write_gradescope(args.out)}")
    return 0 if report.score == report.max_score else 1


def _exports(book: Gradebook, args: argparse.Namespace, roster: list[RosterEntry] | None) -> None:
    """Write the Canvas and Gradescope files asked for (see labkit.grading.exports)."""
    from labkit.grading import exports

    if not (args.canvas or args.gradescope or roster):
        return
    matched = exports.match(book, roster)
    if args.canvas:
        path = exports.write_canvas(args.canvas, matched, args.assignment)
        print(f"wrote {path} (Canvas: Grades > Import; column {args.assignment!r})")
    if args.gradescope:
        path = exports.write_gradescope(args.gradescope, matched)
        print(f"wrote {path} (Gradescope: the assignment's scores upload)")
    for line in matched.summary():
        print(line)


def _export_options(args: argparse.Namespace) -> list[RosterEntry] | None:
    """The roster (read before any grading, so that a bad one fails at once)."""
    from labkit.grading import exports

    if args.canvas and not args.assignment:
        raise ValueError(
            "--canvas needs --assignment: the Canvas column, e.g. 'Lab 3' (a new assignment) "
            "or 'Lab 3 (12345)' as Canvas's own export heads an existing one"
        )
    return exports.read_roster(args.roster) if args.roster else None


def _grade_all(args: argparse.Namespace) -> int:
    from labkit.grading import batch, lateness, regrade, similarity
    from labkit.grading.gradebook import Gradebook

    root = _root()
    policy = None
    if args.due or args.late_penalty is not None or args.late_cap is not None:
        policy = lateness.LatePolicy.parse(args.due, args.late_penalty, args.late_cap)
    roster = _export_options(args)
    options = dict(
        jobs=args.jobs,
        topics=args.topic or None,
        results_dir=args.results,
        time_scale=args.time_scale,
        memory_limit_mb=args.memory_limit,
        root=root,
    )
    if args.only or args.test:
        done = regrade.regrade(
            args.submissions, args.out, only=args.only, select=args.test, policy=policy, **options
        )
        book = done.book
        print(done.summary())
        print(
            f"updated {args.out}"
            + (
                f" and the results.json under {args.results}"
                if args.results
                else " (not the results.json: give --results to update them too)"
            )
        )
    else:
        late, lines = None, []
        if policy is not None:
            late, lines = lateness.class_lateness(batch.students(args.submissions), policy)
        tests, grades = batch.grade_all(args.submissions, **options)
        path = batch.write_gradebook(args.out, tests, grades, late)
        book = Gradebook.read(path)
        print(f"wrote {path}")
        if args.results:
            print(f"wrote a results.json per student under {args.results}")
        print(batch.summary(tests, grades))
        for line in lines:
            print(line)
    _exports(book, args, roster)
    if args.similarity:
        threshold = args.similarity_threshold
        report = similarity.compare_folder(
            args.submissions,
            book.topics,
            root,
            similarity.THRESHOLD if threshold is None else threshold,
        )
        print(f"wrote {similarity.write_report(args.similarity, report)}")
        print(report.summary())
    return 0


def _export(args: argparse.Namespace) -> int:
    from labkit.grading.gradebook import Gradebook

    if not (args.canvas or args.gradescope):
        raise ValueError("say what to write: --canvas FILE and/or --gradescope FILE")
    roster = _export_options(args)
    _exports(Gradebook.read(args.gradebook), args, roster)
    return 0


def _similarity(args: argparse.Namespace) -> int:
    from labkit.grading import similarity
    from labkit.grading.runner import graded_topics

    root = _root()
    valid = graded_topics(root)
    unknown = [t for t in args.topic or () if t not in valid]
    if unknown:
        raise ValueError(f"no topic {', '.join(unknown)}; the topics are: {', '.join(valid)}")
    threshold = similarity.THRESHOLD if args.threshold is None else args.threshold
    report = similarity.compare_folder(args.submissions, args.topic or valid, root, threshold)
    print(f"wrote {similarity.write_report(args.out, report)}")
    print(report.summary())
    return 0


def _autograder(args: argparse.Namespace) -> int:
    from labkit.grading.autograder import build_autograder

    root = _instructors_root()
    print(f"wrote {build_autograder(args.out, args.topic or None, root=root)} from {root}")
    return 0


def _release(args: argparse.Namespace) -> int:
    from labkit.grading import release

    root = _instructors_root()
    print(f"repository: {root}")
    if args.check:
        stale = release.stale_exercises(root)
        if stale:
            print(f"exercises/ is out of date ({', '.join(stale)}): run `labkit release`")
            return 1
        print("exercises/ is up to date")
        return 0
    changed = release.write_exercises(root)
    print(f"exercises/: {'updated ' + ', '.join(changed) if changed else 'up to date'}")
    if args.out:
        leaks = release.write_bundle(Path(args.out), root)
        if leaks:
            print(f"the release in {args.out} contains solution text:")
            for leak in leaks[:20]:
                print(f"  {leak.path}: {leak.text}")
            return 1
        print(f"wrote the student release to {args.out}")
    return 0


def _html(args) -> int:
    from labkit.viz.export import export_html

    pages = export_html(args.notebooks, args.out)
    print(f"wrote {len(pages)} page{'s' * (len(pages) != 1)} with MathJax to {args.out}")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="labkit", description="labkit: check, grade and release the lab"
    )
    commands = parser.add_subparsers(dest="command", required=True)

    check = commands.add_parser("check", help="grade your exercises on the visible tests")
    check.add_argument("topic", help="the topic, e.g. warmup")
    check.add_argument(
        "--submission",
        default=None,
        help="folder with <topic>.py (default: $LABKIT_SUBMISSION or exercises/)",
    )
    check.set_defaults(run=_check)

    grade = commands.add_parser("grade", help="grade a submission on all tests (instructors)")
    grade.add_argument(
        "submission", help="folder with the submitted <topic>.py files, or 'solutions'"
    )
    grade.add_argument(
        "--topic", action="append", help="topic to grade (repeatable; default: the files present)"
    )
    grade.add_argument("--out", help="write Gradescope's results.json here")
    grade.set_defaults(run=_grade)

    grade_all = commands.add_parser(
        "grade-all", help="grade a folder of submissions (a folder or .zip per student)"
    )
    grade_all.add_argument("submissions", help="folder with one folder or .zip per student")
    grade_all.add_argument("--jobs", type=int, default=1, help="submissions graded at once")
    grade_all.add_argument("--out", default="grades.csv", help="the CSV gradebook")
    grade_all.add_argument("--results", help="write each student's results.json under this folder")
    grade_all.add_argument(
        "--topic", action="append", help="topic to grade (repeatable; default: all graded topics)"
    )
    late = grade_all.add_argument_group("lateness (labkit.grading.lateness)")
    late.add_argument("--due", help="due date, ISO: 2026-12-24T23:59 (local) or ...+01:00")
    late.add_argument(
        "--late-penalty", type=float, metavar="FRACTION", help="off per started late day: 0.1"
    )
    late.add_argument(
        "--late-cap", type=float, metavar="FRACTION", help="largest penalty (default 1)"
    )
    again = grade_all.add_argument_group("regrade in place (labkit.grading.regrade)")
    again.add_argument(
        "--only", action="append", metavar="STUDENT", help="regrade this student (repeatable)"
    )
    again.add_argument(
        "--test", action="append", metavar="TEST", help="regrade this test (repeatable)"
    )
    grade_all.add_argument(
        "--similarity", metavar="REPORT", help="write the similarity report (.csv, else text)"
    )
    grade_all.add_argument(
        "--similarity-threshold",
        type=float,
        default=None,
        metavar="SCORE",
        help="report pairs (or functions) scoring at least this (default 0.5, measured)",
    )
    grade_all.set_defaults(run=_grade_all)

    export = commands.add_parser(
        "export", help="write Canvas / Gradescope files from a grade-all gradebook"
    )
    export.add_argument("gradebook", help="the CSV gradebook grade-all wrote")
    export.set_defaults(run=_export)

    similar = commands.add_parser(
        "similarity", help="report similar submissions (plagiarism hints), without grading"
    )
    similar.add_argument("submissions", help="folder with one folder or .zip per student")
    similar.add_argument("--out", default="similarity.csv", help="the report (.csv, else text)")
    similar.add_argument("--topic", action="append", help="topic (repeatable; default: all)")
    similar.add_argument(
        "--threshold", type=float, default=None, metavar="SCORE", help="default 0.5 (measured)"
    )
    similar.set_defaults(run=_similarity)

    for command in (grade_all, export):
        lms = command.add_argument_group("Canvas and Gradescope (labkit.grading.exports)")
        lms.add_argument("--roster", help="CSV with id,name,email,sis_id,section columns")
        lms.add_argument("--canvas", metavar="CSV", help="write Canvas's gradebook import file")
        lms.add_argument("--assignment", help="the Canvas column: 'Lab 3' or 'Lab 3 (12345)'")
        lms.add_argument("--gradescope", metavar="CSV", help="write Gradescope's scores file")

    for command in (check, grade, grade_all):
        command.add_argument(
            "--time-scale", type=float, default=None, help="factor on every time limit"
        )
    for command in (grade, grade_all):
        command.add_argument(
            "--memory-limit", type=float, default=None, metavar="MB", help="student worker memory"
        )
    for command in (check, grade):
        command.add_argument(
            "-v", "--verbose", action="store_true", help="also print pytest's output"
        )

    autograder = commands.add_parser("autograder", help="write the Gradescope autograder bundle")
    autograder.add_argument("--out", default="autograder.zip", help="the zip to write")
    autograder.add_argument(
        "--topic", action="append", help="topic to grade (repeatable; default: all graded topics)"
    )
    autograder.set_defaults(run=_autograder)

    html = commands.add_parser(
        "html", help="write notebooks as HTML pages whose maths renders offline"
    )
    html.add_argument("notebooks", nargs="+", help="the .ipynb files")
    html.add_argument("--out", default="html", help="the folder for the pages and MathJax")
    html.set_defaults(run=_html)

    release = commands.add_parser(
        "release", help="regenerate exercises/ and write a student release"
    )
    release.add_argument("--out", help="write the student bundle to this folder")
    release.add_argument(
        "--check", action="store_true", help="only check that exercises/ is up to date"
    )
    release.set_defaults(run=_release)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``labkit`` console script."""
    args = _parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, OSError) as error:
        print(f"labkit {args.command}: {error}", file=sys.stderr)
        return 2
    except (GradingError, ReleaseError) as error:
        print(f"labkit {args.command}: {type(error).__name__}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
