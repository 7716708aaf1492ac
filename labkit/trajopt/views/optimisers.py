"""Figures and tables of notebook 03's Franka optimisers: what each trajectory does against the
grader's re-check, side by side.

* :class:`OptimiserRun` — one optimiser's trajectory on a
  :class:`~labkit.trajopt.TrajectoryProblem`: its knots, its solve time, what
  :func:`~labkit.trajopt.verify_trajectory` (the grader's re-check) found, and its
  :class:`~labkit.trajopt.TrajectoryReport` (length, jerk, peak torque, clearance);
* :class:`Comparison` and :func:`compare` — several runs of one problem as a table;
* :func:`plot_joint_trajectories` — every joint against time, runs overlaid, the joint limits
  dashed;
* :func:`plot_limit_usage` — ``|q̇| / limit``, ``|τ| / limit`` and ``|τ̇| / limit`` of one
  trajectory at every knot, joint by joint (the limit at 1);
* :func:`plot_objectives` — objective (or merit) against iteration for labelled histories;
* :func:`run_videos` — a video of each trajectory of a problem in real time, by its label,
  for :func:`labkit.viz.media.show_videos` to show side by side under the labels;
* :func:`side_by_side` — the same videos joined into one, left to right (for a file).

Every ``plot_*`` function returns its matplotlib Figure (drawn into ``figure`` when one is
given, else a new pyplot figure).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from labkit.trajopt import (
    TrajectoryProblem,
    TrajectoryReport,
    finite_differences,
    interval_velocities,
    trajectory_report,
    verify_trajectory,
)

__all__ = [
    "Comparison",
    "OptimiserRun",
    "compare",
    "plot_joint_trajectories",
    "plot_limit_usage",
    "plot_objectives",
    "run_videos",
    "side_by_side",
    "timed",
]


def _figure(figure: Figure | None, figsize: tuple[float, float]) -> Figure:
    if figure is not None:
        figure.clear()
        return figure
    import matplotlib.pyplot as plt

    return plt.figure(figsize=figsize)


@dataclass(frozen=True, eq=False)
class OptimiserRun:
    """One trajectory of ``problem`` and what the grader's re-check says of it.

    ``positions`` (knots + 1, 7); ``seconds`` the solve time (NaN if not measured);
    ``problems`` the messages of :func:`~labkit.trajopt.verify_trajectory` (empty: valid);
    ``report`` its :class:`~labkit.trajopt.TrajectoryReport`.
    """

    name: str
    problem: TrajectoryProblem
    positions: np.ndarray
    seconds: float
    problems: tuple[str, ...]
    report: TrajectoryReport

    @classmethod
    def of(
        cls, name: str, problem: TrajectoryProblem, positions, seconds: float = float("nan")
    ) -> OptimiserRun:
        """Verify and report ``positions`` (checked against ``problem.shape``)."""
        knots = problem.check_positions(positions, f"{name}'s positions")
        knots.setflags(write=False)
        return cls(
            name=str(name),
            problem=problem,
            positions=knots,
            seconds=float(seconds),
            problems=tuple(verify_trajectory(problem, knots)),
            report=trajectory_report(problem, knots),
        )

    @property
    def valid(self) -> bool:
        """Whether the grader's re-check found nothing."""
        return not self.problems


def timed(function: Callable, *args, **kwargs) -> tuple[object, float]:
    """``function(*args, **kwargs)`` and the seconds it took (``time.perf_counter``)."""
    started = time.perf_counter()
    result = function(*args, **kwargs)
    return result, time.perf_counter() - started


_COLUMNS = (
    # widths count characters: "τ̇" is two (a combining dot), so its column is one wider
    ("valid", 6),
    ("time (s)", 9),
    ("length (rad)", 13),
    ("jerk (rad²/s⁵)", 15),
    ("peak |τ|/limit", 15),
    ("peak |τ̇|/limit", 16),
    ("clearance (mm)", 15),
)


@dataclass(frozen=True)
class Comparison:
    """Several :class:`OptimiserRun` of one problem; ``str()`` is the comparison table, and
    the first problem the re-check found is listed under it for every invalid run."""

    runs: tuple[OptimiserRun, ...]

    def __getitem__(self, name: str) -> OptimiserRun:
        for run in self.runs:
            if run.name == name:
                return run
        raise KeyError(f"no run named {name!r}; runs: {', '.join(r.name for r in self.runs)}")

    def __str__(self) -> str:
        width = max([len(run.name) for run in self.runs] + [9])
        header = f"{'optimiser':<{width}s}" + "".join(f"{c:>{w}s}" for c, w in _COLUMNS)
        lines = [header, "-" * len(header)]
        for run in self.runs:
            r = run.report
            values = (
                "yes" if run.valid else "no",
                "–" if np.isnan(run.seconds) else f"{run.seconds:.2f}",
                f"{r.path_length:.2f}",
                f"{r.jerk:.3g}",
                f"{r.peak_torque_ratio:.2f}",
                f"{r.peak_torque_rate_ratio:.2f}",
                f"{1000 * r.min_clearance:.1f}",
            )
            lines.append(
                f"{run.name:<{width}s}"
                + "".join(f"{v:>{w}s}" for v, (_, w) in zip(values, _COLUMNS, strict=True))
            )
        for run in self.runs:
            if run.problems:
                more = f" (and {len(run.problems) - 1} more)" if len(run.problems) > 1 else ""
                lines.append(f"{run.name}: {run.problems[0]}{more}")
        return "\n".join(lines)


def compare(
    problem: TrajectoryProblem,
    trajectories: Mapping[str, np.ndarray | tuple[np.ndarray, float]],
) -> Comparison:
    """A :class:`Comparison` of labelled trajectories of ``problem``: each value is the knots
    (knots + 1, 7) or ``(knots, seconds)``."""
    runs = []
    for name, value in trajectories.items():
        positions, seconds = value if isinstance(value, tuple) else (value, float("nan"))
        runs.append(OptimiserRun.of(name, problem, positions, seconds))
    return Comparison(tuple(runs))


def _runs(problem: TrajectoryProblem, runs) -> dict[str, np.ndarray]:
    if isinstance(runs, Comparison):
        return {run.name: run.positions for run in runs.runs}
    return {name: problem.check_positions(q, f"{name}'s positions") for name, q in runs.items()}


def plot_joint_trajectories(
    problem: TrajectoryProblem,
    runs: Comparison | Mapping[str, np.ndarray],
    figure: Figure | None = None,
) -> Figure:
    """Each of the 7 joints against time, one line per run (knots marked), the joint
    limits dashed when they come within the plotted range."""
    runs = _runs(problem, runs)
    figure = _figure(figure, (11, 5.5))
    axes = figure.subplots(2, 4, sharex=True).ravel()
    times = problem.times
    for j in range(7):
        ax = axes[j]
        for name, positions in runs.items():
            ax.plot(times, positions[:, j], marker=".", markersize=3, label=name)
        low, high = ax.get_ylim()
        for limit in (problem.lower[j], problem.upper[j]):
            if low - 0.2 <= limit <= high + 0.2:
                ax.axhline(limit, color="k", linestyle="--", linewidth=0.8)
        ax.set_title(problem.arm.joint_names[j], fontsize=9)
        ax.set_ylabel("rad", fontsize=8)
    axes[7].axis("off")
    handles, labels = axes[0].get_legend_handles_labels()
    axes[7].legend(handles, labels, loc="center")
    axes[3].xaxis.set_tick_params(labelbottom=True)  # the bottom of its column: 7 is the legend
    for ax in axes[3:7]:
        ax.set_xlabel("t (s)")
    figure.suptitle(f"{problem.name}: joint trajectories ({problem.knots} intervals)")
    figure.tight_layout()
    return figure


def plot_limit_usage(problem: TrajectoryProblem, positions, figure: Figure | None = None) -> Figure:
    """``|v_k| / v_max`` on the intervals, ``|τ_k| / τ_max`` at the knots (torques by
    ``mj_inverse``, the grader's) and ``|τ̇_k| / τ̇_max``, every joint; 1 is the limit."""
    knots = problem.check_positions(positions)
    dt = problem.dt
    velocities, accelerations = finite_differences(knots, dt)
    torques = problem.arm.inverse_dynamics_batch(knots, velocities, accelerations)
    series = (
        (
            "velocity",
            problem.times[:-1] + dt / 2,
            interval_velocities(knots, dt),
            problem.velocity_limits,
        ),
        ("torque", problem.times, torques, problem.torque_limits),
        (
            "torque rate",
            problem.times[:-1] + dt / 2,
            np.diff(torques, axis=0) / dt,
            problem.torque_rate_limits,
        ),
    )
    figure = _figure(figure, (11, 3))
    axes = figure.subplots(1, 3, sharey=True)
    for ax, (what, times, values, limits) in zip(axes, series, strict=True):
        for j in range(7):
            ax.plot(times, np.abs(values[:, j]) / limits[j], label=f"q[{j}]")
        ax.axhline(1.0, color="k", linestyle="--", linewidth=0.8)
        ax.set_title(f"|{what}| / limit")
        ax.set_xlabel("t (s)")
    axes[0].legend(fontsize=7, ncol=2)
    figure.tight_layout()
    return figure


def plot_objectives(
    histories: Mapping[str, Sequence[float]],
    ylabel: str = "objective",
    figure: Figure | None = None,
) -> Figure:
    """Each labelled history (one value per iteration, the first at the initial guess)
    against the iteration, on a log scale when every value is positive."""
    figure = _figure(figure, (5.5, 3.2))
    ax = figure.subplots()
    positive = True
    for name, values in histories.items():
        values = np.asarray(values, dtype=float)
        positive &= bool(np.all(values > 0))
        ax.plot(np.arange(len(values)), values, marker=".", label=name)
    if positive:
        ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel(ylabel)
    ax.legend()
    figure.tight_layout()
    return figure


def run_videos(
    problem: TrajectoryProblem,
    runs: Comparison | Mapping[str, np.ndarray],
    fps: float = 20,
    camera: str | None = "front",
    width: int = 240,
    height: int = 180,
) -> dict[str, np.ndarray]:
    """Frames (T, height, width, 3) of every run by its label, in the order given, each
    played in real time (``dt`` between knots) with the hand's path traced."""
    from labkit.viz.render import render_trajectory

    return {
        label: render_trajectory(
            problem.arm,
            positions,
            dt=problem.dt,
            fps=fps,
            camera=camera,
            width=width,
            height=height,
            trace_site="ee",
        )
        for label, positions in _runs(problem, runs).items()
    }


def side_by_side(
    problem: TrajectoryProblem,
    runs: Comparison | Mapping[str, np.ndarray],
    fps: float = 20,
    camera: str | None = "front",
    width: int = 240,
    height: int = 180,
) -> np.ndarray:
    """Frames (T, height, width · runs, 3): the :func:`run_videos` joined left to right in
    the order given, without their labels (to show them captioned, pass
    :func:`run_videos` to :func:`labkit.viz.media.show_videos`)."""
    videos = run_videos(problem, runs, fps, camera, width, height)
    return np.concatenate(list(videos.values()), axis=2)
