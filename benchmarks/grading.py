"""Grading throughput and the cost of isolating student code.

Three measurements, each against a peer measured in the same run:

0. **a student's check**: ``labkit check <topic>`` (the visible tests, in
   the worker) on the reference, per topic, with one grading process (serial)
   and with two (both cores, the default); the target is 10 s per topic
   on a 2-core laptop;

1. **per call**: a function of a submission called through the student
   worker (:mod:`labkit.grading.isolation`) against the same function called
   in this process — an empty call, a (7,) array, an arm whose state did not
   change since the last call (the closed-loop case) and one whose state did;
2. **per submission**: ``labkit grade-all`` on copies of ``solutions/`` for
   the whole course (or ``--topic``), serially and with ``--jobs 2``;
   seconds per submission and submissions per hour. ``--in-process`` also
   grades serially without the worker (as before isolation) for the ratio.

::

    python benchmarks/grading.py                       # the whole course, 2 submissions
    python benchmarks/grading.py --checks-only         # labkit check per topic, 1 vs 2 processes
    python benchmarks/grading.py --topic warmup --submissions 4 --in-process
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

import labkit
from labkit.grading import batch, isolation
from labkit.grading.runner import grade, graded_topics
from labkit.submission import ROOT

PROBE = """\
import numpy as np


def nothing():
    return None


def echo(arm, x, *rest, **kwargs):
    return x
"""


def _per_call(calls: int) -> None:
    folder = Path(tempfile.mkdtemp(prefix="labkit-bench-"))
    (folder / "probe.py").write_text(PROBE)
    namespace: dict = {}
    exec(PROBE, namespace)
    session = isolation.Session(str(folder))
    proxy = session.module("probe")
    arm, q = labkit.load_arm("empty"), np.zeros(7)

    def moving(module):
        arm.data.qpos[0] += 1e-9
        return module["echo"](arm, q)

    cases = {
        "empty call": lambda m: m["nothing"](),
        "(7,) array in and out": lambda m: m["echo"](None, q),
        "arm (unchanged) + array": lambda m: m["echo"](arm, q),
        "arm (new state) + array": moving,
    }
    remote = {"nothing": proxy.nothing, "echo": proxy.echo}
    print(f"per call ({calls} calls each), student worker vs in this process:")
    for name, case in cases.items():
        timings = []
        for module in (remote, namespace):
            case(module)
            start = time.perf_counter()
            for _ in range(calls):
                case(module)
            timings.append((time.perf_counter() - start) / calls)
        overhead = timings[0] - timings[1]
        print(
            f"  {name:<26} worker {1e6 * timings[0]:8.1f} µs   in process {1e6 * timings[1]:6.2f} µs"
            f"   overhead {1e6 * overhead:8.1f} µs"
        )
    session.close()
    shutil.rmtree(folder, ignore_errors=True)


def _per_check(topics: list[str], repeats: int) -> None:
    print(f"labkit check on solutions/ (visible tests; best of {repeats}):")
    print(f"  {'topic':<18}{'tests':>6}{'serial s':>10}{'2 processes s':>15}{'speed-up':>10}")
    for topic in topics:
        timings = {}
        for processes in (1, 2):
            best = float("inf")
            for _ in range(repeats):
                start = time.perf_counter()
                report = grade(
                    "solutions", [topic], visibility={"visible"}, processes=processes, isolate=True
                )
                best = min(best, time.perf_counter() - start)
                assert report.score == report.max_score, f"the reference lost points in {topic}"
            timings[processes] = best
        print(
            f"  {topic:<18}{len(report.results):>6}{timings[1]:>10.1f}{timings[2]:>15.1f}"
            f"{timings[1] / timings[2]:>9.2f}x"
        )


def _per_submission(topics: list[str], count: int, in_process: bool) -> None:
    with tempfile.TemporaryDirectory(prefix="labkit-bench-") as tmp:
        folder = Path(tmp) / "submissions"
        for index in range(count):
            target = folder / f"student{index:03d}"
            target.mkdir(parents=True)
            for topic in topics:
                shutil.copy(ROOT / "solutions" / f"{topic}.py", target)
        runs = {"serial": 1, "--jobs 2": 2}
        seconds = {}
        for name, jobs in runs.items():
            start = time.perf_counter()
            tests, grades = batch.grade_all(folder, jobs=jobs, topics=topics, progress=None)
            seconds[name] = (time.perf_counter() - start) / count
            maximum = sum(t.points for t in tests)
            full = sum(1 for g in grades if g.total == maximum)
            assert full == count, f"{count - full} reference submissions lost points"
        if in_process:
            start = time.perf_counter()
            for index in range(count):
                grade(folder / f"student{index:03d}", topics, isolate=False)
            seconds["serial, in process"] = (time.perf_counter() - start) / count
    print(f"per submission ({count} copies of solutions/, topics: {', '.join(topics)}):")
    for name, value in seconds.items():
        print(
            f"  {name:<20} {value:7.2f} s per submission   {3600 / value:7.0f} submissions per hour"
        )
    print(f"  --jobs 2 vs serial: {seconds['serial'] / seconds['--jobs 2']:.2f}x the throughput")
    if in_process:
        ratio = seconds["serial"] / seconds["serial, in process"]
        print(f"  isolation costs {ratio:.2f}x the time of in-process grading")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--topic", action="append", help="topics (default: every graded topic)")
    parser.add_argument("--submissions", type=int, default=2, help="copies of solutions/ to grade")
    parser.add_argument("--calls", type=int, default=2000, help="calls per per-call case")
    parser.add_argument(
        "--in-process", action="store_true", help="also grade without the student worker"
    )
    parser.add_argument("--skip-grading", action="store_true", help="only the per-call numbers")
    parser.add_argument("--checks-only", action="store_true", help="only the per-topic checks")
    parser.add_argument("--repeats", type=int, default=1, help="runs per check (the best counts)")
    args = parser.parse_args()
    if not args.skip_grading:
        _per_check(args.topic or graded_topics(), args.repeats)
    if args.checks_only:
        return
    _per_call(args.calls)
    if not args.skip_grading:
        _per_submission(args.topic or graded_topics(), args.submissions, args.in_process)


if __name__ == "__main__":
    main()
