"""2-D worlds for the first planning and potential-field exercises.

A :class:`World2D` is a rectangle ``[lower, upper]`` with obstacles: axis-aligned
rectangles (:class:`Rect`), discs (:class:`Circle`) and simple polygons
(:class:`Polygon`). Obstacles are *closed* sets: a point on an obstacle's
boundary is in collision.

Signed distance. For one obstacle ``O`` the signed distance of a point ``p`` is

    d_O(p) = +dist(p, ∂O)  if p ∉ O,      d_O(p) = -dist(p, ∂O)  if p ∈ O,

and the world's is ``d(p) = min_O d_O(p)``. Outside all obstacles this is
exactly the distance to the nearest obstacle; inside, it is exact as long as
obstacles do not overlap. Its gradient ``∇d`` is the unit vector pointing away
from the nearest boundary point (where ``d`` is differentiable, i.e. away from
the medial axis, where any of the equally near directions is returned).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Rect",
    "Circle",
    "Polygon",
    "Shape",
    "World2D",
    "OccupancyGrid",
    "WORLDS",
    "make_world",
]


def _points(ps, what: str = "points") -> np.ndarray:
    """``ps`` as a finite float array of shape (N, 2)."""
    array = np.asarray(ps, dtype=float)
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"{what} must have shape (N, 2), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite")
    return array


def _point(p, what: str = "p") -> np.ndarray:
    """``p`` as a finite float array of shape (2,)."""
    array = np.asarray(p, dtype=float)
    if array.shape != (2,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be 2 finite numbers (x, y), got {p!r}")
    return array


def _unit(v: np.ndarray, norm: np.ndarray) -> np.ndarray:
    """Rows of ``v`` divided by ``norm`` (rows of zero length become (1, 0))."""
    out = np.zeros_like(v)
    out[:, 0] = 1.0
    ok = norm > 1e-15
    out[ok] = v[ok] / norm[ok, None]
    return out


@dataclass(frozen=True, eq=False)
class Rect:
    """The axis-aligned rectangle ``[lower, upper]`` (corners as (x, y))."""

    lower: np.ndarray
    upper: np.ndarray
    name: str | None = None

    def __post_init__(self):
        lower, upper = _point(self.lower, "Rect.lower"), _point(self.upper, "Rect.upper")
        if not np.all(upper > lower):
            raise ValueError(f"Rect needs upper > lower, got lower={lower}, upper={upper}")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    def contains(self, ps: np.ndarray) -> np.ndarray:
        """Flags (N,): ``lower <= p <= upper`` in both coordinates."""
        return np.all((ps >= self.lower) & (ps <= self.upper), axis=1)

    def distance_and_gradient(self, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (N,) and gradient (N, 2).

        With centre ``c``, half-extents ``h`` and ``e = |p - c| - h``:
        ``d = ‖max(e, 0)‖ + min(max(e_x, e_y), 0)``.
        """
        centre, half = (self.lower + self.upper) / 2, (self.upper - self.lower) / 2
        rel = ps - centre
        excess = np.abs(rel) - half
        outside = np.maximum(excess, 0.0)
        out_norm = np.linalg.norm(outside, axis=1)
        inside = np.minimum(excess.max(axis=1), 0.0)
        distance = out_norm + inside
        sign = np.where(rel >= 0, 1.0, -1.0)
        gradient = _unit(outside * sign, out_norm)
        interior = out_norm <= 0
        axis = np.argmax(excess, axis=1)
        inner = np.zeros_like(ps)
        inner[np.arange(len(ps)), axis] = sign[np.arange(len(ps)), axis]
        gradient[interior] = inner[interior]
        return distance, gradient


@dataclass(frozen=True, eq=False)
class Circle:
    """The closed disc of ``radius`` around ``center``."""

    center: np.ndarray
    radius: float
    name: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "center", _point(self.center, "Circle.center"))
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"Circle.radius must be positive, got {self.radius!r}")
        object.__setattr__(self, "radius", float(self.radius))

    def contains(self, ps: np.ndarray) -> np.ndarray:
        """Flags (N,): ``‖p - c‖² <= r²``."""
        return np.sum((ps - self.center) ** 2, axis=1) <= self.radius**2

    def distance_and_gradient(self, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``d = ‖p - c‖ - r`` and ``∇d = (p - c) / ‖p - c‖``."""
        rel = ps - self.center
        norm = np.linalg.norm(rel, axis=1)
        return norm - self.radius, _unit(rel, norm)


@dataclass(frozen=True, eq=False)
class Polygon:
    """A simple (non self-intersecting) polygon with ``vertices`` (M, 2), in order."""

    vertices: np.ndarray
    name: str | None = None

    def __post_init__(self):
        vertices = _points(self.vertices, "Polygon.vertices")
        if len(vertices) < 3:
            raise ValueError(f"a Polygon needs at least 3 vertices, got {len(vertices)}")
        x, y = vertices[:, 0], vertices[:, 1]
        area = 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        if abs(area) < 1e-12:
            raise ValueError("a Polygon must have non-zero area")
        object.__setattr__(self, "vertices", vertices)

    def _edges(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices, np.roll(self.vertices, -1, axis=0)

    def _closest(self, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance (N,) to the boundary and the closest boundary points (N, 2)."""
        a, b = self._edges()  # (M, 2)
        ab = b - a
        rel = ps[:, None, :] - a[None]  # (N, M, 2)
        t = np.clip(np.sum(rel * ab, axis=2) / np.sum(ab * ab, axis=1), 0.0, 1.0)
        closest = a[None] + t[..., None] * ab[None]
        dist = np.linalg.norm(ps[:, None, :] - closest, axis=2)
        k = np.argmin(dist, axis=1)
        rows = np.arange(len(ps))
        return dist[rows, k], closest[rows, k]

    def _inside_even_odd(self, ps: np.ndarray) -> np.ndarray:
        a, b = self._edges()
        px, py = ps[:, 0:1], ps[:, 1:2]
        crosses = (a[:, 1] > py) != (b[:, 1] > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        return np.sum(crosses & (px < x_cross), axis=1) % 2 == 1

    def contains(self, ps: np.ndarray) -> np.ndarray:
        """Flags (N,): inside by the even-odd rule, or on the boundary."""
        dist, _ = self._closest(ps)
        return self._inside_even_odd(ps) | (dist <= 1e-12)

    def distance_and_gradient(self, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``d = ±‖p - b(p)‖`` with ``b(p)`` the closest boundary point; ``∇d = ±(p - b)/‖p - b‖``."""
        dist, closest = self._closest(ps)
        sign = np.where(self._inside_even_odd(ps), -1.0, 1.0)
        return sign * dist, sign[:, None] * _unit(ps - closest, dist)


Shape = Rect | Circle | Polygon


def _polygon_distance_and_parity(
    ps: np.ndarray, starts: np.ndarray, ends: np.ndarray, firsts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance (N, P) of each point to the boundary of each of P polygons, and inside flags.

    ``starts``/``ends`` (E, 2) are all polygon edges stacked, ``firsts`` (P,)
    the index of each polygon's first edge. Inside is the even-odd rule.
    """
    ab = ends - starts
    rel = ps[:, None, :] - starts[None]  # (N, E, 2)
    t = np.clip(np.sum(rel * ab, axis=2) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    gap = np.linalg.norm(rel - t[..., None] * ab, axis=2)  # (N, E)
    py = ps[:, 1:2]
    crosses = (starts[:, 1] > py) != (ends[:, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = starts[:, 0] + (py - starts[:, 1]) * ab[:, 0] / ab[:, 1]
    count = np.add.reduceat((crosses & (ps[:, 0:1] < x_cross)).astype(int), firsts, axis=1)
    return np.minimum.reduceat(gap, firsts, axis=1), count % 2 == 1


@dataclass(frozen=True)
class OccupancyGrid:
    """Square cells of side ``resolution`` covering a world, for grid search.

    Cell ``(i, j)`` (``occupied[i, j]``; ``i`` along x, ``j`` along y) is the
    square ``lower + [i, i+1] × [j, j+1] · resolution`` with centre
    ``lower + (i + ½, j + ½) · resolution``.
    """

    occupied: np.ndarray
    lower: np.ndarray
    resolution: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    @property
    def free(self) -> np.ndarray:
        return ~self.occupied

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the cells (for ``imshow``)."""
        upper = self.lower + np.array(self.shape) * self.resolution
        return (float(self.lower[0]), float(upper[0]), float(self.lower[1]), float(upper[1]))

    def cell_center(self, cells) -> np.ndarray:
        """Centres (..., 2) of integer cells (..., 2)."""
        cells = np.asarray(cells)
        if cells.shape[-1:] != (2,):
            raise ValueError(f"cells must have shape (..., 2), got shape {cells.shape}")
        return self.lower + (cells + 0.5) * self.resolution

    def cell_of(self, points) -> np.ndarray:
        """Integer cells (..., 2) containing ``points`` (..., 2): ``floor((p - lower) / res)``."""
        points = np.asarray(points, dtype=float)
        cells = np.floor((points - self.lower) / self.resolution).astype(int)
        if np.any(cells < 0) or np.any(cells >= np.array(self.shape)):
            raise ValueError(f"points {points.tolist()} lie outside the grid {self.extent}")
        return cells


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
        self.lower, self.upper = _point(self.lower, "lower"), _point(self.upper, "upper")
        if not np.all(self.upper > self.lower):
            raise ValueError(f"need upper > lower, got {self.lower} and {self.upper}")
        self.obstacles = list(self.obstacles)
        for obstacle in self.obstacles:
            if not isinstance(obstacle, Rect | Circle | Polygon):
                raise TypeError(f"obstacles must be Rect, Circle or Polygon, got {obstacle!r}")
        self.start = None if self.start is None else _point(self.start, "start")
        self.goal = None if self.goal is None else _point(self.goal, "goal")

    def obstacle_name(self, index: int) -> str:
        obstacle = self.obstacles[index]
        return obstacle.name or f"{type(obstacle).__name__.lower()}_{index}"

    # ---------------------------------------------------------- point tests
    def in_bounds_batch(self, ps) -> np.ndarray:
        ps = _points(ps)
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
        ps = _points(ps)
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
        return bool(self.in_collision_batch(_point(p)[None])[0])

    def is_free_batch(self, ps) -> np.ndarray:
        """Flags (N,): in bounds and not in any obstacle."""
        return self.in_bounds_batch(ps) & ~self.in_collision_batch(ps)

    def is_free(self, p) -> bool:
        return bool(self.is_free_batch(_point(p)[None])[0])

    def colliding_obstacles(self, p) -> list[str]:
        """Names of the obstacles that contain ``p``."""
        p = _point(p)[None]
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
        ps = _points(ps)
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
        ps = _points(ps)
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
        return float(self.distance_and_gradient(_point(p)[None], include_bounds)[0][0])

    def gradient(self, p, include_bounds: bool = False) -> np.ndarray:
        """``∇d(p)`` (2,): unit vector away from the nearest obstacle boundary."""
        return self.distance_and_gradient(_point(p)[None], include_bounds)[1][0]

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


# ------------------------------------------------------------ named worlds
def _empty(seed: int) -> World2D:
    return World2D((0, 0), (10, 10), [], "empty", start=(1, 1), goal=(9, 9))


def _maze(seed: int) -> World2D:
    # obstacles never touch, so that signed distances are exact inside them too
    walls = [
        Rect((2.0, 0.0), (2.5, 7.0), "wall_1"),
        Rect((4.5, 3.0), (5.0, 10.0), "wall_2"),
        Rect((7.0, 0.0), (7.5, 7.0), "wall_3"),
        Rect((3.0, 4.5), (4.0, 5.0), "stub_1"),
        Rect((8.0, 4.0), (9.2, 4.5), "stub_2"),
    ]
    return World2D((0, 0), (10, 10), walls, "maze", start=(1, 1), goal=(9, 1))


def _forest(seed: int, count: int = 25, gap: float = 0.4) -> World2D:
    """Random discs that keep ``gap`` from each other, the walls, start and goal.

    Disjoint closed discs strictly inside the box leave a connected free
    space, so every forest is solvable (with clearance ``gap / 2``).
    """
    rng = np.random.default_rng(seed)
    start, goal = np.array([0.5, 0.5]), np.array([9.5, 9.5])
    circles: list[Circle] = []
    for _ in range(2000):
        if len(circles) == count:
            break
        radius = rng.uniform(0.3, 0.8)
        centre = rng.uniform(radius + gap, 10 - radius - gap, size=2)
        if min(np.linalg.norm(centre - start), np.linalg.norm(centre - goal)) < radius + 0.5:
            continue
        if any(np.linalg.norm(centre - c.center) < radius + c.radius + gap for c in circles):
            continue
        circles.append(Circle(centre, radius, f"tree_{len(circles)}"))
    return World2D((0, 0), (10, 10), circles, "forest", start=start, goal=goal)


def _narrow_gap(seed: int) -> World2D:
    walls = [
        Rect((4.75, 0.0), (5.25, 6.85), "wall_low"),
        Rect((4.75, 7.15), (5.25, 10.0), "wall_high"),
    ]
    return World2D((0, 0), (10, 10), walls, "narrow_gap", start=(2, 5), goal=(8, 5))


def _local_minimum(seed: int) -> World2D:
    """A U-shaped cup open towards the start, with the goal behind its bottom."""
    cup = [
        Rect((6.0, 3.0), (6.5, 7.0), "cup_bottom"),
        Rect((3.5, 6.5), (6.0, 7.0), "cup_top"),
        Rect((3.5, 3.0), (6.0, 3.5), "cup_low"),
    ]
    return World2D((0, 0), (10, 10), cup, "local_minimum", start=(1.5, 5), goal=(8.5, 5))


def _polygons(seed: int) -> World2D:
    shapes = [
        Polygon([(2, 2), (4, 2.5), (3, 4.5)], "triangle"),
        Polygon([(6, 1), (8, 1), (8, 4), (7, 4), (7, 2), (6, 2)], "l_shape"),
        Polygon([(4, 6), (5.5, 5.5), (6.5, 6.8), (5.5, 8), (4, 7.5)], "pentagon"),
        Circle((8, 7), 0.8, "disc"),
    ]
    return World2D((0, 0), (10, 10), shapes, "polygons", start=(1, 1), goal=(9, 9))


_BUILDERS = {
    "empty": _empty,
    "maze": _maze,
    "forest": _forest,
    "narrow_gap": _narrow_gap,
    "local_minimum": _local_minimum,
    "polygons": _polygons,
}
#: the names :func:`make_world` accepts
WORLDS: tuple[str, ...] = tuple(_BUILDERS)


def make_world(name: str, seed: int = 0) -> World2D:
    """A named world (``seed`` matters for ``"forest"`` only)."""
    if name not in _BUILDERS:
        raise ValueError(f"unknown world {name!r}; valid worlds: {', '.join(WORLDS)}")
    return _BUILDERS[name](int(seed))
