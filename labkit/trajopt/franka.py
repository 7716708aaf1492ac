"""The named Franka trajectory problems of notebook 03 and the graded tests.

Each problem moves the Franka in one of the lab's scenes from a start configuration at
rest into a :class:`~labkit.trajopt.problem.GoalRegion` at rest: the ``ee`` site within a
± 2 cm box around the hand at a goal configuration, its approach axis within 10° of the
hand's there. The library's problems are the queries of
:data:`labkit.planning.FRANKA_QUERIES` (the notebook shows them). The graded tests hold
back problems of their own, with their warm starts, beside the hidden tests
(``tests/graded/hidden_data/``): a :class:`FrankaTrajectory` passed to
:func:`trajectory_problem` and :func:`warm_start` instead of a name, so that nothing only
hidden tests use ships with the library.

Every problem has a stored warm start (:func:`warm_start`): RRT-Connect + shortcut of the
reference planner, resampled by arc length to ``knots + 1`` knots with the quintic
rest-to-rest profile (``scripts/make_warm_starts.py`` writes them; the library's file is
``labkit/trajopt/data/warm_starts.npz``). A warm start is collision-free at its
waypoints' segments but not at the chords between its knots, nor within the torque
limits everywhere: it is a guess for an optimiser, not a solution.

Why stored: a planner run costs seconds and depends on its seed; the optimisers and
the grader must start from the same guess every time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from labkit.planning.franka import FRANKA_QUERIES
from labkit.robots.scenes import Obstacle
from labkit.trajopt.problem import GoalRegion, TrajectoryProblem
from labkit.validation import whole

__all__ = [
    "FrankaTrajectory",
    "PROBLEMS",
    "SHOWN",
    "WARM_STARTS",
    "trajectory_problem",
    "trajectory_spec",
    "warm_start",
    "resample_by_arc_length",
    "scene_arm",
]

#: where the stored warm starts are (one (N+1, 7) array per problem name)
WARM_STARTS = Path(__file__).with_name("data") / "warm_starts.npz"

#: the goal box's half extent (m) and the approach cone's half angle (rad)
GOAL_HALF_EXTENT = 0.02
GOAL_ANGLE = math.radians(10.0)


@dataclass(frozen=True)
class FrankaTrajectory:
    """One named problem: the ``scene`` (with extra ``obstacles``), the ``start`` and the
    ``goal_q`` whose hand pose centres the goal region, the ``duration`` (s), ``knots``, its
    ``name`` (the key of its warm start) and the file of its warm start (``warm_starts``;
    None: the library's :data:`WARM_STARTS`)."""

    scene: str
    start: tuple[float, ...]
    goal_q: tuple[float, ...]
    duration: float
    obstacles: tuple[Obstacle, ...] = field(default=())
    knots: int = 50
    name: str = ""
    warm_starts: Path | None = None


PROBLEMS: dict[str, FrankaTrajectory] = {
    name: FrankaTrajectory(name, *FRANKA_QUERIES[name], 3.0, name=name)
    for name in ("table_clutter", "shelf", "narrow_passage")
}

#: the problems the notebook shows: every problem of the library
SHOWN = tuple(PROBLEMS)


def trajectory_spec(problem: str | FrankaTrajectory) -> FrankaTrajectory:
    """The :class:`FrankaTrajectory` of ``problem``: a key of :data:`PROBLEMS`, or a spec of
    the caller's (returned as it is, once it has a name)."""
    if isinstance(problem, FrankaTrajectory):
        if not problem.name:
            raise ValueError("a FrankaTrajectory passed instead of a name needs its name")
        return problem
    if not isinstance(problem, str) or problem not in PROBLEMS:
        raise ValueError(
            f"unknown trajectory problem {problem!r}; valid names: {', '.join(PROBLEMS)}"
        )
    return PROBLEMS[problem]


@cache
def scene_arm(problem: str | FrankaTrajectory):
    """The arm (``labkit.load_arm``) of ``problem`` (a name or a spec) in its scene, loaded
    once."""
    from labkit.robots.arm import load_arm

    spec = trajectory_spec(problem)
    return load_arm(spec.scene, spec.obstacles)


def trajectory_problem(
    problem: str | FrankaTrajectory, knots: int | None = None
) -> TrajectoryProblem:
    """The :class:`TrajectoryProblem` of ``problem`` (a key of :data:`PROBLEMS`, or a
    :class:`FrankaTrajectory` of the caller's), in a freshly loaded arm; ``knots``
    overrides the problem's (the warm start is then resampled, see :func:`warm_start`)."""
    from labkit.robots.arm import load_arm

    spec = trajectory_spec(problem)
    arm = load_arm(spec.scene, spec.obstacles)
    position, rotation = arm.fk(np.array(spec.goal_q))
    goal = GoalRegion(
        centre=position,
        half_extents=np.full(3, GOAL_HALF_EXTENT),
        axis=rotation[:, 2],
        angle=GOAL_ANGLE,
    )
    return TrajectoryProblem(
        arm,
        np.array(spec.start),
        goal,
        spec.duration,
        knots=spec.knots if knots is None else knots,
        name=spec.name,
    )


@cache
def _stored(file: Path) -> dict[str, np.ndarray]:
    if not file.is_file():
        raise ValueError(
            f"the warm starts file {file.name} is missing (scripts/make_warm_starts.py writes it)"
        )
    with np.load(file) as data:
        return {key: data[key] for key in data.files}


def warm_start(problem: str | FrankaTrajectory, knots: int | None = None) -> np.ndarray:
    """The stored warm start of ``problem`` (a name or a spec): knots (N+1, 7), a copy. With
    ``knots`` other than the stored count, the stored knots are resampled by arc length (the
    quintic profile again)."""
    spec = trajectory_spec(problem)
    stored = _stored(Path(spec.warm_starts or WARM_STARTS))
    if spec.name not in stored:
        raise ValueError(
            f"no stored warm start for {spec.name!r} (run scripts/make_warm_starts.py); "
            f"stored: {', '.join(stored)}"
        )
    knots_stored = stored[spec.name]
    wanted = spec.knots if knots is None else knots
    if wanted == len(knots_stored) - 1:
        return knots_stored.copy()
    return resample_by_arc_length(knots_stored, wanted)


def resample_by_arc_length(waypoints, knots: int) -> np.ndarray:
    """Knots (knots + 1, 7) along the polyline ``waypoints`` (W, 7) at the arc lengths
    ``s(τ_k)·L``, ``τ_k = k / knots``, ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` (rest to rest), ``L``
    the polyline's length: the first knot is the first waypoint, the last the last."""
    waypoints = np.asarray(waypoints, dtype=float)
    if waypoints.ndim != 2 or waypoints.shape[1] != 7 or len(waypoints) < 2:
        raise ValueError(f"waypoints must have shape (W, 7), W >= 2, got {waypoints.shape}")
    knots = whole(knots, "knots", 2)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    tau = np.linspace(0.0, 1.0, knots + 1)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2) * arc[-1]
    return np.stack([np.interp(s, arc, waypoints[:, j]) for j in range(7)], axis=1)
