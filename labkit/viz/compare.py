"""Planners side by side on one problem: success, time, collision checks and path length.

:func:`compare_planners` runs every planner once per seed, re-checks each path
with :func:`~labkit.planning.verify_path` (a path it rejects counts as a failure,
with the reason kept) and, given a ``shortcut``, shortens every valid path. Its
:class:`Comparison` prints as the notebook's table::

    planner      solved  time (ms)   checks          length
    RRT             3/3         52     9120    16.03 → 13.77

Medians, not means: one unlucky seed (a planner that needs ten times the usual
iterations) would otherwise decide the row. Times are wall-clock and only
compare planners run in the same call.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from labkit.planning import Path, PlanningProblem, verify_path

__all__ = ["Comparison", "PlannerSummary", "compare_planners"]

#: ``plan(problem, rng)`` returns a Path or None
Planner = Callable[[PlanningProblem, np.random.Generator], Path | None]
#: ``shortcut(problem, path, rng)`` returns a Path no longer than ``path``
Shortcut = Callable[[PlanningProblem, Path, np.random.Generator], Path]


@dataclass(frozen=True)
class PlannerSummary:
    """One planner over all seeds. Time and checks are medians over every run; lengths are
    medians over the valid paths (NaN when there is none, or no shortcut was given)."""

    name: str
    runs: int
    #: runs that returned a path which ``verify_path`` accepts
    solved: int
    #: median seconds per plan
    time: float
    #: median configurations collision-checked per plan (``problem.checks``)
    checks: float
    #: median length of the valid paths
    length: float
    #: median length of the valid paths after ``shortcut``
    shortcut_length: float
    #: for each rejected path (or rejected shortcut): the seed and the first problem found
    problems: tuple[str, ...] = ()


@dataclass(frozen=True)
class Comparison:
    """The rows of :func:`compare_planners`, one per planner, in the order given."""

    problem: str
    rows: tuple[PlannerSummary, ...]

    def row(self, name: str) -> PlannerSummary:
        """The row of planner ``name``; a ValueError lists the planners compared."""
        for row in self.rows:
            if row.name == name:
                return row
        names = ", ".join(repr(r.name) for r in self.rows)
        raise ValueError(f"no planner {name!r} in this comparison; planners: {names}")

    def __str__(self) -> str:
        width = max([12, *(len(r.name) for r in self.rows)])
        header = f"{'solved':>6s} {'time (ms)':>10s} {'checks':>8s} {'length':>15s}"
        lines = [f"{'planner':{width}s} {header}"]
        for r in self.rows:
            lines.append(
                f"{r.name:{width}s} {r.solved:3d}/{r.runs:<2d} {r.time * 1e3:10.0f} "
                f"{r.checks:8.0f} {r.length:7.2f} → {r.shortcut_length:5.2f}"
            )
        lines += [f"  {r.name}: {text}" for r in self.rows for text in r.problems]
        return "\n".join(lines)


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else math.nan


def compare_planners(
    problem: PlanningProblem,
    planners: Mapping[str, Planner],
    seeds: Iterable[int] = range(5),
    shortcut: Shortcut | None = None,
) -> Comparison:
    """Run each of ``planners`` (name → ``plan(problem, rng)``) once per seed on ``problem``.

    Run ``s`` gets ``np.random.default_rng(s)`` and the problem's counters reset, so
    ``checks`` counts that plan alone; ``shortcut(problem, path, rng)`` gets a fresh
    generator of the same seed. Every path and every shortcut path is checked with
    :func:`~labkit.planning.verify_path`.
    """
    if not isinstance(problem, PlanningProblem):
        raise TypeError(f"problem must be a PlanningProblem, got {type(problem).__name__}")
    seeds = [int(s) for s in seeds]
    if not planners or not seeds:
        raise ValueError("compare_planners needs at least one planner and one seed")
    rows = []
    for name, plan in planners.items():
        times, checks, lengths, shortened, problems = [], [], [], [], []
        for seed in seeds:
            problem.reset_counters()
            started = time.perf_counter()
            result = plan(problem, np.random.default_rng(seed))
            times.append(time.perf_counter() - started)
            checks.append(problem.checks)
            if result is None:
                continue
            found = verify_path(problem, result)
            if found:
                problems.append(f"seed {seed}: {found[0]}")
                continue
            lengths.append(result.length())
            if shortcut is not None:
                short = shortcut(problem, result, np.random.default_rng(seed))
                found = verify_path(problem, short)
                if found:
                    problems.append(f"seed {seed}, after shortcut: {found[0]}")
                else:
                    shortened.append(short.length())
        rows.append(
            PlannerSummary(
                name=name,
                runs=len(seeds),
                solved=len(lengths),
                time=_median(times),
                checks=_median(checks),
                length=_median(lengths),
                shortcut_length=_median(shortened),
                problems=tuple(problems),
            )
        )
    return Comparison(problem.name, tuple(rows))
