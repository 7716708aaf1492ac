"""The named example worlds of the planning and potential-field notebooks (:func:`make_world`).

All are the box ``[0, 10]²`` with a suggested start and goal; only ``"forest"``
depends on the seed.
"""

from __future__ import annotations

import numpy as np

from labkit.world2d.shapes import Circle, Polygon, Rect
from labkit.world2d.world import World2D

__all__ = ["WORLDS", "make_world"]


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
