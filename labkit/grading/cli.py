"""The ``labkit`` command.

::

    labkit check TOPIC                      # student: grade exercises/ on the visible tests
    labkit grade SUBMISSION [--topic T ...] [--out results.json]   # instructor: all tests
    labkit grade-all SUBMISSIONS_DIR --jobs N --out grades.csv [--results DIR]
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

from labkit.grading.release import ReleaseError
from labkit.grading.runner import GradingError
from labkit.submission import ROOT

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


def _grade_all(args: argparse.Namespace) -> int:
    from labkit.grading import batch

    tests, grades = batch.grade_all(
        args.submissions,
        jobs=args.jobs,
        topics=args.topic or None,
        results_dir=args.results,
        time_scale=args.time_scale,
        memory_limit_mb=args.memory_limit,
        root=_root(),
    )
    print(f"wrote {batch.write_gradebook(args.out, tests, grades)}")
    if args.results:
        print(f"wrote a results.json per student under {args.results}")
    print(batch.summary(tests, grades))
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
    grade_all.set_defaults(run=_grade_all)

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
