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

The pieces: :mod:`~labkit.world2d.shapes` (the obstacles and their signed
distances), :mod:`~labkit.world2d.world` (:class:`World2D`),
:mod:`~labkit.world2d.grid` (:class:`OccupancyGrid`), :mod:`~labkit.world2d.worlds`
(the named worlds of :func:`make_world`) and :mod:`~labkit.world2d.two_link`
(a planar two-link arm and its configuration-space obstacles).
"""

from labkit.world2d.grid import OccupancyGrid
from labkit.world2d.shapes import Circle, Polygon, Rect, Shape
from labkit.world2d.two_link import TwoLinkArm
from labkit.world2d.world import World2D
from labkit.world2d.worlds import WORLDS, make_world

__all__ = [
    "Rect",
    "Circle",
    "Polygon",
    "Shape",
    "World2D",
    "OccupancyGrid",
    "TwoLinkArm",
    "WORLDS",
    "make_world",
]
