"""Figures of notebook 03's 2-D trajectory optimisation (a
:class:`~labkit.trajopt.PlanarProblem`) and its explorer. Every ``plot_*`` function returns its
matplotlib Figure (drawn into ``figure`` when one is given, else a new pyplot figure), so a
test can read back what it drew.

* :func:`plot_planar` — a :class:`~labkit.trajopt.PlanarProblem`: discs with their safety ring,
  initial guesses dashed, optimised paths solid (cost in the legend), start and goal;
  segments that cut a disc between two knots in red (the constraints hold at the knots only);
* :func:`solve_planar` — a solver from several guesses, keeping the ones where IPOPT stopped
  without a solution (:class:`PlanarSolutions`);
* :func:`planar_explorer` — :func:`plot_planar_setting` under sliders for the radius ``r``, the
  safety distance ``δ``, the knots ``N`` and a toggle for the side of the initial guess; one
  static figure where no Jupyter front end draws widgets (see :mod:`labkit.viz.widgets`).

The polynomial trajectories' figures are in :mod:`labkit.trajopt.views.trajectories`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from labkit.trajopt import PlanarProblem
from labkit.trajopt.views.trajectories import _figure
from labkit.viz.widgets import live_frontend

__all__ = [
    "PlanarSolutions",
    "planar_explorer",
    "plot_planar",
    "plot_planar_setting",
    "solve_planar",
]

#: ``solve(problem, initial)`` returns the optimised points (N + 1, 2)
PlanarSolver = Callable[[PlanarProblem, np.ndarray], np.ndarray]
#: ``problem_factory(radius=..., safety=..., knots=...)`` returns a PlanarProblem
ProblemFactory = Callable[..., PlanarProblem]


def _cuts(problem: PlanarProblem, points: np.ndarray) -> np.ndarray:
    """(N,) whether segment ``P_{n-1} → P_n`` passes inside a disc (radius r, not r + δ)."""
    a, b = points[:-1], points[1:]
    cut = np.zeros(len(a), dtype=bool)
    for disc in problem.discs:
        c = np.asarray(disc.centre)
        d = b - a
        s = np.clip(np.einsum("ij,ij->i", c - a, d) / np.maximum((d * d).sum(axis=1), 1e-300), 0, 1)
        cut |= np.linalg.norm(a + s[:, None] * d - c, axis=1) < disc.radius
    return cut


def _path(problem: PlanarProblem, points, what: str) -> np.ndarray:
    array = np.asarray(points, dtype=float)
    if array.shape != (problem.knots + 1, 2) or not np.all(np.isfinite(array)):
        raise ValueError(
            f"{what} must be ({problem.knots + 1}, 2) finite points P_0 … P_N, got shape "
            f"{array.shape}"
        )
    return array


def _draw_problem(ax, problem: PlanarProblem) -> None:
    for index, disc in enumerate(problem.discs):
        ax.add_patch(Circle(disc.centre, disc.radius, facecolor="0.45", edgecolor="0.2"))
        ring = Circle(
            disc.centre,
            disc.radius + problem.safety,
            fill=False,
            edgecolor="0.35",
            ls="--",
            lw=0.8,
            label="safety distance δ" if index == 0 else None,
        )
        ax.add_patch(ring)
    ax.plot(*problem.start, "o", color="tab:green", markersize=9, label="start", zorder=5)
    ax.plot(*problem.goal, "*", color="tab:red", markersize=13, label="goal", zorder=5)


def plot_planar(
    problem: PlanarProblem,
    paths: Mapping[str, np.ndarray],
    guesses: Mapping[str, np.ndarray] | None = None,
    ax=None,
    figure: Figure | None = None,
) -> Figure:
    """The 2-D problem: discs (grey) with their safety ring ``r + δ`` (dashed), the initial
    ``guesses`` dashed and the optimised ``paths`` solid with their knots, both (N + 1, 2) and
    labelled — a guess with a path's label gets its colour — the start (green) and the goal
    (red star). The legend gives each path's cost ``Σ‖P_n − P_{n−1}‖²`` and length. A segment
    that passes inside a disc between two knots (the constraints hold at the knots only) is
    redrawn red. Draws into ``ax`` when given (its figure is returned)."""
    guesses = dict(guesses or {})
    checked = {
        (what, label): _path(problem, points, f"{what} {label!r}")
        for what, group in (("path", paths), ("guess", guesses))
        for label, points in group.items()
    }
    fresh = ax is None
    if fresh:
        figure = _figure(figure, (8, 4.2))
        ax = figure.add_subplot()
    figure = ax.figure
    _draw_problem(ax, problem)
    colours = {label: f"C{k}" for k, label in enumerate(dict.fromkeys([*paths, *guesses]))}
    for label in guesses:
        points = checked["guess", label]
        ax.plot(*points.T, "--", color=colours[label], lw=1.0, alpha=0.8, label=f"{label}: guess")
    cut_labelled = False
    for label in paths:
        points = checked["path", label]
        text = f"{label}: cost {problem.cost(points):.3f}, length {problem.length(points):.2f}"
        ax.plot(*points.T, "o-", color=colours[label], lw=2.0, markersize=3, label=text)
        for n in np.flatnonzero(_cuts(problem, points)):
            ax.plot(
                *points[n : n + 2].T,
                color="tab:red",
                lw=3.0,
                label=None if cut_labelled else "segment inside a disc",
            )
            cut_labelled = True
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    step = "" if problem.max_step is None else f", step ≤ {problem.max_step:g}"
    ax.set_title(
        f"{len(problem.discs)} disc{'s' if len(problem.discs) != 1 else ''}, "
        f"δ = {problem.safety:g}, N = {problem.knots}{step}",
        fontsize=10,
    )
    if fresh:
        figure.tight_layout()
    return figure


@dataclass(frozen=True)
class PlanarSolutions:
    """What :func:`solve_planar` got: the optimised points (N + 1, 2) of every guess whose
    solve converged, and for the others the solver's message (IPOPT's return status)."""

    problem: PlanarProblem
    paths: dict[str, np.ndarray]
    failures: dict[str, str]

    def __str__(self) -> str:
        lines = []
        for label, points in self.paths.items():
            broken = self.problem.violations(points)
            state = f", {len(broken)} constraints broken" if broken else ""
            lines.append(
                f"{label:>10s}: cost {self.problem.cost(points):.4f}, length "
                f"{self.problem.length(points):.3f}{state}"
            )
        lines += [f"{label:>10s}: no solution — {text}" for label, text in self.failures.items()]
        return "\n".join(lines)


def _solver_message(error: RuntimeError) -> str:
    found = re.search(r"return_status is '(\w+)'", str(error))
    return f"IPOPT stopped: {found.group(1)}" if found else str(error).strip().splitlines()[-1]


def solve_planar(
    solve: PlanarSolver, problem: PlanarProblem, guesses: Mapping[str, np.ndarray]
) -> PlanarSolutions:
    """``solve(problem, guess)`` from each labelled guess (N + 1, 2). A solve that raises
    RuntimeError — how CasADi's ``Opti.solve`` reports that IPOPT did not converge, e.g.
    ``Infeasible_Problem_Detected``: the problem is *locally* infeasible around that guess — is
    kept as a failure with the solver's message; any other error propagates."""
    paths, failures = {}, {}
    for label, guess in guesses.items():
        start = _path(problem, guess, f"guess {label!r}")
        try:
            points = solve(problem, start.copy())
        except RuntimeError as error:
            failures[label] = _solver_message(error)
            continue
        paths[label] = _path(problem, points, f"solve's result from the guess {label!r}")
    return PlanarSolutions(problem, paths, failures)


def plot_planar_setting(
    problem_factory: ProblemFactory,
    solve: PlanarSolver,
    radius: float,
    safety: float,
    knots: int,
    side: int,
    figure: Figure | None = None,
) -> Figure:
    """``problem_factory(radius=, safety=, knots=)``, solved by ``solve`` from
    ``detour_guess(side)`` (+1 left, −1 right of the direction of travel) through
    :func:`solve_planar`, drawn by :func:`plot_planar` with the guess and the solution; the
    constraints it breaks (1e-6), or why the solver stopped, are appended to the title."""
    problem = problem_factory(radius=float(radius), safety=float(safety), knots=int(knots))
    name = "left" if side == 1 else "right"
    guesses = {name: problem.detour_guess(int(side))}
    result = solve_planar(solve, problem, guesses)
    figure = plot_planar(problem, result.paths, guesses, figure=figure)
    ax = figure.axes[0]
    broken = [text for points in result.paths.values() for text in problem.violations(points)]
    if broken:
        ax.set_title(f"{ax.get_title()}\n{len(broken)} broken: {broken[0]}", fontsize=8)
    for text in result.failures.values():
        ax.set_title(f"{ax.get_title()}\nno solution: {text}", fontsize=8)
    return figure


def planar_explorer(
    problem_factory: ProblemFactory,
    solve: PlanarSolver,
    radius: tuple[float, float, float] = (0.3, 1.5, 1.0),
    safety: tuple[float, float, float] = (0.0, 0.4, 0.1),
    knots: tuple[int, int, int] = (3, 60, 20),
    side: int = 1,
) -> None:
    """:func:`plot_planar_setting` under sliders: ``radius``, ``safety`` and ``knots`` are
    ``(minimum, maximum, start)``, and a toggle picks the side of the initial guess (``side``
    first); redrawn when a control is let go. Unattended (nbconvert, nbmake) it draws the start
    values once (:mod:`labkit.viz.widgets`)."""
    for name, control in (("radius", radius), ("safety", safety), ("knots", knots)):
        if len(control) != 3 or not control[0] <= control[2] <= control[1]:
            raise ValueError(
                f"{name} must be (minimum, maximum, start) with minimum <= start <= maximum, "
                f"got {control!r}"
            )
    if side not in (1, -1):
        raise ValueError(f"side must be +1 (left) or -1 (right), got {side!r}")

    def draw(radius: float, safety: float, knots: int, side: int) -> None:
        import matplotlib.pyplot as plt

        plot_planar_setting(problem_factory, solve, radius, safety, knots, side)
        plt.show()

    if not live_frontend():
        draw(radius[2], safety[2], knots[2], side)
        return
    import ipywidgets as widgets

    def slider(control, kind=widgets.FloatSlider, **extra):
        low, high, start = control
        return kind(value=start, min=low, max=high, continuous_update=False, **extra)

    widgets.interact(
        draw,
        radius=slider(radius, step=0.05, description="r"),
        safety=slider(safety, step=0.02, description="δ"),
        knots=slider(knots, widgets.IntSlider, description="N"),
        side=widgets.ToggleButtons(
            options=[("left", 1), ("right", -1)], value=side, description="guess"
        ),
    )
