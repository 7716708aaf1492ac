"""Small matplotlib helpers for the planning notebooks; every function returns its Axes.

Nothing here chooses a backend: pyplot is imported only when a function must
create a figure (``ax=None``). Tests can pass ``matplotlib.figure.Figure().add_subplot()``.
Trees, roadmaps and paths of more than two dimensions are drawn in the
coordinates ``dims`` (default the first two).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Polygon as PolygonPatch
from matplotlib.patches import Rectangle

from labkit.world2d import Circle, OccupancyGrid, Polygon, Rect, World2D

__all__ = [
    "plot_field",
    "plot_world",
    "plot_tree",
    "plot_roadmap",
    "plot_path",
    "plot_grid",
    "plot_learning_curve",
]

OBSTACLE_STYLE = dict(facecolor="0.35", edgecolor="0.15", linewidth=0.8)


def _new_axes() -> Axes:
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(5, 5))[1]


def _xy(points, dims: Sequence[int], what: str) -> np.ndarray:
    points = np.asarray(getattr(points, "waypoints", points), dtype=float)
    if points.ndim != 2 or points.shape[1] <= max(dims):
        raise ValueError(
            f"{what} must have shape (N, dof) with dof > {max(dims)}, got shape {points.shape}"
        )
    return points[:, list(dims)]


def plot_world(
    world: World2D, ax: Axes | None = None, show_query: bool = True, labels: bool = False
) -> Axes:
    """Bounds, obstacles and (``show_query``) the world's start (green) and goal (red)."""
    ax = _new_axes() if ax is None else ax
    size = world.upper - world.lower
    ax.add_patch(Rectangle(world.lower, *size, fill=False, edgecolor="k", linewidth=1.2))
    for index, obstacle in enumerate(world.obstacles):
        if isinstance(obstacle, Rect):
            patch = Rectangle(obstacle.lower, *(obstacle.upper - obstacle.lower), **OBSTACLE_STYLE)
            centre = (obstacle.lower + obstacle.upper) / 2
        elif isinstance(obstacle, Circle):
            patch = CirclePatch(obstacle.center, obstacle.radius, **OBSTACLE_STYLE)
            centre = obstacle.center
        elif isinstance(obstacle, Polygon):
            patch = PolygonPatch(obstacle.vertices, closed=True, **OBSTACLE_STYLE)
            centre = obstacle.vertices.mean(axis=0)
        else:  # pragma: no cover - World2D validates its obstacles
            raise TypeError(f"cannot draw {obstacle!r}")
        ax.add_patch(patch)
        if labels:
            ax.annotate(world.obstacle_name(index), centre, ha="center", va="center", fontsize=7)
    if show_query and world.start is not None:
        ax.plot(*world.start, "o", color="tab:green", markersize=8, label="start", zorder=5)
    if show_query and world.goal is not None:
        ax.plot(*world.goal, "*", color="tab:red", markersize=12, label="goal", zorder=5)
    margin = 0.02 * size
    ax.set_xlim(world.lower[0] - margin[0], world.upper[0] + margin[0])
    ax.set_ylim(world.lower[1] - margin[1], world.upper[1] + margin[1])
    ax.set_aspect("equal")
    ax.set_title(world.name)
    return ax


def plot_tree(
    ax: Axes, nodes, parents, dims: Sequence[int] = (0, 1), color: str = "tab:blue", **style
) -> Axes:
    """Edges ``nodes[i] → nodes[parents[i]]`` (roots have a parent of -1 or None)."""
    xy = _xy(nodes, dims, "nodes")
    parents = [-1 if p is None else int(p) for p in parents]
    if len(parents) != len(xy):
        raise ValueError(f"need one parent per node, got {len(parents)} for {len(xy)} nodes")
    segments = [(xy[i], xy[p]) for i, p in enumerate(parents) if p >= 0]
    style = dict(linewidths=0.8, alpha=0.7) | style
    ax.add_collection(LineCollection(segments, colors=color, **style))
    ax.plot(xy[:, 0], xy[:, 1], ".", color=color, markersize=2)
    return ax


def plot_roadmap(
    ax: Axes, nodes, edges, dims: Sequence[int] = (0, 1), color: str = "tab:purple", **style
) -> Axes:
    """Nodes (N, dof) and undirected ``edges`` given as index pairs (M, 2)."""
    xy = _xy(nodes, dims, "nodes")
    edges = np.asarray(edges, dtype=int).reshape(-1, 2)
    style = dict(linewidths=0.6, alpha=0.5) | style
    ax.add_collection(LineCollection(xy[edges], colors=color, **style))
    ax.plot(xy[:, 0], xy[:, 1], ".", color=color, markersize=3)
    return ax


def plot_path(ax: Axes, waypoints, dims: Sequence[int] = (0, 1), **style) -> Axes:
    """A path (a :class:`~labkit.planning.Path` or an (N, dof) array) as a polyline."""
    xy = _xy(waypoints, dims, "waypoints")
    style = dict(color="tab:orange", linewidth=2.5, marker="o", markersize=3) | style
    ax.plot(xy[:, 0], xy[:, 1], **style)
    return ax


def plot_grid(
    ax: Axes,
    occupancy: OccupancyGrid | np.ndarray,
    extent: Sequence[float] | None = None,
    cmap: str = "Greys",
    alpha: float = 0.6,
    **style,
) -> Axes:
    """An occupancy grid (or any (nx, ny) array indexed [x, y], e.g. visit order or cost).

    A plain array needs ``extent = (x_min, x_max, y_min, y_max)``.
    """
    if isinstance(occupancy, OccupancyGrid):
        values, extent = occupancy.occupied, occupancy.extent if extent is None else extent
    else:
        values = np.asarray(occupancy)
        if extent is None:
            raise ValueError("plot_grid needs extent=(x_min, x_max, y_min, y_max) for an array")
    if values.ndim != 2:
        raise ValueError(f"the grid must be 2-D (nx, ny), got shape {values.shape}")
    ax.imshow(
        np.asarray(values, dtype=float).T,
        origin="lower",
        extent=tuple(extent),
        cmap=cmap,
        alpha=alpha,
        interpolation="nearest",
        **style,
    )
    return ax


def plot_learning_curve(
    ax: Axes,
    values,
    label: str | None = None,
    smooth: int = 1,
    xlabel: str = "iteration",
    ylabel: str = "value",
) -> Axes:
    """``values`` against their index, with an optional moving average of ``smooth`` points."""
    values = np.asarray(values, dtype=float).ravel()
    if smooth > 1 and len(values) >= smooth:
        ax.plot(values, alpha=0.3, color="tab:blue")
        averaged = np.convolve(values, np.ones(smooth) / smooth, mode="valid")
        ax.plot(np.arange(smooth - 1, len(values)), averaged, color="tab:blue", label=label)
    else:
        ax.plot(values, color="tab:blue", label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if label is not None:
        ax.legend()
    return ax


def plot_field(
    world: World2D,
    goal,
    potential: Callable[[np.ndarray], float],
    force: Callable[[np.ndarray], np.ndarray],
    paths: Sequence[np.ndarray] = (),
    n: int = 25,
    ax: Axes | None = None,
) -> Axes:
    """A 2-D potential field over ``world``: contours of ``log(1 + U)`` and the direction of the
    force on an ``n × n`` grid of free points, ``paths`` (start dot, line) and the goal (star).

    ``potential(p)`` and ``force(p)`` are evaluated at each free grid point ``p`` (2,), e.g.
    the student's potentials and field with the notebook's gains bound by a lambda.
    """
    if n < 2:
        raise ValueError(f"n must be at least 2 grid points per axis, got {n}")
    ax = plot_world(world, ax=ax, show_query=False)
    xs = np.linspace(world.lower[0], world.upper[0], n)
    ys = np.linspace(world.lower[1], world.upper[1], n)
    grid_x, grid_y = np.meshgrid(xs, ys)
    points = np.stack([grid_x.ravel(), grid_y.ravel()], axis=1)
    free = world.is_free_batch(points)
    values = np.full(len(points), np.nan)
    forces = np.zeros((len(points), 2))
    for i in np.flatnonzero(free):
        values[i] = float(potential(points[i]))
        forces[i] = np.asarray(force(points[i]), dtype=float).reshape(2)
    ax.contour(
        grid_x, grid_y, np.log1p(values.reshape(grid_x.shape)), 15, cmap="viridis", linewidths=0.8
    )
    unit = forces / np.maximum(np.linalg.norm(forces, axis=1, keepdims=True), 1e-9)
    ax.quiver(*points[free].T, *unit[free].T, color="0.4", scale=40, width=0.003)
    for path in paths:
        path = np.asarray(path, dtype=float)
        ax.plot(path[:, 0], path[:, 1], color="tab:orange", lw=2)
        ax.plot(*path[0], "o", color="tab:green")
    ax.plot(*np.asarray(goal, dtype=float), "*", color="tab:red", markersize=14)
    return ax
