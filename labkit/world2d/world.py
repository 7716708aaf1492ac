"""The 2-D world: a box ``[lower, upper]`` with obstacles, its point tests and signed distance.

A :class:`World2D` holds obstacles (:mod:`~labkit.world2d.shapes`: closed
rectangles, discs and polygons). Its signed distance is ``d(p) = min_O d_O(p)``
over the obstacles: outside all obstacles exactly the distance to the nearest
one; inside, exact as long as obstacles do not overlap. Its gradient ``∇d`` is
the nearest obstacle's (a unit vector away from the nearest boundary point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from labkit.returns import register_return_type
from labkit.validation import as_array
from labkit.world2d.grid import OccupancyGrid
from labkit.world2d.shapes import (
    Circle,
    Polygon,
    Rect,
    Shape,
    _polygon_distance_and_parity,
)

__all__ = ["World2D"]


@dataclass(eq=False)
class World2D:
    """A rectangular 2-D world ``[lower, upper]`` with obstacles (closed sets).

    ``start`` and ``goal`` are a suggested query (or None).
    """

    lower: np.ndarray
    upper: np.ndarray
    obstacles: list[Shape] = field(default_factory=list)
    name: str = "world"
    start: np.ndarray | None = None
    goal: np.ndarray | None = None

    def __post_init__(self):
        self.lower, self.upper = (
            as_array(self.lower, "lower (x, y)", (2,)),
            as_array(self.upper, "upper (x, y)", (2,)),
        )
        if not np.all(self.upper > self.lower):
            raise ValueError(f"need upper > lower, got {self.lower} and {self.upper}")
        self.obstacles = list(self.obstacles)
        for obstacle in self.obstacles:
            if not isinstance(obstacle, Rect | Circle | Polygon):
                raise TypeError(f"obstacles must be Rect, Circle or Polygon, got {obstacle!r}")
        self.start = None if self.start is None else as_array(self.start, "start (x, y)", (2,))
        self.goal = None if self.goal is None else as_array(self.goal, "goal (x, y)", (2,))

    def obstacle_name(self, index: int) -> str:
        obstacle = self.obstacles[index]
        return obstacle.name or f"{type(obstacle).__name__.lower()}_{index}"

    # ---------------------------------------------------------- point tests
    def in_bounds_batch(self, ps) -> np.ndarray:
        ps = as_array(ps, "points", (None, 2))
        return np.all((ps >= self.lower) & (ps <= self.upper), axis=1)

    def _packed(self) -> tuple[np.ndarray, ...]:
        """Discs ``(centres, radii)``, rectangles ``(lowers, uppers)`` and polygon edges, as arrays.

        Polygon edges are ``(starts, ends, firsts)``: the edges of all polygons
        stacked, and the index of each polygon's first edge (for ``reduceat``).

        Planners call the point tests with a few points at a time, so one
        broadcast per obstacle type beats a loop over obstacles. Rebuilt when
        the obstacle list changes.
        """
        key = tuple(map(id, self.obstacles))
        cached = self.__dict__.get("_packed_cache")
        if cached is not None and cached[0] == key:
            return cached[1]
        circles = [o for o in self.obstacles if isinstance(o, Circle)]
        rects = [o for o in self.obstacles if isinstance(o, Rect)]
        polygons = [o.vertices for o in self.obstacles if isinstance(o, Polygon)]
        sizes = [len(v) for v in polygons]
        packed = (
            np.array([c.center for c in circles]).reshape(-1, 2),
            np.array([c.radius for c in circles]),
            np.array([r.lower for r in rects]).reshape(-1, 2),
            np.array([r.upper for r in rects]).reshape(-1, 2),
            np.concatenate(polygons or [np.zeros((0, 2))]),
            np.concatenate([np.roll(v, -1, axis=0) for v in polygons] or [np.zeros((0, 2))]),
            np.cumsum([0] + sizes[:-1]).astype(int),
        )
        self.__dict__["_packed_cache"] = (key, packed)
        return packed

    def in_collision_batch(self, ps) -> np.ndarray:
        """Flags (N,): whether each point lies in (or on) some obstacle."""
        ps = as_array(ps, "points", (None, 2))
        centres, radii, lowers, uppers, starts, ends, firsts = self._packed()
        flags = np.zeros(len(ps), dtype=bool)
        if len(radii):
            gaps = np.sum((ps[:, None, :] - centres[None]) ** 2, axis=2)
            flags |= np.any(gaps <= radii**2, axis=1)
        if len(lowers):
            inside = (ps[:, None, :] >= lowers[None]) & (ps[:, None, :] <= uppers[None])
            flags |= np.any(np.all(inside, axis=2), axis=1)
        if len(starts):
            boundary, inside = _polygon_distance_and_parity(ps, starts, ends, firsts)
            flags |= np.any(inside | (boundary <= 1e-12), axis=1)
        return flags

    def in_collision(self, p) -> bool:
        return bool(self.in_collision_batch(as_array(p, "p (x, y)", (2,))[None])[0])

    def is_free_batch(self, ps) -> np.ndarray:
        """Flags (N,): in bounds and not in any obstacle."""
        return self.in_bounds_batch(ps) & ~self.in_collision_batch(ps)

    def is_free(self, p) -> bool:
        return bool(self.is_free_batch(as_array(p, "p (x, y)", (2,))[None])[0])

    def colliding_obstacles(self, p) -> list[str]:
        """Names of the obstacles that contain ``p``."""
        p = as_array(p, "p (x, y)", (2,))[None]
        return [self.obstacle_name(i) for i, o in enumerate(self.obstacles) if o.contains(p)[0]]

    # ------------------------------------------------------ signed distance
    def distance_and_gradient(
        self, ps, include_bounds: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance ``d`` (N,) to the nearest obstacle and ``∇d`` (N, 2).

        ``d = min_O d_O(p)`` (``+inf`` with gradient 0 if there are no
        obstacles). With ``include_bounds`` the walls count too, through
        ``d_walls(p) = min(p - lower, upper - p)`` (exact inside the bounds).
        """
        ps = as_array(ps, "points", (None, 2))
        best = np.full(len(ps), np.inf)
        gradient = np.zeros_like(ps)
        candidates = [o.distance_and_gradient(ps) for o in self.obstacles]
        if include_bounds:
            gaps = np.concatenate([ps - self.lower, self.upper - ps], axis=1)  # (N, 4)
            k = np.argmin(gaps, axis=1)
            normals = np.array([[1.0, 0], [0, 1.0], [-1.0, 0], [0, -1.0]])
            candidates.append((gaps[np.arange(len(ps)), k], normals[k]))
        for distance, grad in candidates:
            closer = distance < best
            best[closer] = distance[closer]
            gradient[closer] = grad[closer]
        return best, gradient

    def signed_distance_batch(self, ps, include_bounds: bool = False) -> np.ndarray:
        """Signed distances (N,), as in :meth:`distance_and_gradient` (without the gradient)."""
        ps = as_array(ps, "points", (None, 2))
        centres, radii, lowers, uppers, starts, ends, firsts = self._packed()
        best = np.full(len(ps), np.inf)
        if len(radii):
            gaps = np.linalg.norm(ps[:, None, :] - centres[None], axis=2) - radii
            best = np.minimum(best, gaps.min(axis=1))
        if len(lowers):
            excess = np.abs(ps[:, None, :] - (lowers + uppers) / 2) - (uppers - lowers) / 2
            outside = np.linalg.norm(np.maximum(excess, 0.0), axis=2)
            best = np.minimum(best, (outside + np.minimum(excess.max(axis=2), 0.0)).min(axis=1))
        if len(starts):
            boundary, inside = _polygon_distance_and_parity(ps, starts, ends, firsts)
            best = np.minimum(best, np.where(inside, -boundary, boundary).min(axis=1))
        if include_bounds:
            best = np.minimum(best, np.concatenate([ps - self.lower, self.upper - ps], 1).min(1))
        return best

    def signed_distance(self, p, include_bounds: bool = False) -> float:
        return float(
            self.distance_and_gradient(as_array(p, "p (x, y)", (2,))[None], include_bounds)[0][0]
        )

    def gradient(self, p, include_bounds: bool = False) -> np.ndarray:
        """``∇d(p)`` (2,): unit vector away from the nearest obstacle boundary."""
        return self.distance_and_gradient(as_array(p, "p (x, y)", (2,))[None], include_bounds)[1][0]

    # ------------------------------------------------------ occupancy grid
    def occupancy_grid(self, resolution: float, conservative: bool = False) -> OccupancyGrid:
        """Grid of ``ceil((upper - lower) / resolution)`` cells per axis.

        A cell is occupied when its centre is in collision or outside the
        bounds; with ``conservative`` also when an obstacle comes within half
        a cell diagonal of the centre (``d(centre) <= resolution·√2/2``), so
        that no occupied point lies in a free cell (some cells near obstacles
        are marked occupied without touching them).
        """
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be positive, got {resolution!r}")
        shape = np.ceil((self.upper - self.lower) / resolution - 1e-9).astype(int)
        i, j = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
        centres = (self.lower + (np.stack([i, j], axis=-1) + 0.5) * resolution).reshape(-1, 2)
        occupied = ~self.in_bounds_batch(centres) | self.in_collision_batch(centres)
        if conservative and self.obstacles:
            occupied |= self.signed_distance_batch(centres) <= resolution * math.sqrt(0.5)
        return OccupancyGrid(occupied.reshape(tuple(shape)), self.lower.copy(), float(resolution))


# ------------------------------------------------------------ on the wire
def _shape_to_plain(shape: Shape) -> tuple:
    if isinstance(shape, Circle):
        return ("circle", shape.center, shape.radius, shape.name)
    if isinstance(shape, Rect):
        return ("rect", shape.lower, shape.upper, shape.name)
    return ("polygon", shape.vertices, None, shape.name)


def _shape_from_plain(part) -> Shape:
    if not isinstance(part, list | tuple) or len(part) != 4:
        raise TypeError("an obstacle of a World2D is (kind, array, value, name)")
    kind, first, second, name = part
    if name is not None and not isinstance(name, str):
        raise TypeError("an obstacle's name must be a string or None")
    if kind == "circle":
        return Circle(first, float(second), name)
    if kind == "rect":
        return Rect(first, second, name)
    if kind == "polygon":
        return Polygon(first, name)
    raise ValueError(f"unknown obstacle kind {kind!r}; valid kinds: circle, rect, polygon")


def _world_from_plain(lower, upper, obstacles, name, start, goal) -> World2D:
    """A :class:`World2D` rebuilt from what crossed the wire (its constructor checks it)."""
    if not isinstance(obstacles, list | tuple) or not isinstance(name, str):
        raise TypeError("a World2D is its bounds, a list of obstacles, a name, start and goal")
    return World2D(lower, upper, [_shape_from_plain(o) for o in obstacles], name, start, goal)


# A world crosses the worker's wire when a submission's function passes it to one of the
# grader's functions (a planner's world handed to the grader's field, say).
register_return_type(
    World2D,
    "world2d",
    lambda w: (
        w.lower,
        w.upper,
        [_shape_to_plain(o) for o in w.obstacles],
        w.name,
        w.start,
        w.goal,
    ),
    _world_from_plain,
)
