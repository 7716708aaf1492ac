"""Obstacle shapes of the 2-D worlds and their signed distances.

Every shape is a *closed* set ``O``: a point on its boundary is inside. The
signed distance of a point ``p`` is

    d_O(p) = +dist(p, ∂O)  if p ∉ O,      d_O(p) = -dist(p, ∂O)  if p ∈ O,

and its gradient ``∇d_O`` is the unit vector pointing away from the nearest
boundary point (where ``d_O`` is differentiable, i.e. away from the medial
axis; there any of the equally near directions is returned).

Each shape answers for a batch of points ``ps`` (N, 2): :meth:`contains`
(flags (N,)) and :meth:`distance_and_gradient` ((N,) and (N, 2)).
``_polygon_distance_and_parity`` does the polygon part for many polygons at
once, for :class:`~labkit.world2d.world.World2D`'s fast point tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from labkit.validation import as_array

__all__ = ["Circle", "Polygon", "Rect", "Shape"]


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
        lower = as_array(self.lower, "Rect.lower (x, y)", (2,))
        upper = as_array(self.upper, "Rect.upper (x, y)", (2,))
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
        object.__setattr__(self, "center", as_array(self.center, "Circle.center (x, y)", (2,)))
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
        vertices = as_array(self.vertices, "Polygon.vertices", (None, 2))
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


#: an obstacle of a :class:`~labkit.world2d.World2D`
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
