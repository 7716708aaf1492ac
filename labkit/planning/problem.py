"""Planning problems shared by the 2-D worlds and the Franka arm, paths, and the path checker.

A :class:`PlanningProblem` is a configuration space ``C = [lower, upper] ⊂ R^dof``
with a collision test, a start and a goal. A configuration ``q`` is *valid*
when ``lower <= q <= upper`` and it is collision-free. A straight segment
``q(t) = q_a + t (q_b - q_a)``, ``t ∈ [0, 1]``, is checked at the
configurations ``q(k / n)``, ``k = 0..n`` with ``n = ceil(‖q_b - q_a‖ / resolution)``
(so consecutive checks are at most ``resolution`` apart, Euclidean); the 2-D
worlds' safety margin and the arm's certified test make every accepted segment
collision-free in between too (:meth:`PlanningProblem.from_world`,
:meth:`PlanningProblem.from_arm`).

Student planners return a :class:`~labkit.planning.path.Path`; the grader
calls :func:`~labkit.planning.verify.verify_path`, which re-checks the path at a
finer resolution than the planner used.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from labkit.planning.arm_checks import collision_tests
from labkit.planning.sampling import bisection_fractions, fractions
from labkit.planning.timer import CollisionTimer
from labkit.validation import as_configuration, as_configurations, format_q

if TYPE_CHECKING:
    from labkit.robots.arm import FrankaArm
    from labkit.world2d import World2D

__all__ = ["PlanningProblem", "format_q"]


def _closer_than(world: World2D, margin: float, qs: np.ndarray) -> np.ndarray:
    """Flags (N,): within ``margin`` of an obstacle (signed distance ``<= margin``)."""
    return world.signed_distance_batch(qs) <= margin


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

    ``edge_check`` (optional) decides a whole segment ``(q_a, q_b)`` (validated
    float vectors within the bounds) and returns ``(free, configurations
    checked)``; when given, :meth:`edge_valid` asks it instead of checking
    sample points — for a test that certifies every
    configuration along the segment, not only the sampled ones (the arm's, see
    :meth:`from_arm`). ``collision_reason`` (optional) says why a configuration
    collides where the arm's MuJoCo contacts do not.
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
        edge_check: Callable[[np.ndarray, np.ndarray], tuple[bool, int]] | None = None,
        collision_reason: Callable[[np.ndarray], str] | None = None,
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
            raise ValueError(
                f"need upper > lower, got {format_q(self.lower)} and {format_q(self.upper)}"
            )
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be positive, got {resolution!r}")
        self.dof = len(self.lower)
        self.resolution = float(resolution)
        self.name = name
        self.world, self.arm = world, arm
        self._collision_batch = collision_batch
        self._exact_collision_batch = exact_collision_batch or collision_batch
        self._first_collision_fn = first_collision
        self._edge_check = edge_check
        self._collision_reason = collision_reason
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
        checker: str = "spheres",
        depth_tolerance: float = 0.0,
    ) -> PlanningProblem:
        """A joint-space problem for a :class:`~labkit.robots.arm.FrankaArm` (bounds = joint limits).

        ``checker`` is what the planner's checks ask:

        - ``"spheres"`` (default): the arm as the spheres of
          :class:`~labkit.geometry.arm_model.ArmSphereModel`, which cover its
          collision geoms with at most 2 mm to spare. A configuration is valid when
          no sphere touches an obstacle or another link, and :meth:`edge_valid`
          *certifies* the whole segment: between two checked configurations no
          point of a sphere's centre moves farther than ``b = Σ_j R_j |Δq_j|`` (``R_j``
          bounds the distance from joint ``j``'s axis to the centre, over every
          configuration), so clearances ``c(k) + c(k+1) > b`` at the two ends prove
          the piece between them free; pieces that fail are split. It is the arm's
          version of the 2-D margin of :meth:`from_world` (a distance that is
          Lipschitz in the configuration, checked with the room it needs).
        - ``"mujoco"``: MuJoCo's collision test (any contact of the collision geoms)
          at points ``resolution`` apart. A link can graze a corner between two
          checks: on 45 planned paths in unseen scenes, 6 went 1.2–3.4 mm into an
          obstacle.

        :func:`verify_path` checks with MuJoCo (the truth) and reports contacts
        deeper than ``depth_tolerance`` (default 0: any penetration).
        """
        tests = collision_tests(arm, resolution, checker, depth_tolerance)
        return cls(
            arm.lower,
            arm.upper,
            start,
            goal,
            resolution=resolution,
            name="franka",
            arm=arm,
            **tests,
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
            if pairs:
                return "in collision: " + ", ".join(f"{a}–{b}" for a, b in pairs)
        if self._collision_reason is not None:
            return self._collision_reason(q)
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
                f"{name} {format_q(q)} is out of bounds: coordinate {k} = {q[k]:.4g} is not in "
                f"[{self.lower[k]:.4g}, {self.upper[k]:.4g}]"
            )
        if self._collision_batch(q[None])[0]:
            raise ValueError(f"{name} {format_q(q)} is {self._explain(q)}")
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
        return q_a + fractions(steps)[:, None] * delta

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
        (only checked points count), or ``edge_check`` decides the segment.
        """
        q_a, q_b = self.check_q(q_a, "q_a"), self.check_q(q_b, "q_b")
        self.edge_checks += 1
        lower, upper = self.lower, self.upper
        if not ((q_a >= lower) & (q_a <= upper)).all():
            self.checks += 1
            return False
        if not ((q_b >= lower) & (q_b <= upper)).all():
            self.checks += 2  # q_a first, as in the order below
            return False
        if self._edge_check is not None:
            free, checked = self._edge_check(q_a, q_b)
            self.checks += int(checked)
            return bool(free)
        delta = q_b - q_a
        steps = max(1, math.ceil(math.sqrt(float(delta @ delta)) / self.resolution))
        points = q_a + bisection_fractions(steps)[:, None] * delta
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

    @contextmanager
    def timed_collisions(self) -> Iterator[CollisionTimer]:
        """Time every call of the collision tests while the ``with`` block runs.

        The tests are wrapped for the block's duration and restored afterwards,
        also when the block raises; the yielded :class:`CollisionTimer` holds the
        calls and seconds (see :func:`labkit.planning.stats.collision_profile`).
        """
        timer = CollisionTimer()
        saved = self._collision_batch, self._first_collision_fn, self._edge_check
        self._collision_batch = timer.wrap(saved[0])
        self._first_collision_fn = timer.wrap(saved[1]) if saved[1] is not None else None
        self._edge_check = timer.wrap(saved[2]) if saved[2] is not None else None
        try:
            yield timer
        finally:
            self._collision_batch, self._first_collision_fn, self._edge_check = saved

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
            f"PlanningProblem({self.name!r}, dof={self.dof}, start={format_q(self.start)}, "
            f"goal={format_q(self.goal)}, resolution={self.resolution})"
        )
