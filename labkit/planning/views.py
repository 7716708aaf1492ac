"""The views of notebook 01: planners compared, a tree planner under sliders, and the
Franka's planning queries.

Planners side by side on one problem: success, time, collision checks and path length.

:func:`compare_planners` runs every planner once per seed, re-checks each path
with :func:`~labkit.planning.verify_path` (a path it rejects counts as a failure,
with the reason kept) and, given a ``shortcut``, shortens every valid path. Its
:class:`Comparison` prints as the notebook's table::

    planner      solved  time (ms)   checks          length
    RRT             3/3         52     9120    16.03 → 13.77

Medians, not means: one unlucky seed (a planner that needs ten times the usual
iterations) would otherwise decide the row. Times are wall-clock and only
compare planners run in the same call.

A tree planner under sliders: the seed, the step size and the world, and the tree it grows.

:func:`explore_planner` shows :func:`plot_tree_plan` under an integer slider (the seed), a
float slider (the step size) and a menu (the world), redrawn when a control is let go.
Where no Jupyter front end can draw widgets (nbconvert, nbmake) it draws the start values
once, for the reason given in :mod:`labkit.viz.widgets`.

:func:`plot_queries` — the start and the goal of each planning problem, rendered.

They need the ``lab`` extra: ``import labkit.planning`` never imports them, a notebook
does (``from labkit.planning import views``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes

from labkit.planning import Path, PlanningProblem, verify_path
from labkit.viz import render
from labkit.viz.cameras import Camera
from labkit.viz.plot import plot_plan
from labkit.viz.widgets import live_frontend
from labkit.world2d import WORLDS, make_world

__all__ = [
    "Comparison",
    "PlannerSummary",
    "compare_planners",
    "explore_planner",
    "plot_queries",
    "plot_tree_plan",
]


# ------------------------------------------------------------ the comparison
#: ``plan(problem, rng)`` returns a Path or None
Planner = Callable[[PlanningProblem, np.random.Generator], Path | None]
#: ``shortcut(problem, path, rng)`` returns a Path no longer than ``path``
Shortcut = Callable[[PlanningProblem, Path, np.random.Generator], Path]


@dataclass(frozen=True)
class PlannerSummary:
    """One planner over all seeds. Time and checks are medians over every run; lengths are
    medians over the valid paths (NaN when there is none, or no shortcut was given)."""

    name: str
    runs: int
    #: runs that returned a path which ``verify_path`` accepts
    solved: int
    #: median seconds per plan
    time: float
    #: median configurations collision-checked per plan (``problem.checks``)
    checks: float
    #: median length of the valid paths
    length: float
    #: median length of the valid paths after ``shortcut``
    shortcut_length: float
    #: for each rejected path (or rejected shortcut): the seed and the first problem found
    problems: tuple[str, ...] = ()


@dataclass(frozen=True)
class Comparison:
    """The rows of :func:`compare_planners`, one per planner, in the order given."""

    problem: str
    rows: tuple[PlannerSummary, ...]

    def row(self, name: str) -> PlannerSummary:
        """The row of planner ``name``; a ValueError lists the planners compared."""
        for row in self.rows:
            if row.name == name:
                return row
        names = ", ".join(repr(r.name) for r in self.rows)
        raise ValueError(f"no planner {name!r} in this comparison; planners: {names}")

    def __str__(self) -> str:
        width = max([12, *(len(r.name) for r in self.rows)])
        header = f"{'solved':>6s} {'time (ms)':>10s} {'checks':>8s} {'length':>15s}"
        lines = [f"{'planner':{width}s} {header}"]
        for r in self.rows:
            lines.append(
                f"{r.name:{width}s} {r.solved:3d}/{r.runs:<2d} {r.time * 1e3:10.0f} "
                f"{r.checks:8.0f} {r.length:7.2f} → {r.shortcut_length:5.2f}"
            )
        lines += [f"  {r.name}: {text}" for r in self.rows for text in r.problems]
        return "\n".join(lines)


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else math.nan


def compare_planners(
    problem: PlanningProblem,
    planners: Mapping[str, Planner],
    seeds: Iterable[int] = range(5),
    shortcut: Shortcut | None = None,
) -> Comparison:
    """Run each of ``planners`` (name → ``plan(problem, rng)``) once per seed on ``problem``.

    Run ``s`` gets ``np.random.default_rng(s)`` and the problem's counters reset, so
    ``checks`` counts that plan alone; ``shortcut(problem, path, rng)`` gets a fresh
    generator of the same seed. Every path and every shortcut path is checked with
    :func:`~labkit.planning.verify_path`.
    """
    if not isinstance(problem, PlanningProblem):
        raise TypeError(f"problem must be a PlanningProblem, got {type(problem).__name__}")
    seeds = [int(s) for s in seeds]
    if not planners or not seeds:
        raise ValueError("compare_planners needs at least one planner and one seed")
    rows = []
    for name, plan in planners.items():
        times, checks, lengths, shortened, problems = [], [], [], [], []
        for seed in seeds:
            problem.reset_counters()
            started = time.perf_counter()
            result = plan(problem, np.random.default_rng(seed))
            times.append(time.perf_counter() - started)
            checks.append(problem.checks)
            if result is None:
                continue
            found = verify_path(problem, result)
            if found:
                problems.append(f"seed {seed}: {found[0]}")
                continue
            lengths.append(result.length())
            if shortcut is not None:
                short = shortcut(problem, result, np.random.default_rng(seed))
                found = verify_path(problem, short)
                if found:
                    problems.append(f"seed {seed}, after shortcut: {found[0]}")
                else:
                    shortened.append(short.length())
        rows.append(
            PlannerSummary(
                name=name,
                runs=len(seeds),
                solved=len(lengths),
                time=_median(times),
                checks=_median(checks),
                length=_median(lengths),
                shortcut_length=_median(shortened),
                problems=tuple(problems),
            )
        )
    return Comparison(problem.name, tuple(rows))


# -------------------------------------------------------------- the explorer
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


# -------------------------------------------------------- the Franka's queries
def plot_queries(
    problems: Mapping[str, PlanningProblem],
    camera: Camera | Mapping[str, Camera] = "front",
    width: int = 240,
    height: int = 180,
):
    """A figure with one column per Franka problem (name → problem): its start above its
    goal, rendered with shadows from ``camera`` (one for all, or name → camera).
    The problems' arms are left as they were. Returns the matplotlib Figure."""
    import matplotlib.pyplot as plt

    if not problems:
        raise ValueError("plot_queries needs at least one problem")
    missing = [name for name, problem in problems.items() if problem.arm is None]
    if missing:
        raise ValueError(f"problems {missing} are not arm problems (use franka_problem(scene))")
    figure, axes = plt.subplots(2, len(problems), figsize=(4 * len(problems), 6), squeeze=False)
    for column, (name, problem) in enumerate(problems.items()):
        view = camera.get(name, "front") if isinstance(camera, Mapping) else camera
        pictures = render.render_trajectory(
            problem.arm,
            np.stack([problem.start, problem.goal]),
            camera=view,
            width=width,
            height=height,
            shadows=True,
        )
        for row, label in enumerate(("start", "goal")):
            axes[row, column].imshow(pictures[row])
            axes[row, column].set_axis_off()
            axes[row, column].set_title(f"{name}: {label}")
    return figure
