"""Occupancy grids: square cells over a 2-D box, for grid search (A*)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["OccupancyGrid"]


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
