"""Measure how long each graded test takes on the reference, in-process, and write the table
the suite's wrong answers are dealt into quarters by (``tests/fixtures/wrong/durations.json``:
seconds per test, by topic). Only the balance of the rotation reads it: a stale table costs
time, never a check. Not released to students (it grades the solutions).

    .venv/bin/python scripts/time_graded_tests.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from labkit.grading.runner import grade, graded_topics  # noqa: E402

OUT = ROOT / "tests" / "fixtures" / "wrong" / "durations.json"


def main() -> None:
    report = grade("solutions", graded_topics(ROOT), isolate=False, processes=1)
    table: dict[str, dict[str, float]] = {}
    for result in report.results:
        name = result.test.name.partition("[")[0]
        times = table.setdefault(result.test.topic, {})
        times[name] = round(times.get(name, 0.0) + result.duration, 2)
    OUT.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    print(f"{sum(map(len, table.values()))} tests, {report.execution_time:.0f} s: {OUT}")


if __name__ == "__main__":
    main()
