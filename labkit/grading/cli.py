"""The ``labkit`` command.

::

    labkit check TOPIC                      # student: grade exercises/ on the visible tests
    labkit grade SUBMISSION_DIR [--topic T ...] [--out results.json]   # instructor: all tests
    labkit release [--out DIR] [--check]    # regenerate exercises/ [and write a student bundle]

Exit status: 0 when every graded test passed (``check``/``grade``) or the
release is clean, 1 when some test failed, ``exercises/`` is stale
(``--check``) or a release leaks solution text, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from labkit.grading.release import ReleaseError
from labkit.grading.runner import GradingError

__all__ = ["main"]


def _check(args: argparse.Namespace) -> int:
    from labkit.grading import check_summary, grade

    report = grade(
        args.submission, [args.topic], visibility={"visible"}, time_scale=args.time_scale
    )
    print(check_summary(report, args.topic))
    if args.verbose:
        print(report.log)
    return 0 if report.score == report.max_score else 1


def _grade(args: argparse.Namespace) -> int:
    from labkit.grading.runner import grade

    report = grade(args.submission, args.topic or None, time_scale=args.time_scale)
    print(report.table())
    if args.verbose:
        print(report.log)
    if args.out:
        print(f"wrote {report.write_gradescope(args.out)}")
    return 0 if report.score == report.max_score else 1


def _release(args: argparse.Namespace) -> int:
    from labkit.grading import release

    if args.check:
        stale = release.stale_exercises()
        if stale:
            print(f"exercises/ is out of date ({', '.join(stale)}): run `labkit release`")
            return 1
        print("exercises/ is up to date")
        return 0
    changed = release.write_exercises()
    print(f"exercises/: {'updated ' + ', '.join(changed) if changed else 'up to date'}")
    if args.out:
        leaks = release.write_bundle(Path(args.out))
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

    for command in (check, grade):
        command.add_argument(
            "--time-scale", type=float, default=None, help="factor on every time limit"
        )
        command.add_argument(
            "-v", "--verbose", action="store_true", help="also print pytest's output"
        )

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
