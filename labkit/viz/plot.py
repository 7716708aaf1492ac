"""Small matplotlib helpers for the planning notebooks; every function returns its Axes.

Nothing here chooses a backend: pyplot is imported only when a function must
create a figure (``ax=None``). Tests can pass ``matplotlib.figure.Figure().add_subplot()``.
Trees, roadmaps and paths of more than two dimensions are drawn in the
coordinates ``dims`` (default the first two).

:func:`plot_plan` draws one planner's answer in a 2-D world with what it built on
the way (its grid's expanded cells, roadmap or tree, from ``Path.stats``);
:func:`plot_convergence` path lengths against an iteration budget;
:func:`plot_configuration_space` a two-link arm in its workspace next to its
configuration space.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Polygon as PolygonPatch
from matplotlib.patches import Rectangle

from labkit.world2d import Circle, OccupancyGrid, Polygon, Rect, TwoLinkArm, World2D

__all__ = [
    "plot_configuration_space",
    "plot_convergence",
    "plot_field",
    "plot_grid",
    "plot_learning_curve",
    "plot_path",
    "plot_plan",
    "plot_roadmap",
    "plot_tree",
    "plot_world",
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


def _summary(result) -> str:
    """``length L`` and, where the stats have them, the cells expanded or the nodes, and ms."""
    stats = result.stats if isinstance(getattr(result, "stats", None), dict) else {}
    parts = [f"length {result.length():.2f}"]
    if "expanded" in stats:
        parts.append(f"{stats['expanded']} cells")
    elif "nodes" in stats:
        parts.append(f"{len(stats['nodes'])} nodes")
    if isinstance(stats.get("time"), int | float):
        parts.append(f"{1e3 * stats['time']:.0f} ms")
    return ", ".join(parts)


def plot_plan(
    ax: Axes,
    world: World2D,
    result,
    grid: OccupancyGrid | None = None,
    label: str | None = None,
) -> Axes:
    """One planner's answer ``result`` (a :class:`~labkit.planning.Path` or None) in ``world``.

    Drawn from the bottom up: the occupancy ``grid`` (if given), the world, what the
    planner built as its ``stats`` hold it — a grid search's expanded cells
    (``"closed"``, with ``grid``), a roadmap (``"nodes"`` and ``"edges"``) or a tree
    (``"nodes"`` and ``"parents"``) — and the path. The title is ``label`` followed by
    "no path" or the path's length, the cells expanded or nodes, and the time (ms)
    when the stats have them (on a second line when the title is long).
    """
    if grid is not None:
        plot_grid(ax, grid)
    plot_world(world, ax=ax)
    stats = getattr(result, "stats", None)
    stats = stats if isinstance(stats, dict) else {}
    if grid is not None and "closed" in stats:
        plot_grid(ax, stats["closed"], extent=grid.extent, cmap="Blues", alpha=0.35)
    if "nodes" in stats and "edges" in stats:
        plot_roadmap(ax, stats["nodes"], stats["edges"])
    elif "nodes" in stats and "parents" in stats:
        plot_tree(ax, stats["nodes"], stats["parents"])
    if result is not None:
        plot_path(ax, result)
    summary = "no path" if result is None else _summary(result)
    if label is None:
        ax.set_title(summary)
    else:  # a long title on two lines: three panels side by side fit about 36 characters each
        separator = ": " if len(label) + len(summary) <= 34 else "\n"
        ax.set_title(f"{label}{separator}{summary}")
    return ax


def plot_convergence(
    ax: Axes,
    results: Mapping[int, object],
    label: str = "RRT*",
    references: Mapping[str, float] | None = None,
) -> Axes:
    """Path length against the iteration budget: ``results`` maps budgets to paths (or None,
    drawn as a gap), on a log axis; each of ``references`` (name → length) is a
    horizontal line, e.g. plain RRT's length and the grid optimum."""
    if not results:
        raise ValueError("results must map at least one iteration budget to a path")
    budgets = sorted(results)
    lengths = [np.nan if results[n] is None else results[n].length() for n in budgets]
    ax.plot(budgets, lengths, "o-", label=label)
    styles = [dict(color="tab:red", ls="--"), dict(color="k", ls=":")]
    for index, (name, value) in enumerate((references or {}).items()):
        ax.axhline(value, label=name, **styles[index % len(styles)])
    ax.set_xscale("log")
    ax.set_xticks(budgets, [str(n) for n in budgets])  # every budget, even one without a path
    ax.minorticks_off()
    ax.set_xlabel("iterations")
    ax.set_ylabel("path length")
    ax.legend()
    return ax


def plot_configuration_space(
    workspace: World2D,
    arm: TwoLinkArm,
    poses,
    cspace: OccupancyGrid | None = None,
    axes: Sequence[Axes] | None = None,
) -> tuple[Axes, Axes]:
    """A two-link ``arm`` at ``poses`` (K, 2) among the obstacles of ``workspace`` (left), and
    its configuration space with the C-obstacle and the same poses as dots (right).

    ``cspace`` defaults to ``arm.configuration_space(workspace)`` (180 × 180 cells);
    ``axes`` to a new figure of two panels. Pose ``k`` has the same colour on both sides.
    """
    poses = np.asarray(poses, dtype=float).reshape(-1, 2)
    cspace = arm.configuration_space(workspace) if cspace is None else cspace
    if axes is None:
        import matplotlib.pyplot as plt

        axes = plt.subplots(1, 2, figsize=(10, 4.5))[1]
    left, right = axes
    plot_world(workspace, ax=left, show_query=False)
    plot_grid(right, cspace, cmap="Greys", alpha=1.0)
    for k, joints in enumerate(arm.joints(poses)):
        colour = f"C{k}"
        left.plot(joints[:, 0], joints[:, 1], "o-", color=colour, lw=4, markersize=5)
        right.plot(*poses[k], "o", color=colour, markersize=8)
    one = len(workspace.obstacles) == 1
    what = f"the {workspace.obstacle_name(0)}" if one else "the obstacles"
    left.set_title(f"workspace: a 2-link arm and {what}")
    right.set_xlim(-np.pi, np.pi)
    right.set_ylim(-np.pi, np.pi)
    right.set_xlabel(r"$\theta_1$")
    right.set_ylabel(r"$\theta_2$")
    right.set_title(f"configuration space: {what} as {'a C-obstacle' if one else 'C-obstacles'}")
    return left, right
