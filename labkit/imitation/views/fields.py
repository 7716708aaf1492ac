"""Pictures of notebook 04 in the plane (mm): learned 2-D fields as streamlines, the LASA
shapes and named paths. The Franka drawing them is in :mod:`labkit.imitation.views.drawing`.

* :func:`streamlines` — a matplotlib streamplot of a field ``ẋ = f(x)`` (mm, mm/s) over a box,
  with demonstrations and rollouts drawn on it (:class:`~labkit.imitation.drawing.HandRun`:
  what the arm drew solid, the field's ideal path from the same start dotted);
* :func:`plot_shapes` — the LASA shapes side by side, their seven demonstrations each;
* :func:`plot_paths` — named 2-D paths over demonstrations, with point and ellipse obstacles.

Runs are drawn in matplotlib's ``tab10`` colours (:data:`COLOURS`), as the drawing's video
draws their traces.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes

from labkit.imitation.drawing import Field, HandRun
from labkit.validation import whole

__all__ = ["COLOURS", "plot_paths", "plot_shapes", "streamlines"]

#: matplotlib's tab10 colours (RGBA), one per run
COLOURS = np.array(
    [
        (0.12, 0.47, 0.71, 1.0),
        (1.00, 0.50, 0.05, 1.0),
        (0.17, 0.63, 0.17, 1.0),
        (0.84, 0.15, 0.16, 1.0),
        (0.58, 0.40, 0.74, 1.0),
        (0.55, 0.34, 0.29, 1.0),
        (0.89, 0.47, 0.76, 1.0),
        (0.50, 0.50, 0.50, 1.0),
        (0.74, 0.74, 0.13, 1.0),
        (0.09, 0.75, 0.81, 1.0),
    ],
    dtype=np.float32,
)


def _as_path(path, what: str) -> np.ndarray:
    array = np.asarray(path.plane_xy if isinstance(path, HandRun) else path, dtype=float)
    if array.ndim != 2 or array.shape[1] != 2 or len(array) == 0:
        raise ValueError(f"{what} must be 2-D paths of shape (T, 2) (mm), got {array.shape}")
    return array


def streamlines(
    field: Field,
    bounds: Sequence[float],
    demos: Sequence[np.ndarray] = (),
    runs: Sequence[HandRun | np.ndarray] = (),
    *,
    n: int = 40,
    density: float = 1.0,
    target=(0.0, 0.0),
    ax: Axes | None = None,
) -> Axes:
    """Streamlines of ``field`` ((n, 2) mm -> (n, 2) mm/s, evaluated once on an ``n × n`` grid)
    over ``bounds = (x_min, x_max, y_min, y_max)`` (mm), grey; ``demos`` (T, 2) in black;
    ``runs`` — :class:`HandRun` s (what the arm drew solid, labelled "on the arm", the ideal
    path ``field_xy`` dotted in the same colour) or plain (T, 2) rollouts of the field
    (labelled "rollout") — with their starts as dots; the ``target`` as a star. Returns the
    Axes (a new figure when ``ax`` is None)."""
    box = np.asarray(bounds, dtype=float)
    if box.shape != (4,) or not np.all(np.isfinite(box)) or box[0] >= box[1] or box[2] >= box[3]:
        raise ValueError(
            f"bounds must be (x_min, x_max, y_min, y_max) with min < max, got {bounds!r}"
        )
    n = whole(n, "n (grid points per axis)", 2)
    xs, ys = np.linspace(box[0], box[1], n), np.linspace(box[2], box[3], n)
    grid_x, grid_y = np.meshgrid(xs, ys)
    points = np.stack([grid_x.ravel(), grid_y.ravel()], axis=1)
    velocity = np.asarray(field(points), dtype=float)
    if velocity.shape != points.shape or not np.all(np.isfinite(velocity)):
        raise ValueError(
            f"field must map ({len(points)}, 2) positions to ({len(points)}, 2) finite "
            f"velocities, got shape {velocity.shape}"
        )
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.subplots(figsize=(5, 5))[1]
    u, v = (velocity[:, i].reshape(grid_x.shape) for i in range(2))
    ax.streamplot(xs, ys, u, v, density=density, color="0.65", linewidth=0.8, arrowsize=0.8)
    for index, demo in enumerate(demos):
        demo = _as_path(demo, "demos")
        ax.plot(*demo.T, color="k", lw=1.5, label="demonstration" if index == 0 else None)
    labelled: set[str] = set()  # each kind of path named once in the legend

    def label(name: str) -> str | None:
        if name in labelled:
            return None
        labelled.add(name)
        return name

    for index, run in enumerate(runs):
        colour = tuple(COLOURS[index % len(COLOURS)])
        path = _as_path(run, "runs")
        on_arm = isinstance(run, HandRun)  # a plain (T, 2) path never went near the arm
        ax.plot(*path.T, color=colour, lw=2, label=label("on the arm" if on_arm else "rollout"))
        if on_arm:
            ax.plot(*run.field_xy.T, ":", color=colour, lw=1.5, label=label("ideal (field)"))
        ax.plot(*path[0], "o", color=colour, markersize=5)
    ax.plot(*np.asarray(target, dtype=float), "*", color="tab:red", markersize=12)
    ax.set(xlim=box[:2], ylim=box[2:], xlabel="x (mm)", ylabel="y (mm)", aspect="equal")
    if len(demos) or len(runs):
        ax.legend(fontsize=8, loc="best")
    return ax


def plot_shapes(names: Sequence[str], columns: int = 5):
    """The LASA shapes ``names`` side by side, their seven demonstrations each, the target
    starred: a Figure."""
    import matplotlib.pyplot as plt

    from labkit.imitation import load_lasa

    rows = -(-len(names) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(2.2 * columns, 2.2 * rows), squeeze=False)
    for ax in axes.ravel()[len(names) :]:
        ax.axis("off")
    for ax, name in zip(axes.ravel(), names, strict=False):
        for demo in load_lasa(name).demos:
            ax.plot(*demo.x.T, color="k", lw=0.8)
            ax.plot(*demo.x[0], "o", color="tab:blue", markersize=3)
        ax.plot(0, 0, "*", color="tab:red", markersize=9)
        ax.set_title(name, fontsize=9)
        ax.set(aspect="equal", xticks=[], yticks=[])
    fig.tight_layout()
    return fig


def plot_paths(
    paths: dict[str, np.ndarray],
    demos: Sequence[np.ndarray] = (),
    *,
    points: Sequence = (),
    ellipses: Sequence = (),
    ax: Axes | None = None,
) -> Axes:
    """Named 2-D paths (T, 2) in colour over ``demos`` in black, with point obstacles
    (crosses and a 2 mm circle) and :class:`~labkit.imitation.Ellipse` obstacles (filled, the
    margin dashed): an Axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        ax = plt.subplots(figsize=(5, 4))[1]
    for index, demo in enumerate(demos):
        ax.plot(
            *_as_path(demo, "demos").T,
            color="k",
            lw=1.2,
            label="demonstration" if index == 0 else None,
        )
    for index, (label, path) in enumerate(paths.items()):
        path = _as_path(path, label)
        colour = tuple(COLOURS[index % len(COLOURS)])
        ax.plot(*path.T, color=colour, lw=1.8, label=label)
        ax.plot(*path[0], "o", color=colour, markersize=4)
    for point in points:
        ax.plot(*point, "x", color="tab:red", markersize=8)
        ax.add_patch(plt.Circle(point, 2.0, fill=False, color="tab:red", lw=0.8))
    for ellipse in ellipses:
        ax.fill(*ellipse.boundary().T, color="tab:red", alpha=0.35)
        if ellipse.margin > 0:
            ax.plot(*ellipse.boundary(margin=True).T, "--", color="tab:red", lw=0.8)
    ax.plot(0, 0, "*", color="tab:red", markersize=10)
    ax.set(aspect="equal", xlabel="x (mm)", ylabel="y (mm)")
    ax.legend(fontsize=8, loc="best")
    return ax
