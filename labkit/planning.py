"""Planning problems shared by the 2-D worlds and the Franka arm, paths, and the path checker.

A :class:`PlanningProblem` is a configuration space ``C = [lower, upper] ⊂ R^dof``
with a collision test, a start and a goal. A configuration ``q`` is *valid*
when ``lower <= q <= upper`` and it is collision-free. A straight segment
``q(t) = q_a + t (q_b - q_a)``, ``t ∈ [0, 1]``, is valid when the
configurations ``q(k / n)``, ``k = 0..n`` with ``n = ceil(‖q_b - q_a‖ / resolution)``
are (so consecutive checks are at most ``resolution`` apart, Euclidean).

Student planners return a :class:`Path`; the grader calls :func:`verify_path`,
which re-checks the path at a finer resolution than the planner used.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache, partial
from typing import TYPE_CHECKING, Any

import numpy as np

from labkit.returns import register_return_type
from labkit.validation import as_configuration, as_configurations

if TYPE_CHECKING:
    from labkit.arm import FrankaArm
    from labkit.world2d import World2D

__all__ = [
    "FRANKA_QUERIES",
    "PlanningProblem",
    "Path",
    "franka_problem",
    "planner_problems",
    "verify_path",
]

#: start and goal joint angles of the Franka notebook problems, per scene
FRANKA_QUERIES: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # from beside the pillar (hand down) to its other side, between the boxes and balls
    "table_clutter": (
        (0.158, -0.083, 0.165, -2.08, 0.015, 1.999, 1.102),
        (1.291, -0.731, -1.318, -2.042, -0.719, 1.761, 2.574),
    ),
    # from the lower compartment of the shelf to the middle one, hand pointing in
    "shelf": (
        (-0.126, -0.284, -0.049, -2.264, 2.724, 2.701, 1.153),
        (0.07, -0.06, 0.007, -1.563, -0.849, 3.039, 0.062),
    ),
    # from in front of the wall (hand down) to reaching through its window
    "narrow_passage": (
        (-0.186, -0.639, -0.524, -2.271, -0.305, 1.693, 0.204),
        (-0.672, -0.49, 0.63, -2.243, 2.819, 2.834, 1.376),
    ),
}


def _fmt(q: np.ndarray) -> str:
    return np.array2string(np.asarray(q, dtype=float), precision=3, separator=", ")


def _closer_than(world: World2D, margin: float, qs: np.ndarray) -> np.ndarray:
    """Flags (N,): within ``margin`` of an obstacle (signed distance ``<= margin``)."""
    return world.signed_distance_batch(qs) <= margin


def _penetrates(arm: FrankaArm, depth: float, qs: np.ndarray) -> np.ndarray:
    """Flags (N,): some contact of the arm at ``q`` penetrates deeper than ``depth``."""
    return np.array([any(d < -depth for _, _, d in arm.contacts(q)) for q in qs], dtype=bool)


@lru_cache(maxsize=256)
def _bisection_order(steps: int) -> np.ndarray:
    """Indices ``0..steps``: both ends, then midpoints coarse to fine (finds collisions early)."""
    order, queue = [0, steps], [(0, steps)]
    while queue:
        lo, hi = queue.pop(0)
        if hi - lo < 2:
            continue
        mid = (lo + hi) // 2
        order.append(mid)
        queue += [(lo, mid), (mid, hi)]
    return np.array(order[: steps + 1] if steps > 0 else [0])


@lru_cache(maxsize=256)
def _fractions(steps: int) -> np.ndarray:
    """``linspace(0, 1, steps + 1)`` (read-only, cached)."""
    fractions = np.linspace(0.0, 1.0, steps + 1)
    fractions.flags.writeable = False
    return fractions


@lru_cache(maxsize=256)
def _bisection_fractions(steps: int) -> np.ndarray:
    """``linspace(0, 1, steps + 1)`` in :func:`_bisection_order` (read-only, cached)."""
    fractions = np.linspace(0.0, 1.0, steps + 1)[_bisection_order(steps)]
    fractions.flags.writeable = False
    return fractions


class PlanningProblem:
    """A start/goal query in a box-bounded configuration space with a collision test.

    Use :meth:`from_world` or :meth:`from_arm`. ``checks`` counts the
    configurations checked by :meth:`is_valid`, :meth:`is_valid_batch`,
    :meth:`first_invalid` and :meth:`edge_valid`, ``edge_checks`` the calls to
    :meth:`edge_valid`; :meth:`reset_counters` zeroes both.

    ``first_collision`` (optional) returns the index of the first colliding
    row of a batch, or -1, checking rows in order and stopping there (e.g.
    :meth:`FrankaArm.first_collision`); without it, ``collision_batch`` is
    called on growing chunks of the batch.
    """

    #: size of the first chunk when ``first_collision`` is emulated with ``collision_batch``
    first_chunk = 4

    def __init__(
        self,
        lower,
        upper,
        start,
        goal,
        collision_batch: Callable[[np.ndarray], np.ndarray],
        resolution: float,
        *,
        exact_collision_batch: Callable[[np.ndarray], np.ndarray] | None = None,
        first_collision: Callable[[np.ndarray], int] | None = None,
        margin: float = 0.0,
        name: str = "problem",
        world: World2D | None = None,
        arm: FrankaArm | None = None,
    ):
        self.lower = np.array(lower, dtype=float)
        self.upper = np.array(upper, dtype=float)
        if self.lower.ndim != 1 or self.lower.shape != self.upper.shape:
            raise ValueError(
                f"lower and upper must be vectors of one length, got shapes "
                f"{self.lower.shape} and {self.upper.shape}"
            )
        if not np.all(self.upper > self.lower):
            raise ValueError(f"need upper > lower, got {_fmt(self.lower)} and {_fmt(self.upper)}")
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be positive, got {resolution!r}")
        self.dof = len(self.lower)
        self.resolution = float(resolution)
        self.name = name
        self.world, self.arm = world, arm
        self._collision_batch = collision_batch
        self._exact_collision_batch = exact_collision_batch or collision_batch
        self._first_collision_fn = first_collision
        self.margin = float(margin)
        self.start = self._check_endpoint(start, "start")
        self.goal = self._check_endpoint(goal, "goal")
        self.checks = 0
        self.edge_checks = 0

    # ---------------------------------------------------------- constructors
    @classmethod
    def from_world(
        cls,
        world: World2D,
        start=None,
        goal=None,
        resolution: float = 0.05,
        margin: float | None = None,
    ) -> PlanningProblem:
        """A problem in a :class:`~labkit.world2d.World2D` (start/goal default to the world's).

        A point is valid when its signed distance to every obstacle exceeds
        ``margin`` (default ``resolution / 2``). Since the signed distance is
        1-Lipschitz, every point of a segment checked at ``resolution`` is
        then at least ``margin - resolution / 2 >= 0`` from the obstacles:
        a segment that passes :meth:`edge_valid` really is collision-free,
        also near corners. :func:`verify_path` checks the exact obstacles.
        """
        start = world.start if start is None else start
        goal = world.goal if goal is None else goal
        if start is None or goal is None:
            raise ValueError(f"world {world.name!r} has no default start/goal; pass them")
        margin = resolution / 2 if margin is None else float(margin)
        if not (math.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be >= 0, got {margin!r}")
        return cls(
            world.lower,
            world.upper,
            start,
            goal,
            partial(_closer_than, world, margin),
            resolution,
            exact_collision_batch=world.in_collision_batch,
            margin=margin,
            name=world.name,
            world=world,
        )

    @classmethod
    def from_arm(
        cls,
        arm: FrankaArm,
        start,
        goal,
        resolution: float = 0.05,
        depth_tolerance: float = 0.005,
    ) -> PlanningProblem:
        """A joint-space problem for a :class:`~labkit.arm.FrankaArm` (bounds = joint limits).

        Planners see any penetrating contact as a collision. Between two
        collision-free checks a link can still graze a corner; over 72 paths
        of the reference planners the deepest graze was 0.8 mm. So
        :func:`verify_path` reports only contacts deeper than
        ``depth_tolerance`` (5 mm), while a path through an obstacle
        penetrates by centimetres.
        """
        return cls(
            arm.lower,
            arm.upper,
            start,
            goal,
            arm.in_collision_batch,
            resolution,
            exact_collision_batch=partial(_penetrates, arm, float(depth_tolerance)),
            first_collision=arm._first_collision_unchecked,  # edge points are made here
            name="franka",
            arm=arm,
        )

    def _explain(self, q: np.ndarray) -> str:
        """Why a configuration in bounds collides (a method, not a closure: problems pickle)."""
        if self.world is not None:
            inside = self.world.colliding_obstacles(q)
            if inside:
                return "inside obstacle(s) " + ", ".join(inside)
            return (
                f"within the safety margin {self.margin:g} of an obstacle "
                f"(signed distance {self.world.signed_distance(q):.4g})"
            )
        if self.arm is not None:
            pairs = sorted({tuple(sorted((a, b))) for a, b, _ in self.arm.contacts(q)})
            return "in collision: " + ", ".join(f"{a}–{b}" for a, b in pairs)
        return "in collision"

    # ------------------------------------------------------------ validation
    def check_q(self, q, name: str = "q") -> np.ndarray:
        """``q`` as a finite float array of shape (dof,), or a ValueError saying what is wrong."""
        return as_configuration(q, self.dof, name)

    def _check_batch(self, qs, name: str = "qs") -> np.ndarray:
        return as_configurations(qs, self.dof, name)

    def _check_endpoint(self, q, name: str) -> np.ndarray:
        q = self.check_q(q, name)
        out = np.flatnonzero((q < self.lower) | (q > self.upper))
        if len(out):
            k = int(out[0])
            raise ValueError(
                f"{name} {_fmt(q)} is out of bounds: coordinate {k} = {q[k]:.4g} is not in "
                f"[{self.lower[k]:.4g}, {self.upper[k]:.4g}]"
            )
        if self._collision_batch(q[None])[0]:
            raise ValueError(f"{name} {_fmt(q)} is {self._explain(q)}")
        return q

    def in_bounds_batch(self, qs) -> np.ndarray:
        qs = self._check_batch(qs)
        return np.all((qs >= self.lower) & (qs <= self.upper), axis=1)

    def _valid_uncounted(self, qs: np.ndarray, exact: bool = False) -> np.ndarray:
        flags = np.all((qs >= self.lower) & (qs <= self.upper), axis=1)
        if flags.any():
            collides = self._exact_collision_batch if exact else self._collision_batch
            flags[flags] = ~np.asarray(collides(qs[flags]), dtype=bool)
        return flags

    def is_valid_batch(self, qs) -> np.ndarray:
        """Flags (N,) for configurations (N, dof): in bounds and collision-free."""
        qs = self._check_batch(qs)
        self.checks += len(qs)
        return self._valid_uncounted(qs)

    def is_valid(self, q) -> bool:
        """Whether ``q`` is within the bounds and collision-free (counts one check)."""
        return bool(self.is_valid_batch(self.check_q(q)[None])[0])

    def edge_points(self, q_a, q_b, resolution: float | None = None) -> np.ndarray:
        """The ``n + 1`` points ``q_a + (k/n)(q_b - q_a)`` that :meth:`edge_valid` checks."""
        q_a, q_b = self.check_q(q_a, "q_a"), self.check_q(q_b, "q_b")
        resolution = self.resolution if resolution is None else float(resolution)
        if not resolution > 0:
            raise ValueError(f"resolution must be positive, got {resolution}")
        delta = q_b - q_a
        steps = max(1, math.ceil(math.sqrt(float(delta @ delta)) / resolution))
        return q_a + _fractions(steps)[:, None] * delta

    def _first_collision(self, qs: np.ndarray) -> tuple[int, int]:
        """(index of the first colliding row of in-bounds ``qs``, or -1; rows checked)."""
        if self._first_collision_fn is not None:
            hit = int(self._first_collision_fn(qs))
            return hit, len(qs) if hit < 0 else hit + 1
        start, size = 0, self.first_chunk
        while start < len(qs):
            chunk = qs[start : start + size]
            hit = np.flatnonzero(self._collision_batch(chunk))
            if len(hit):
                return start + int(hit[0]), start + len(chunk)
            start, size = start + size, 2 * size
        return -1, len(qs)

    def first_invalid(self, qs) -> int:
        """Index of the first invalid row of ``qs`` (N, dof), or -1 if all are valid.

        Rows are checked in order and checking stops at the first invalid one
        (only checked rows count): how far along a sequence of configurations
        one can go, for less than :meth:`is_valid_batch` of all of them.
        """
        qs = self._check_batch(qs)
        inside = np.all((qs >= self.lower) & (qs <= self.upper), axis=1)
        end = len(qs) if inside.all() else int(np.argmin(inside))
        hit, checked = self._first_collision(qs[:end])
        self.checks += checked
        if hit >= 0:
            return hit
        if end < len(qs):
            self.checks += 1  # the row out of bounds
            return end
        return -1

    def edge_valid(self, q_a, q_b) -> bool:
        """Whether the segment ``q_a → q_b`` is valid at ``self.resolution``.

        The ends are tested against the bounds (the box is convex, so then the
        whole segment is inside); then the points are checked for collisions,
        ends first and then coarse to fine, stopping at the first collision
        (only checked points count).
        """
        q_a, q_b = self.check_q(q_a, "q_a"), self.check_q(q_b, "q_b")
        self.edge_checks += 1
        lower, upper = self.lower, self.upper
        if not ((q_a >= lower).all() and (q_a <= upper).all()):
            self.checks += 1
            return False
        if not ((q_b >= lower).all() and (q_b <= upper).all()):
            self.checks += 2  # q_a first, as in the order below
            return False
        delta = q_b - q_a
        steps = max(1, math.ceil(math.sqrt(float(delta @ delta)) / self.resolution))
        points = q_a + _bisection_fractions(steps)[:, None] * delta
        hit, checked = self._first_collision(points)
        self.checks += checked
        return hit < 0

    def first_invalid_on_edge(
        self, q_a, q_b, resolution: float, exact: bool = False
    ) -> tuple[float, np.ndarray] | None:
        """``(t, q(t))`` of the first invalid point along the segment, or None (not counted).

        With ``exact`` the test is the true collision test (no safety margin).
        """
        points = self.edge_points(q_a, q_b, resolution)
        bad = np.flatnonzero(~self._valid_uncounted(points, exact))
        if not len(bad):
            return None
        k = int(bad[0])
        return k / (len(points) - 1), points[k]

    def explain(self, q, exact: bool = False) -> str:
        """Why ``q`` is invalid (out of bounds, or which obstacles / geoms it touches)."""
        q = self.check_q(q)
        out = np.flatnonzero((q < self.lower) | (q > self.upper))
        if len(out):
            k = int(out[0])
            return f"out of bounds (coordinate {k} = {q[k]:.4g})"
        if (self._exact_collision_batch if exact else self._collision_batch)(q[None])[0]:
            return self._explain(q)
        return "valid"

    def reset_counters(self) -> None:
        self.checks = 0
        self.edge_checks = 0

    # --------------------------------------------------------------- metric
    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration drawn uniformly from the bounds (not checked, not counted)."""
        # bitwise the same numbers as rng.uniform(lower, upper), for a third of the cost
        return self.lower + (self.upper - self.lower) * rng.random(self.dof)

    def distance(self, a, b) -> np.ndarray | float:
        """Euclidean distance ``‖b - a‖``; broadcasts, e.g. ``(N, dof)`` against ``(dof,)``."""
        delta = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
        if delta.ndim == 1:
            return math.sqrt(float(delta @ delta))
        return np.sqrt(np.einsum("...i,...i->...", delta, delta))

    def interpolate(self, a, b, t) -> np.ndarray:
        """``a + t (b - a)``: shape (dof,) for a scalar ``t``, (M, dof) for ``t`` of shape (M,)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        t = np.asarray(t, dtype=float)
        return a + (t[..., None] if t.ndim else t) * (b - a)

    def __repr__(self) -> str:
        return (
            f"PlanningProblem({self.name!r}, dof={self.dof}, start={_fmt(self.start)}, "
            f"goal={_fmt(self.goal)}, resolution={self.resolution})"
        )


def franka_problem(
    scene: str, obstacles=(), resolution: float = 0.05, arm: FrankaArm | None = None
) -> PlanningProblem:
    """The notebook problem of ``scene`` (a key of :data:`FRANKA_QUERIES`) as a PlanningProblem.

    ``obstacles`` are added to the scene (see :func:`labkit.load_arm`); pass
    ``arm`` to reuse an arm already loaded in that scene.
    """
    if scene not in FRANKA_QUERIES:
        raise ValueError(
            f"no Franka query for scene {scene!r}; scenes with queries: {', '.join(FRANKA_QUERIES)}"
        )
    if arm is None:
        from labkit.arm import load_arm

        arm = load_arm(scene, obstacles)
    start, goal = FRANKA_QUERIES[scene]
    return PlanningProblem.from_arm(arm, start, goal, resolution)


@dataclass
class Path:
    """A planner's answer: ``waypoints`` (N, dof) from start to goal, and ``stats``.

    ``stats`` is free-form, e.g. ``{"iterations": 812, "nodes": 240,
    "checks": 5120, "time": 0.31}``.
    """

    waypoints: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        try:
            self.waypoints = np.array(self.waypoints, dtype=float)
        except (TypeError, ValueError) as error:
            raise TypeError(
                f"Path.waypoints must be an (N, dof) array of numbers, got {self.waypoints!r}"
            ) from error

    def length(self) -> float:
        """``Σ_k ‖w_{k+1} - w_k‖``."""
        waypoints = np.asarray(self.waypoints, dtype=float)
        if len(waypoints) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())

    def resampled(self, step: float) -> np.ndarray:
        """Configurations (M, dof) along the path, equally spaced by arc length, ``<= step`` apart.

        The waypoints' polyline is sampled at ``M = ceil(length / step) + 1``
        arc lengths, e.g. for a video at constant joint speed.
        """
        if not step > 0:
            raise ValueError(f"step must be positive, got {step!r}")
        waypoints = np.asarray(self.waypoints, dtype=float)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
        if arc[-1] == 0:
            return waypoints[:1].copy()
        samples = np.linspace(0.0, arc[-1], math.ceil(arc[-1] / step) + 1)
        return np.stack([np.interp(samples, arc, column) for column in waypoints.T], axis=1)


def _path_from_plain(waypoints, stats) -> Path:
    """A :class:`Path` rebuilt from what crossed the wire (checked: arrays and a dict)."""
    if not isinstance(waypoints, np.ndarray) or not isinstance(stats, dict):
        raise TypeError("a Path is a waypoint array and a stats dict")
    return Path(waypoints=waypoints, stats=stats)


register_return_type(
    Path,
    "path",
    lambda path: (
        np.asarray(path.waypoints, dtype=float),
        path.stats if isinstance(path.stats, dict) else {},
    ),
    _path_from_plain,
)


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
            f"the path starts at {_fmt(waypoints[0])}, not at the start {_fmt(problem.start)} "
            f"(off by {start_error:.3g} > tolerance {tol:g})"
        )
    goal_error = float(np.linalg.norm(waypoints[-1] - problem.goal))
    if not goal_error <= tol:
        problems.append(
            f"the path ends at {_fmt(waypoints[-1])}, not at the goal {_fmt(problem.goal)} "
            f"(off by {goal_error:.3g} > tolerance {tol:g})"
        )
    outside = (waypoints < problem.lower) | (waypoints > problem.upper)
    out_rows = np.flatnonzero(outside.any(axis=1))
    reports = []
    for k in out_rows[:max_reports]:
        j = int(np.flatnonzero(outside[k])[0])
        reports.append(
            f"waypoint {k} = {_fmt(waypoints[k])} leaves the bounds: coordinate {j} = "
            f"{waypoints[k, j]:.4g} is not in [{problem.lower[j]:.4g}, {problem.upper[j]:.4g}]"
        )
    problems += _limit(reports, len(out_rows) - max_reports, "waypoints out of bounds")
    if len(out_rows):
        return problems  # segments outside the box cannot be collision-checked meaningfully

    reports, count = [], 0
    colliding = np.flatnonzero(~problem._valid_uncounted(waypoints, exact=True))
    for k in colliding[:max_reports]:
        reports.append(
            f"waypoint {k} = {_fmt(waypoints[k])} is {problem.explain(waypoints[k], exact=True)}"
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
                f"q = {_fmt(q)}: {problem.explain(q, exact=True)} "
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
