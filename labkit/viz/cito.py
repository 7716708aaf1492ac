"""Pictures of notebook 06's optimiser: what a plan does, against time.

* :func:`gait_diagram` — the contact schedule: one row per foot, a bar over each interval in
  which the foot carries load (the discovered gait);
* :func:`plot_forces` — each foot's normal force f^N (N) per interval, as steps;
* :func:`plot_motion` — the CoM (x, y, z) and the feet's heights against time;
* :func:`plan_figure` — the three above, stacked, for one plan;
* :func:`top_view` — the CoM's path and the footholds seen from above, with the task's
  obstacles and block;
* :func:`spline_figure` — the CoM and one foot's normal force against cubic least-squares
  splines of a few pieces: why splines suit the smooth CoM and not the forces, which jump.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from scipy.interpolate import make_lsq_spline

from labkit.cito.plan import LEGS, Plan
from labkit.cito.task import BODY_CLEARANCE, Task
from labkit.validation import whole

__all__ = ["gait_diagram", "plan_figure", "plot_forces", "plot_motion", "spline_figure", "top_view"]


def _check(plan) -> Plan:
    if not isinstance(plan, Plan):
        raise TypeError(f"plan must be a labkit.cito.Plan, got {type(plan).__name__}")
    return plan


def gait_diagram(plan: Plan, ax: Axes | None = None, threshold: float = 5.0) -> Axes:
    """Bars where foot i carries more than ``threshold`` N over [k dt, (k + 1) dt]; the
    top row is LF, then RF, LH, RH (the plan's order)."""
    plan = _check(plan)
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 1.8))
    contacts = plan.contacts(threshold)
    for row in range(len(LEGS)):
        spans = [(k * plan.dt, plan.dt) for k in np.flatnonzero(contacts[:, row])]
        ax.broken_barh(spans, (len(LEGS) - 1 - row - 0.4, 0.8), color=f"C{row}")
    ax.set_yticks(range(len(LEGS)), list(reversed(LEGS)))
    ax.set_xlim(0.0, plan.duration)
    ax.set_xlabel("time (s)")
    ax.set_title(f"contact schedule (f^N > {threshold:g} N)")
    return ax


def plot_forces(plan: Plan, ax: Axes | None = None) -> Axes:
    """f_i^N(k) (N) as steps over the intervals, one line per foot, and the weight shared by
    four feet for scale."""
    plan = _check(plan)
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 2.5))
    edges = plan.times
    for i, leg in enumerate(LEGS):
        normal = plan.forces[:, i, 2]
        ax.stairs(normal, edges, label=leg, color=f"C{i}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("normal force (N)")
    ax.legend(ncol=4, fontsize="small")
    return ax


def plot_motion(plan: Plan, axes=None):
    """Two panels: the CoM's x, y, z (m), and each foot's height (m) against time."""
    plan = _check(plan)
    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 2.8))
    left, right = axes
    for j, name in enumerate("xyz"):
        left.plot(plan.times, plan.com[:, j], marker=".", label=f"c_{name}")
    left.set_xlabel("time (s)")
    left.set_ylabel("CoM (m)")
    left.legend(fontsize="small")
    for i, leg in enumerate(LEGS):
        right.plot(plan.times, plan.feet[:, i, 2], marker=".", label=leg, color=f"C{i}")
    right.set_xlabel("time (s)")
    right.set_ylabel("foot height (m)")
    right.legend(ncol=2, fontsize="small")
    return axes


def plan_figure(plan: Plan, title: str = "", threshold: float = 5.0):
    """A figure with :func:`gait_diagram`, :func:`plot_forces` and :func:`plot_motion`."""
    plan = _check(plan)
    figure = plt.figure(figsize=(10, 7), layout="constrained")
    grid = figure.add_gridspec(3, 2, height_ratios=[1.0, 1.4, 1.4])
    gait_diagram(plan, figure.add_subplot(grid[0, :]), threshold)
    plot_forces(plan, figure.add_subplot(grid[1, :]))
    plot_motion(plan, (figure.add_subplot(grid[2, 0]), figure.add_subplot(grid[2, 1])))
    if title:
        figure.suptitle(title)
    return figure


def top_view(plan: Plan, task: Task | None = None, ax: Axes | None = None, threshold: float = 5.0):
    """The plan from above: the CoM's path (a line, an arrow for the heading every few knots)
    and every foothold — a foot's position at the end of an interval in which it carries more
    than ``threshold`` N — as dots in the leg's colour; with ``task``, its obstacles (the
    cylinder, and dashed the distance the CoM keeps) and its block's edge."""
    plan = _check(plan)
    if task is not None and not isinstance(task, Task):
        raise TypeError(f"task must be a labkit.cito.Task or None, got {type(task).__name__}")
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(plan.com[:, 0], plan.com[:, 1], color="k", lw=1.5, label="CoM")
    every = max(1, plan.knots // 10)
    yaw = plan.euler[::every, 0]
    ax.quiver(plan.com[::every, 0], plan.com[::every, 1], np.cos(yaw), np.sin(yaw),
              angles="xy", scale=25, width=0.004, color="k")  # fmt: skip
    loaded = plan.contacts(threshold)
    for i, leg in enumerate(LEGS):
        held = plan.feet[1:, i][loaded[:, i]]
        ax.plot(held[:, 0], held[:, 1], "o", ms=4, color=f"C{i}", label=leg)
    if task is not None:
        for x, y, radius in task.obstacles:
            ax.add_patch(plt.Circle((x, y), radius, color="0.5"))
            ax.add_patch(plt.Circle((x, y), radius + BODY_CLEARANCE, fill=False, ls="--",
                                    color="0.5"))  # fmt: skip
        block = task.terrain.block
        if block is not None:
            ax.axvspan(block[0], block[1], color="0.85", zorder=0, label="block")
    points = np.concatenate([plan.com[:, :2], plan.feet[:, :, :2].reshape(-1, 2)])
    ax.set_xlim(points[:, 0].min() - 0.2, points[:, 0].max() + 0.2)
    ax.set_ylim(points[:, 1].min() - 0.2, points[:, 1].max() + 0.2)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(ncol=3, fontsize="small", loc="best")
    return ax


def _lsq_spline(times: np.ndarray, values: np.ndarray, pieces: int):
    """The cubic least-squares spline of ``pieces`` equal pieces through (times, values)."""
    inner = np.linspace(times[0], times[-1], pieces + 1)
    knots = np.concatenate([[times[0]] * 3, inner, [times[-1]] * 3])
    return make_lsq_spline(times, values, knots, k=3)


def spline_figure(plan: Plan, pieces: int = 6, foot: int = 0):
    """Two panels: the CoM's x and z (m) at the knots with a cubic least-squares spline of
    ``pieces`` equal pieces (``pieces + 3`` numbers per coordinate), and foot ``foot``'s normal
    force f^N (N, per interval) with the same kind of spline through the intervals' middles.
    The titles give each fit's worst error at the knots."""
    plan = _check(plan)
    pieces = whole(pieces, "pieces")
    if plan.knots < pieces + 3:
        raise ValueError(f"a plan of {plan.knots} intervals fits at most {plan.knots - 3} pieces")
    if foot not in range(len(LEGS)):
        raise ValueError(f"foot must be 0 … 3 ({', '.join(LEGS)}), got {foot!r}")
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3), layout="constrained")
    times, fine = plan.times, np.linspace(plan.times[0], plan.times[-1], 400)
    worst = 0.0
    for j, name in ((0, "x"), (2, "z")):
        spline = _lsq_spline(times, plan.com[:, j], pieces)
        worst = max(worst, float(np.abs(spline(times) - plan.com[:, j]).max()))
        left.plot(times, plan.com[:, j], "o", color=f"C{j}", label=f"c_{name}, knots")
        left.plot(fine, spline(fine), "--", color=f"C{j}", label=f"c_{name}, spline")
    left.set(xlabel="time (s)", ylabel="CoM (m)")
    left.set_title(f"CoM: {pieces + 3} numbers a coordinate, worst {1000 * worst:.0f} mm")
    left.legend(fontsize="small", ncol=2)
    middles = (times[:-1] + times[1:]) / 2
    normal = plan.forces[:, foot, 2]
    spline = _lsq_spline(middles, normal, pieces)
    right.stairs(normal, times, color="C3", label=f"{LEGS[foot]} f^N, plan")
    right.plot(fine, spline(fine), "--", color="k", label="spline")
    right.axhline(0.0, color="0.6", lw=0.8)
    right.set(xlabel="time (s)", ylabel="normal force (N)")
    worst = float(np.abs(spline(middles) - normal).max())
    right.set_title(f"{LEGS[foot]}'s force: worst {worst:.0f} N, and pulls where it is < 0")
    right.legend(fontsize="small")
    return figure
