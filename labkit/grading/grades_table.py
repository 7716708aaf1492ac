"""The table of points that a pytest run on graded tests prints at its end ("labkit grades").

Each phase's report of a graded test carries ``("labkit", {"points", "visibility",
"feedback"})`` among its user properties (the plugin's ``pytest_runtest_makereport``). A
test's row is decided by its first phase that failed or was skipped: failed, with that
phase's feedback (or "failed"), or failed as "skipped"; a test passes only when no phase
did either, and scores its points only then. One line per test (its name, the points it got,
the points it is worth, the first line of its feedback, "ok" for a pass without any, cut to
100 characters), then the total.

The table is built from the reports alone, not from the collected items: the reports are
what reaches the process that prints it, under pytest-xdist too. A plain ``pytest`` run on the
graded tests (the reference, a student's own check) so shows points and feedback without the
grader's stream of results.
"""

from __future__ import annotations

from labkit.grading.feedback import truncate

__all__ = ["GradesTable"]


class GradesTable:
    """The rows of the table, by node id: ``(points, status, feedback)``."""

    def __init__(self):
        self.rows: dict[str, tuple[float, str, str]] = {}

    def record(self, report) -> None:
        """Take one phase's report into its test's row (reports of other tests are ignored)."""
        properties = dict(report.user_properties).get("labkit")
        if properties is None:
            return
        points = properties["points"]
        _, status, feedback = self.rows.get(report.nodeid, (points, "passed", ""))
        if report.failed and status != "failed":
            status, feedback = "failed", properties["feedback"] or "failed"
        elif report.skipped and status == "passed":
            status, feedback = "failed", "skipped"
        self.rows[report.nodeid] = (points, status, feedback)

    def write(self, terminalreporter) -> None:
        """Print the table in a section of pytest's terminal summary (nothing without rows)."""
        if not self.rows:
            return
        width = max(len(nodeid.rpartition("::")[2]) for nodeid in self.rows)
        write = terminalreporter.write_line
        terminalreporter.section("labkit grades")
        write(f"{'test':<{width}}  points  max  feedback")
        score = total = 0.0
        for nodeid, (points, status, feedback) in self.rows.items():
            got = points if status == "passed" else 0.0
            score, total = score + got, total + points
            line = (feedback or "ok").splitlines()[0] if feedback or status == "passed" else ""
            write(
                f"{nodeid.rpartition('::')[2]:<{width}}  {got:>6g}  {points:>3g}  {truncate(line, 100)}"
            )
        write(f"{'total':<{width}}  {score:>6g}  {total:>3g}")
