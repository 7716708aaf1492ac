"""A planar two-link arm in a 2-D world, and the obstacles of its configuration space.

The arm's base is the origin. With joint angles ``θ = (θ₁, θ₂)`` and link lengths
``l₁, l₂`` its elbow and hand are

    e(θ) = l₁ (cos θ₁, sin θ₁),      h(θ) = e(θ) + l₂ (cos(θ₁ + θ₂), sin(θ₁ + θ₂)).

A configuration collides when a point of either link lies in an obstacle of the
world. Mapping every ``θ`` of a grid over ``[-π, π]²`` shows how one disc in the
workspace becomes a curved *C-obstacle*: the first picture of configuration space.
The links are checked at ``samples`` points each (12 by default, 9 cm apart on
the 1 m link), enough for the picture, not a certified collision test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from labkit.validation import whole
from labkit.world2d.grid import OccupancyGrid
from labkit.world2d.world import World2D

__all__ = ["TwoLinkArm"]


@dataclass(frozen=True)
class TwoLinkArm:
    """A planar arm with two revolute joints at the origin and links of ``lengths`` (m)."""

    lengths: tuple[float, float] = (1.0, 0.8)

    def __post_init__(self):
        lengths = tuple(float(v) for v in np.asarray(self.lengths, dtype=float).ravel())
        if len(lengths) != 2 or not all(math.isfinite(v) and v > 0 for v in lengths):
            raise ValueError(f"lengths must be two positive numbers, got {self.lengths!r}")
        object.__setattr__(self, "lengths", lengths)

    def _angles(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        theta = theta[None] if theta.ndim == 1 else theta
        if theta.ndim != 2 or theta.shape[1] != 2 or not np.all(np.isfinite(theta)):
            raise ValueError(
                f"theta must be finite joint angles of shape (2,) or (N, 2), got {theta.shape}"
            )
        return theta

    def joints(self, theta) -> np.ndarray:
        """Base, elbow and hand (N, 3, 2) for joint angles ``theta`` (N, 2) or (2,)."""
        theta = self._angles(theta)
        a1, a12 = theta[:, 0], theta[:, 0] + theta[:, 1]
        elbow = self.lengths[0] * np.stack([np.cos(a1), np.sin(a1)], axis=1)
        hand = elbow + self.lengths[1] * np.stack([np.cos(a12), np.sin(a12)], axis=1)
        return np.stack([np.zeros_like(elbow), elbow, hand], axis=1)

    def points(self, theta, samples: int = 12) -> np.ndarray:
        """Points (N, 2·samples, 2) evenly along both links, base to elbow, elbow to hand."""
        if samples < 2:
            raise ValueError(f"samples must be at least 2 per link, got {samples}")
        base, elbow, hand = np.moveaxis(self.joints(theta), 1, 0)
        t = np.linspace(0.0, 1.0, samples)[None, :, None]
        first = base[:, None] + t * (elbow - base)[:, None]
        second = elbow[:, None] + t * (hand - elbow)[:, None]
        return np.concatenate([first, second], axis=1)

    def in_collision_batch(self, world: World2D, theta, samples: int = 12) -> np.ndarray:
        """Flags (N,): whether a sampled point of either link lies in an obstacle of ``world``."""
        points = self.points(theta, samples)
        hits = world.in_collision_batch(points.reshape(-1, 2))
        return hits.reshape(len(points), -1).any(axis=1)

    def configuration_space(
        self, world: World2D, cells: int = 180, samples: int = 12
    ) -> OccupancyGrid:
        """The C-obstacle of ``world`` on ``cells × cells`` cells over ``(θ₁, θ₂) ∈ [-π, π]²``.

        Cell ``(i, j)`` is occupied when the arm at its centre collides (see
        :meth:`in_collision_batch`); plot it with :func:`labkit.viz.plot.plot_grid`.
        """
        cells = whole(cells, "cells (per axis)", 2)
        grid = OccupancyGrid(np.zeros((cells, cells), bool), np.full(2, -np.pi), 2 * np.pi / cells)
        i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
        centres = grid.cell_center(np.stack([i, j], axis=-1).reshape(-1, 2))
        occupied = self.in_collision_batch(world, centres, samples).reshape(cells, cells)
        return OccupancyGrid(occupied, grid.lower, grid.resolution)
