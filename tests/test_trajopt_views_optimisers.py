"""The Franka optimisers' comparison table and figures (labkit.trajopt.views.optimisers)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from matplotlib.figure import Figure

from labkit.trajopt import trajectory_problem, verify_trajectory, warm_start
from labkit.trajopt.views import optimisers


@pytest.fixture(scope="module")
def problem():
    return trajectory_problem("table_clutter")


@pytest.fixture(scope="module")
def runs(problem):
    warm = warm_start("table_clutter")
    return optimisers.compare(
        problem, {"straight": problem.straight_line(warm[-1]), "warm": (warm, 0.5)}
    )


def test_compare_reports_the_graders_verdict(problem, runs):
    straight, warm = runs["straight"], runs["warm"]
    assert straight.problems == tuple(verify_trajectory(problem, straight.positions))
    assert not straight.valid and "collision" in straight.problems[0]
    assert warm.valid and warm.seconds == 0.5 and np.isnan(straight.seconds)
    table = str(runs).splitlines()
    assert table[2].split()[:3] == ["straight", "no", "–"]
    assert table[3].split()[:3] == ["warm", "yes", "0.50"]
    assert table[-1].startswith("straight: collision")  # the first problem of each invalid run
    assert f"{1000 * straight.report.min_clearance:.1f}" in table[2]
    with pytest.raises(KeyError, match="runs: straight, warm"):
        runs["chomp"]


def test_compare_rejects_a_wrong_shape(problem):
    with pytest.raises(ValueError, match=r"x's positions must have shape \(51, 7\)"):
        optimisers.compare(problem, {"x": np.zeros((50, 7))})


def test_figures_draw_every_joint_and_limit(problem, runs):
    figure = optimisers.plot_joint_trajectories(problem, runs)
    assert isinstance(figure, Figure)
    joints = [ax for ax in figure.axes if ax.lines]
    assert len(joints) == 7
    assert all(len([line for line in ax.lines if line.get_marker() == "."]) == 2 for ax in joints)
    usage = optimisers.plot_limit_usage(problem, runs["warm"].positions)
    torque = usage.axes[1]
    ratios = np.max([np.max(line.get_ydata()) for line in torque.lines[:7]])
    assert ratios == pytest.approx(runs["warm"].report.peak_torque_ratio)
    history = optimisers.plot_objectives({"a": [3.0, 2.0, 1.0]})
    assert history.axes[0].get_yscale() == "log"


def test_run_videos_are_the_side_by_side_panels_by_label(problem, runs):
    videos = optimisers.run_videos(problem, runs, fps=5, width=64, height=48)
    assert list(videos) == [run.name for run in runs.runs]  # the captions, in order
    joined = optimisers.side_by_side(problem, runs, fps=5, width=64, height=48)
    assert np.array_equal(np.concatenate(list(videos.values()), axis=2), joined)


def test_side_by_side_puts_runs_left_to_right(problem, runs):
    frames = optimisers.side_by_side(problem, runs, fps=5, width=64, height=48)
    # 3 s at 5 frames a second, both trajectories, one beside the other
    assert frames.shape == (16, 48, 128, 3) and frames.dtype == np.uint8
    assert not np.array_equal(frames[-1, :, :64], frames[-1, :, 64:])
