"""The control architecture of notebook 02: environment model, global planner, reactive layer.

The Franka brings its hand from A = (0.45, -0.3, 0.4) to B = (0.45, 0.3, 0.4) over the
table. Between them stand a wall and two balls, which the **environment model** knows; a
ball that sweeps across the planned path is not in it. The **global planner** (RRT-Connect
and shortcutting, notebook 01) plans in joint space in the model, its obstacles grown by a
safety margin; the **reactive layer** follows the path with a moving attractor and keeps
the arm away from everything, the sweeping ball included.

* :class:`Crossing` — one placement: the static obstacles and the sweeping ball's timing;
  its planning problem (:meth:`Crossing.problem`), the ball's sweep across a path
  (:meth:`Crossing.sweep`) and the closed-loop :class:`~labkit.reactive.scenarios.Scenario`
  (:meth:`Crossing.scenario`).
* :func:`random_crossing` — seeded random placements (for the benchmark and the tests).
* :func:`plan` — a planner and a smoother run on a problem (the student's or the reference).
* :func:`planned_waypoints` — the same for the notebook, falling back to a stored path when
  the planner is not implemented yet or returns an invalid path.
* :data:`NOTEBOOK`, :data:`NOTEBOOK_PATH` — the notebook's placement and a stored path for it
  (planned by the reference RRT-Connect + shortcut; valid by
  :func:`~labkit.planning.verify_path`, and 8 cm from the wall and the balls all along).

Measured (``benchmarks/reactive.py``, 40 random placements, seed 0, 4 s per run): the field
alone reached B without contact in 19 (14 trapped in front of the wall, 5 touched something),
the path alone in 23 (the sweeping ball hit it in 17), path + field in 37 with no contact in any
run (closest 27 mm), at B in all 40 (median 1.2 s; in 3 the ball had nudged it off B at 4 s).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from labkit.planning import Path, PlanningProblem, verify_path
from labkit.reactive.loop import SinusoidPath
from labkit.reactive.scenarios import Scenario
from labkit.robots.arm import FrankaArm, load_arm
from labkit.robots.ik import inverse_kinematics
from labkit.robots.scenes import Box, Capsule, Sphere

__all__ = [
    "BALL_RADIUS",
    "GOAL",
    "MARGIN",
    "NOTEBOOK",
    "NOTEBOOK_PATH",
    "START",
    "Crossing",
    "grown",
    "plan",
    "planned_waypoints",
    "random_crossing",
]

#: where the hand starts and where it should go (m, world frame; the table top is at z = 0.25)
START = (0.45, -0.3, 0.4)
GOAL = (0.45, 0.3, 0.4)
#: the radius of the sweeping ball (m)
BALL_RADIUS = 0.05
#: how much the environment model grows the static obstacles for planning (m): a path
#: planned with less passes so close that the reactive layer's repulsion (within 0.15 m)
#: holds the arm back; with 5 cm one placement in 16 stalled in a prototype, with 8 cm none
MARGIN = 0.08

Obstacle = Box | Sphere | Capsule


def grown(obstacle: Obstacle, margin: float) -> Obstacle:
    """``obstacle`` grown by ``margin``: a ball's or capsule's radius, each half size of a box.

    A grown box contains every point within ``margin`` of the box (and a little more at its
    corners), so a path that is free in the grown model keeps at least ``margin`` from it.
    """
    if not (math.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a distance >= 0, got {margin!r}")
    if isinstance(obstacle, Sphere):
        return Sphere(obstacle.pos, obstacle.radius + margin, name=obstacle.name)
    if isinstance(obstacle, Capsule):
        return Capsule(obstacle.start, obstacle.end, obstacle.radius + margin, name=obstacle.name)
    if isinstance(obstacle, Box):
        size = tuple(float(s) + margin for s in obstacle.size)
        return Box(obstacle.pos, size, obstacle.quat, name=obstacle.name)
    raise TypeError(
        f"an obstacle must be a labkit.Box, Sphere or Capsule, got {type(obstacle).__name__}"
    )


def _point_on(waypoints: np.ndarray, fraction: float) -> np.ndarray:
    """The point of the polyline ``waypoints`` at ``fraction`` of its arc length."""
    along = np.insert(np.cumsum(np.linalg.norm(waypoints[1:] - waypoints[:-1], axis=1)), 0, 0.0)
    return np.array([np.interp(fraction * along[-1], along, column) for column in waypoints.T])


@dataclass(frozen=True)
class Crossing:
    """One placement of the architecture: static obstacles, and when the ball sweeps.

    ``obstacles`` (named, not moving) stand in the table scene and are known to the planner.
    The sweeping ball (radius :data:`BALL_RADIUS`, the mocap body ``moving_obstacle``) moves
    along x, the direction towards and away from the robot, across the middle of the
    planned path: :meth:`sweep`. ``phase`` and ``period`` (s) set its timing.
    """

    obstacles: tuple[Obstacle, ...]
    phase: float = 0.0
    period: float = 3.5
    name: str = "crossing"

    def __post_init__(self):
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        for obstacle in self.obstacles:
            if obstacle.moving or not obstacle.name:
                raise ValueError(
                    f"a crossing's obstacles must be static and named, got {obstacle!r}"
                )
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period must be positive seconds, got {self.period!r}")

    @property
    def names(self) -> list[str]:
        """The static obstacles' names."""
        return [o.name for o in self.obstacles]

    def arm(self) -> FrankaArm:
        """The Franka in the table scene with the static obstacles (no sweeping ball)."""
        return load_arm("table", list(self.obstacles))

    def configurations(self, arm: FrankaArm | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The start and goal joint angles: inverse kinematics of A and B from ``home``."""
        arm = load_arm("table") if arm is None else arm
        return inverse_kinematics(arm, np.array(START)), inverse_kinematics(arm, np.array(GOAL))

    def problem(self, margin: float = MARGIN, resolution: float = 0.05) -> PlanningProblem:
        """The planning problem in the environment model: the static obstacles grown by
        ``margin``, from the start to the goal configuration (the sweeping ball is unknown)."""
        model = load_arm("table", [grown(o, margin) for o in self.obstacles])
        start, goal = self.configurations(model)
        return PlanningProblem.from_arm(model, start, goal, resolution)

    def sweep(self, waypoints, arm: FrankaArm | None = None) -> SinusoidPath:
        """The sweeping ball's path: along x through the hand's position at the middle (by
        joint-space arc length) of ``waypoints``, from 0.1 m behind it to 0.4 m in front,
        ``c + a sin(2π t / period + phase)`` with ``a = (0.25, 0, 0)`` m (up to
        ``0.25 · 2π / period`` m/s)."""
        waypoints = np.asarray(getattr(waypoints, "waypoints", waypoints), dtype=float)
        if waypoints.ndim != 2 or waypoints.shape[1] != 7 or len(waypoints) < 2:
            raise ValueError(
                f"waypoints must be a joint-space path (N >= 2, 7), got shape {waypoints.shape}"
            )
        arm = load_arm("table") if arm is None else arm
        middle = arm.fk(_point_on(waypoints, 0.5))[0]
        return SinusoidPath(
            middle + np.array([0.15, 0.0, 0.0]), (0.25, 0.0, 0.0), self.period, self.phase
        )

    def scenario(self, waypoints, seconds: float = 3.0) -> Scenario:
        """The closed loop from ``waypoints[0]`` to B (tolerance 3 cm) with the ball sweeping
        across ``waypoints``, under the Franka's acceleration limits."""
        waypoints = np.asarray(getattr(waypoints, "waypoints", waypoints), dtype=float)
        path = self.sweep(waypoints)
        ball = Sphere(
            path.position(0.0),
            BALL_RADIUS,
            name="moving_obstacle",
            moving=True,
            rgba=(0.9, 0.2, 0.2, 1.0),
        )
        return Scenario(
            goal=GOAL,
            q0=waypoints[0],
            scene="table",
            obstacles=(*self.obstacles, ball),
            seconds=seconds,
            tolerance=0.03,
            path=path,
            acceleration_limits=True,
            name=self.name,
        )


def random_crossing(
    rng: np.random.Generator, balls: int = 2, margin: float = MARGIN, name: str = "random"
) -> Crossing:
    """A random placement: a wall standing on the table across the straight line from A to
    B, and ``balls`` balls in the space between them (as in the whole-body benchmark).

    Wall: half height 0.10–0.17 m (its top 0.45–0.59 m, the hand moves at 0.4 m), half length
    0.08–0.2 m along x, centred at x 0.4–0.6 m, y ±0.05 m, 4 cm thick. Balls: centres in
    [0.25, 0.7] × [-0.25, 0.25] × [0.35, 0.8] m, radii 3–7 cm. An obstacle is kept only if
    the planning problem of :meth:`Crossing.problem` (``margin``) still accepts the start and
    goal configurations with it, so that problem is well posed.
    """
    endpoints = Crossing(()).configurations()

    def clear(obstacle: Obstacle) -> bool:
        """Whether the planning problem with ``obstacle`` added is still well posed (its own
        check of the start and the goal, in the model grown by ``margin``)."""
        grown_model = load_arm("table", [grown(o, margin) for o in (*obstacles, obstacle)])
        try:
            PlanningProblem.from_arm(grown_model, *endpoints)
        except ValueError:  # the start or the goal collides
            return False
        return True

    obstacles: list[Obstacle] = []
    while len(obstacles) < balls:
        centre = rng.uniform([0.25, -0.25, 0.35], [0.7, 0.25, 0.8])
        ball = Sphere(centre, float(rng.uniform(0.03, 0.07)), name=f"ball_{len(obstacles)}")
        if clear(ball):
            obstacles.append(ball)
    while True:
        half = float(rng.uniform(0.10, 0.17))
        centre = (float(rng.uniform(0.4, 0.6)), float(rng.uniform(-0.05, 0.05)), 0.25 + half)
        wall = Box(centre, (float(rng.uniform(0.08, 0.2)), 0.02, half), name="wall")
        if clear(wall):
            obstacles.append(wall)
            break
    return Crossing(tuple(obstacles), phase=float(rng.uniform(0.0, 2 * math.pi)), name=name)


Planner = Callable[[PlanningProblem, np.random.Generator], Path | None]
Smoother = Callable[[PlanningProblem, Path, np.random.Generator], Path]


def plan(
    problem: PlanningProblem, planner: Planner, smoother: Smoother | None = None, seed: int = 0
) -> Path | None:
    """``planner(problem, rng)``, then ``smoother(problem, path, rng)`` if given, with one
    ``np.random.default_rng(seed)``; ``None`` if the planner found no path."""
    rng = np.random.default_rng(seed)
    path = planner(problem, rng)
    if path is None or smoother is None:
        return path
    return smoother(problem, path, rng)


def planned_waypoints(
    problem: PlanningProblem,
    planner: Planner,
    smoother: Smoother | None = None,
    seed: int = 0,
    stored: Sequence[Sequence[float]] | np.ndarray | None = None,
) -> np.ndarray:
    """The waypoints (N, 7) of :func:`plan`, or ``stored`` (with a printed reason) when the
    planner is not implemented yet, finds nothing or returns a path that
    :func:`~labkit.planning.verify_path` rejects."""
    reason = None
    try:
        path = plan(problem, planner, smoother, seed)
    except NotImplementedError as error:
        path = None
        reason = "it is not implemented yet: " + str(error).split(" (hint:")[0]
    if reason is None:
        problems = verify_path(problem, path)
        if problems:
            reason = "its path is not valid: " + "; ".join(problems[:2])
    if reason is None:
        return np.asarray(path.waypoints, dtype=float).copy()
    if stored is None:
        raise ValueError(f"the planner gave no usable path ({reason}) and no stored path")
    print(f"Using the stored path, since the planner gave none that works: {reason}.")
    return np.array(stored, dtype=float)


#: the notebook's placement (drawn by :func:`random_crossing`, rounded to mm): the
#: pure field stalls in front of the wall, the path alone is hit by the sweeping ball
NOTEBOOK = Crossing(
    obstacles=(
        Sphere((0.376, -0.019, 0.405), 0.051, name="ball_0"),
        Sphere((0.562, -0.026, 0.638), 0.041, name="ball_1"),
        Box((0.524, 0.005, 0.383), (0.096, 0.02, 0.133), name="wall"),
    ),
    phase=4.414,
    name="notebook",
)
#: a path for :data:`NOTEBOOK`: planned by the reference RRT-Connect + shortcut in the model grown
#: by :data:`MARGIN`, rounded to 1e-4 rad; ``verify_path`` finds nothing wrong in the real scene
NOTEBOOK_PATH = np.array(
    [
        [-0.2374, -0.1872, -0.2945, -2.1434, -0.2347, 2.1607, 0.7854],
        [-0.2234, -0.1940, -0.3005, -2.1124, -0.2587, 2.1637, 0.7285],
        [-0.2308, -0.2000, -0.2939, -2.1060, -0.2496, 2.1574, 0.7197],
        [-0.6640, -0.5079, 0.2350, -1.8007, 0.1286, 1.8901, 0.3731],
        [-0.8387, -0.6309, 0.4525, -1.6795, 0.2767, 1.7853, 0.2380],
        [-0.8156, -0.6245, 0.4828, -1.6795, 0.3028, 1.7935, 0.3005],
        [-0.7145, -0.5732, 0.5103, -1.6823, 0.2890, 1.8250, 0.2351],
        [-0.5833, -0.5073, 0.5445, -1.6879, 0.2708, 1.8662, 0.1555],
        [-0.4357, -0.4474, 0.5318, -1.7487, 0.2504, 1.9219, 0.2193],
        [0.1637, -0.2099, 0.4109, -2.0411, 0.1938, 2.1434, 0.5862],
        [0.2266, -0.1858, 0.3884, -2.0781, 0.1915, 2.1659, 0.6400],
        [0.2416, -0.1859, 0.3032, -2.1375, 0.2226, 2.1648, 0.7718],
        [0.2374, -0.1872, 0.2945, -2.1434, 0.2347, 2.1607, 0.7854],
    ]
)
