"""Figures of notebook 02: potentials, 2-D fields and descents, and closed-loop runs of the Franka.

Every function returns its Axes (or an array of them) and creates a figure only when none is
passed. The ones that take ``pf`` call the potential-field exercises through it (the module
``labkit.exercise("potential_fields")`` returns, or anything with the same functions), so a
figure always shows the student's own potentials:

* :func:`plot_potential_profiles` — the attractive and repulsive potentials and forces along a
  line (exercise 1);
* :func:`potential_2d`, :func:`plot_field_2d` — the total potential of a 2-D world and its
  field with descents on it (exercise 2);
* :func:`explore_gains` — the same under sliders for the gains (one static figure unattended);
* :func:`plot_distance_to_goal` — descents' distance to the goal per iteration (oscillation);
* :func:`plot_traces`, :func:`plot_unicycle` — paths of the planar closed loops of
  :mod:`labkit.reactive.planar`;
* :func:`plot_runs`, :func:`plot_box`, :func:`plot_dodge` — closed-loop runs of the Franka
  (:class:`labkit.reactive.ScenarioRun`): distance to the goal and clearance over time, the end
  effector inside a box, the clearance to a moving ball.

They need the ``lab`` extra: ``import labkit.reactive`` never imports them, a notebook
does (``from labkit.reactive import views``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes

from labkit.reactive import Run, ScenarioRun, UnicycleRun, clearance_along
from labkit.validation import whole
from labkit.viz.plot import plot_field, plot_world
from labkit.viz.widgets import sliders
from labkit.world2d import World2D

__all__ = [
    "explore_gains",
    "plot_box",
    "plot_distance_to_goal",
    "plot_dodge",
    "plot_field_2d",
    "plot_potential_profiles",
    "plot_runs",
    "plot_traces",
    "plot_unicycle",
    "potential_2d",
]


def _axes(count: int = 1, figsize=(6, 3), **kwargs):
    import matplotlib.pyplot as plt

    return plt.subplots(1, count, figsize=figsize, **kwargs)[1]


def _run(result: ScenarioRun | Run) -> Run:
    return result.run if isinstance(result, ScenarioRun) else result


def plot_potential_profiles(
    pf,
    gain: float = 1.0,
    threshold: float = 1.5,
    repulsive_gain: float = 0.1,
    influence: float = 1.0,
    axes: Sequence[Axes] | None = None,
) -> Sequence[Axes]:
    """Left: ``U_att`` and ``|F_att|`` against the distance ``d`` to the goal (conic beyond
    ``threshold``), with ``½ k d²`` dotted. Right: ``U_rep`` and ``F_rep · ∇D`` against the
    distance ``D`` to an obstacle, and the influence distance ``Q*`` dashed."""
    left, right = _axes(2, figsize=(10, 3.2)) if axes is None else axes
    d = np.linspace(0.0, 4.0, 200)
    goal = np.zeros(1)
    left.plot(
        d,
        [pf.attractive_potential([x], goal, gain, threshold) for x in d],
        label=f"U_att (conic beyond d* = {threshold:g})",
    )
    forces = [abs(pf.attractive_force([x], goal, gain, threshold)[0]) for x in d]
    left.plot(d, forces, label="|F_att|")
    left.plot(d, 0.5 * gain * d**2, ":", color="0.5", label="½ k d² (purely quadratic)")
    left.set(ylim=(0, 5), xlabel="distance to the goal d")
    left.legend(fontsize=8)
    D = np.linspace(0.05, 1.5, 200)
    right.plot(D, [pf.repulsive_potential(x, repulsive_gain, influence) for x in D], label="U_rep")
    pushes = [pf.repulsive_force(x, [1.0], repulsive_gain, influence)[0] for x in D]
    right.plot(D, pushes, label="F_rep · ∇D")
    right.axvline(influence, color="0.6", ls="--", label=f"Q* = {influence:g}")
    right.set(ylim=(0, 5), xlabel="distance to the obstacle D")
    right.legend(fontsize=8)
    return left, right


def potential_2d(
    pf,
    world: World2D,
    p,
    goal,
    attractive_gain: float = 1.0,
    threshold: float = 2.0,
    repulsive_gain: float = 1.0,
    influence: float = 1.0,
) -> float:
    """``U(p) = U_att(p) + Σ_O U_rep(D_O(p))``: the total potential of ``world`` at ``p`` (2,),
    from ``pf.attractive_potential`` and one ``pf.repulsive_potential`` per obstacle."""
    p = np.asarray(p, dtype=float)
    total = pf.attractive_potential(p, goal, attractive_gain, threshold)
    for obstacle in world.obstacles:
        distance = obstacle.distance_and_gradient(p[None])[0][0]
        total += pf.repulsive_potential(distance, repulsive_gain, influence)
    return float(total)


def plot_field_2d(
    pf,
    world: World2D,
    goal,
    paths: Sequence[np.ndarray] = (),
    n: int = 25,
    ax: Axes | None = None,
    **gains: float,
) -> Axes:
    """:func:`~labkit.viz.plot.plot_field` of the student's potential (:func:`potential_2d`)
    and field (``pf.field_2d``) with ``gains`` (``attractive_gain``, ``threshold``,
    ``repulsive_gain``, ``influence``), and ``paths`` drawn on it."""
    goal = np.asarray(goal, dtype=float)
    return plot_field(
        world,
        goal,
        potential=lambda p: potential_2d(pf, world, p, goal, **gains),
        force=lambda p: pf.field_2d(world, p, goal, **gains),
        paths=paths,
        n=n,
        ax=ax,
    )


def explore_gains(
    pf, world: World2D, goal, start, step: float = 0.05, n: int = 18, **gains: float
) -> None:
    """A descent from ``start`` on :func:`plot_field_2d` under sliders for the attractive gain,
    the repulsive gain and the influence distance ``Q*`` (redrawn when a slider is let go);
    ``gains`` are the others (``threshold``) and the sliders' start values. Unattended
    (nbconvert, nbmake) it draws the figure once with the start values
    (:func:`labkit.viz.widgets.sliders`)."""
    import matplotlib.pyplot as plt

    base = dict(attractive_gain=1.0, threshold=2.0, repulsive_gain=1.0, influence=1.0) | gains
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)

    def draw(attractive_gain: float, repulsive_gain: float, influence: float) -> None:
        chosen = base | dict(
            attractive_gain=attractive_gain, repulsive_gain=repulsive_gain, influence=influence
        )
        path = pf.descend_2d(world, start, goal, step=step, **chosen)
        plot_field_2d(pf, world, goal, paths=[path], n=n, **chosen)
        plt.show()

    sliders(
        draw,
        attractive_gain=(0.1, 5.0, base["attractive_gain"]),
        repulsive_gain=(0.0, 5.0, base["repulsive_gain"]),
        influence=(0.2, 3.0, base["influence"]),
    )


def plot_distance_to_goal(
    paths: Mapping[str, np.ndarray], goal, ax: Axes | None = None, log: bool = True
) -> Axes:
    """``‖p_k − goal‖`` against the iteration ``k`` for every labelled path (N, 2)."""
    ax = _axes() if ax is None else ax
    goal = np.asarray(goal, dtype=float)
    for label, path in paths.items():
        distance = np.linalg.norm(np.asarray(path, dtype=float) - goal, axis=1)
        (ax.semilogy if log else ax.plot)(distance, label=label)
    ax.set(xlabel="iteration k", ylabel="distance to the goal")
    ax.legend(fontsize=8)
    return ax


def plot_traces(
    world: World2D, goal, traces: Mapping[str, np.ndarray], axes: Sequence[Axes] | None = None
) -> Sequence[Axes]:
    """One panel per labelled path (T, 2) over ``world``, the goal as a star."""
    if axes is None:
        axes = np.atleast_1d(_axes(len(traces), figsize=(4.3 * len(traces), 4)))
    if len(axes) != len(traces):
        raise ValueError(f"need one axes per trace, got {len(axes)} for {len(traces)}")
    for ax, (title, trace) in zip(axes, traces.items(), strict=True):
        trace = np.asarray(trace, dtype=float)
        plot_world(world, ax=ax, show_query=False)
        ax.plot(trace[:, 0], trace[:, 1], color="tab:orange")
        ax.plot(*np.asarray(goal, dtype=float), "*", color="tab:red", markersize=12)
        ax.set_title(title)
    return axes


def plot_unicycle(
    world: World2D, goal, run: UnicycleRun, every: int = 60, ax: Axes | None = None
) -> Axes:
    """A unicycle run over ``world``: its path, and its heading every ``every`` steps."""
    every = whole(every, "every")
    ax = plot_world(world, ax=ax, show_query=False)
    states = run.states
    ax.plot(states[:, 0], states[:, 1], color="tab:orange")
    shown = states[::every]
    ax.quiver(*shown[:, :2].T, np.cos(shown[:, 2]), np.sin(shown[:, 2]), color="tab:blue", scale=25)
    ax.plot(*np.asarray(goal, dtype=float), "*", color="tab:red", markersize=12)
    ax.set_title("unicycle on the projected field")
    return ax


def plot_runs(
    results: Mapping[str, ScenarioRun | Run], cap: float = 0.2, ax: Axes | None = None
) -> Axes:
    """Distance to the goal (solid) and clearance to the obstacles (dashed, shown up to ``cap``
    metres) over time, for every labelled run."""
    ax = _axes(figsize=(7, 3.2)) if ax is None else ax
    for label, result in results.items():
        run = _run(result)
        (line,) = ax.plot(run.t, run.goal_error, label=f"{label}: distance to goal")
        ax.plot(
            run.t, np.minimum(run.clearance, cap), "--", color=line.get_color(), label="clearance"
        )
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(xlabel="t (s)", ylabel="m")
    ax.legend(fontsize=7, ncol=2)
    return ax


def plot_box(result: ScenarioRun | Run, lower, upper, ax: Axes | None = None) -> Axes:
    """The end effector's x, y and z over time, with the box faces dotted in the same colours."""
    ax = _axes() if ax is None else ax
    run = _run(result)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    for axis, name in enumerate("xyz"):
        (line,) = ax.plot(run.t, run.ee[:, axis], label=f"ee {name}")
        ax.axhline(upper[axis], color=line.get_color(), ls=":")
        ax.axhline(lower[axis], color=line.get_color(), ls=":")
    ax.set(xlabel="t (s)", ylabel="m", title="end effector and box faces (dotted)")
    ax.legend(fontsize=8)
    return ax


def plot_dodge(
    results: Mapping[str, ScenarioRun], obstacle: str = "moving_obstacle", axes=None
) -> Sequence[Axes]:
    """Top: the clearance (mm) between the arm and ``obstacle`` over time (negative: it hits
    the arm), from :func:`~labkit.reactive.loop.clearance_along`. Bottom: the end effector's
    distance from its goal (the hold position)."""
    if axes is None:
        import matplotlib.pyplot as plt

        axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)[1]
    top, bottom = axes
    for label, result in results.items():
        t, gap = clearance_along(result.arm, result.run, [obstacle])
        top.plot(t, gap * 1000, label=f"{label}: closest {gap.min() * 1000:.0f} mm")
        bottom.plot(result.run.t, result.run.goal_error, label=label)
    top.axhline(0, color="k", lw=0.8)
    top.set(ylim=(-60, 600), ylabel="clearance (mm)")
    top.set_title(f"clearance to {obstacle} (negative: it hits the arm)")
    top.legend(fontsize=8)
    bottom.set(xlabel="t (s)", ylabel="distance from hold (m)")
    return axes
