"""The grader's side of planning: a returned path re-checked at a finer resolution, and what is
wrong with what a planner returned, in words a student can act on."""

from __future__ import annotations

import numpy as np

from labkit.planning.path import Path
from labkit.planning.problem import PlanningProblem, format_q

__all__ = ["planner_problems", "verify_path"]


def _limit(problems: list[str], more: int, what: str) -> list[str]:
    return problems + ([f"... and {more} more {what}"] if more > 0 else [])


def verify_path(
    problem: PlanningProblem,
    path: object,
    resolution: float | None = None,
    tol: float = 1e-6,
    max_reports: int = 3,
) -> list[str]:
    """Problems with ``path`` as a solution of ``problem``; an empty list means valid.

    ``path`` may be a :class:`Path` or anything ``np.array`` turns into an
    (N, dof) array of numbers; it is converted exactly once and only the
    resulting float array is checked. Segments are re-checked at
    ``resolution`` (default: a quarter of the problem's). ``tol`` is the
    allowed Euclidean distance of the first/last waypoint from start/goal.
    Never touches the problem's counters.
    """
    resolution = problem.resolution / 4 if resolution is None else float(resolution)
    if path is None:
        return ["no path was returned (got None)"]
    raw = path.waypoints if isinstance(path, Path) else path
    what = "Path.waypoints" if isinstance(path, Path) else "the path"
    try:
        array = np.array(raw)
        if array.dtype.kind not in "biuf":
            return [
                f"{what} must be an (N, {problem.dof}) array of real numbers, got "
                f"{type(raw).__name__} converting to dtype {array.dtype}"
            ]
        waypoints = np.array(array, dtype=float)
    except Exception as error:  # anything a weird object raises is the submission's fault
        return [
            f"{what} must be a Path or an (N, {problem.dof}) array of waypoints; converting "
            f"{type(raw).__name__} failed: {type(error).__name__}: {error}"
        ]
    if waypoints.ndim != 2 or waypoints.shape[1] != problem.dof or len(waypoints) < 1:
        return [
            f"{what} must have shape (N, {problem.dof}) (N waypoints of {problem.dof} "
            f"coordinates), got shape {waypoints.shape}"
        ]
    bad_rows = np.flatnonzero(~np.all(np.isfinite(waypoints), axis=1))
    if len(bad_rows):
        return [f"waypoints {bad_rows[:10].tolist()} contain NaN or inf"]

    problems = []
    start_error = float(np.linalg.norm(waypoints[0] - problem.start))
    if not start_error <= tol:
        problems.append(
            f"the path starts at {format_q(waypoints[0])}, not at the start {format_q(problem.start)} "
            f"(off by {start_error:.3g} > tolerance {tol:g})"
        )
    goal_error = float(np.linalg.norm(waypoints[-1] - problem.goal))
    if not goal_error <= tol:
        problems.append(
            f"the path ends at {format_q(waypoints[-1])}, not at the goal {format_q(problem.goal)} "
            f"(off by {goal_error:.3g} > tolerance {tol:g})"
        )
    outside = (waypoints < problem.lower) | (waypoints > problem.upper)
    out_rows = np.flatnonzero(outside.any(axis=1))
    reports = []
    for k in out_rows[:max_reports]:
        j = int(np.flatnonzero(outside[k])[0])
        reports.append(
            f"waypoint {k} = {format_q(waypoints[k])} leaves the bounds: coordinate {j} = "
            f"{waypoints[k, j]:.4g} is not in [{problem.lower[j]:.4g}, {problem.upper[j]:.4g}]"
        )
    problems += _limit(reports, len(out_rows) - max_reports, "waypoints out of bounds")
    if len(out_rows):
        return problems  # segments outside the box cannot be collision-checked meaningfully

    reports, count = [], 0
    colliding = np.flatnonzero(~problem._valid_uncounted(waypoints, exact=True))
    for k in colliding[:max_reports]:
        reports.append(
            f"waypoint {k} = {format_q(waypoints[k])} is {problem.explain(waypoints[k], exact=True)}"
        )
    problems += _limit(reports, len(colliding) - max_reports, "colliding waypoints")

    reports = []
    for k in range(len(waypoints) - 1):
        if k in colliding or k + 1 in colliding:
            continue
        hit = problem.first_invalid_on_edge(waypoints[k], waypoints[k + 1], resolution, exact=True)
        if hit is None:
            continue
        count += 1
        if len(reports) < max_reports:
            t, q = hit
            reports.append(
                f"segment {k} (waypoint {k} → {k + 1}) collides at t = {t:.3f}, "
                f"q = {format_q(q)}: {problem.explain(q, exact=True)} "
                f"(checked at resolution {resolution:g})"
            )
    return problems + _limit(reports, count - len(reports), "colliding segments")


def planner_problems(
    problem: PlanningProblem, result: object, function: str, **verify
) -> list[str]:
    """What is wrong with ``result`` as the answer of planner ``function``; empty if nothing.

    A planner must return a :class:`Path` whose waypoints pass
    :func:`verify_path` (``verify`` is passed on to it); a list, an array
    or None get a message that says what was returned instead.
    """
    if result is None:
        return [f"{function} returned None: it found no path on {problem.name!r}"]
    if not isinstance(result, Path):
        hint = (
            " (wrap the waypoints: return Path(np.array(waypoints), stats))"
            if isinstance(result, list | tuple | np.ndarray)
            else ""
        )
        return [
            f"{function} must return a labkit.planning.Path or None, got a "
            f"{type(result).__name__}{hint}"
        ]
    return [
        f"{function} on {problem.name!r}: {text}" for text in verify_path(problem, result, **verify)
    ]
