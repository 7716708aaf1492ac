"""A tree planner under sliders: the seed, the step size and the world, and the tree it grows.

:func:`explore_planner` shows :func:`plot_tree_plan` under an integer slider (the seed), a
float slider (the step size) and a menu (the world), redrawn when a control is let go.
Where no Jupyter front end can draw widgets (nbconvert, nbmake) it draws the start values
once, for the reason given in :mod:`labkit.viz.widgets`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from matplotlib.axes import Axes

from labkit.planning import PlanningProblem
from labkit.viz.plot import plot_plan
from labkit.viz.widgets import live_frontend
from labkit.world2d import WORLDS, make_world

__all__ = ["explore_planner", "plot_tree_plan"]

#: ``plan(problem, rng, step_size=...)`` returns a Path (with tree stats) or None
TreePlanner = Callable[..., object]


def plot_tree_plan(
    plan: TreePlanner, world: str, seed: int, step_size: float, ax: Axes | None = None
) -> Axes:
    """Run ``plan`` on the named ``world`` (its start and goal) with ``default_rng(seed)`` and
    ``step_size``; draw the world, the tree and the path (:func:`~labkit.viz.plot.plot_plan`)."""
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; valid worlds: {', '.join(WORLDS)}")
    if not step_size > 0:
        raise ValueError(f"step_size must be positive, got {step_size!r}")
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.subplots(figsize=(5, 5))[1]
    scene = make_world(world)
    problem = PlanningProblem.from_world(scene)
    result = plan(problem, np.random.default_rng(int(seed)), step_size=float(step_size))
    return plot_plan(ax, scene, result, label=f"seed {int(seed)}, step {float(step_size):g}")


def explore_planner(
    plan: TreePlanner,
    worlds: Sequence[str] = ("maze", "forest", "narrow_gap", "polygons"),
    seed: tuple[int, int, int] = (0, 20, 0),
    step_size: tuple[float, float, float] = (0.1, 2.0, 0.5),
) -> None:
    """:func:`plot_tree_plan` under controls: ``seed`` and ``step_size`` are
    ``(minimum, maximum, start)``, ``worlds`` the menu (its first entry shown first)."""
    unknown = [w for w in worlds if w not in WORLDS]
    if not worlds or unknown:
        raise ValueError(f"worlds must be names among {', '.join(WORLDS)}; got {list(worlds)}")
    for name, control in (("seed", seed), ("step_size", step_size)):
        if len(control) != 3 or not control[0] <= control[2] <= control[1]:
            raise ValueError(
                f"{name} must be (minimum, maximum, start) with minimum <= start <= maximum, "
                f"got {control!r}"
            )

    def draw(seed: int, step_size: float, world: str) -> None:
        import matplotlib.pyplot as plt

        plot_tree_plan(plan, world, seed, step_size)
        plt.show()

    if not live_frontend():
        draw(seed[2], step_size[2], worlds[0])
        return
    import ipywidgets as widgets

    low, high, start = step_size
    tick = 10 ** np.floor(np.log10(high - low)) / 10 if high > low else 0.1  # 0.1 for 0.1-2
    widgets.interact(
        draw,
        seed=widgets.IntSlider(value=seed[2], min=seed[0], max=seed[1], continuous_update=False),
        step_size=widgets.FloatSlider(
            value=start, min=low, max=high, step=float(tick), continuous_update=False
        ),
        world=widgets.Dropdown(options=list(worlds), value=worlds[0]),
    )
