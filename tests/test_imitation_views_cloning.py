"""labkit.imitation.views.cloning and labkit.imitation.views.drawing.reaching_poses: the pictures of behaviour
cloning, DAgger and the correspondence problem. Small frames keep it fast on one core."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import labkit  # noqa: E402
from labkit.imitation.dagger import CompoundingError, DataEfficiency  # noqa: E402
from labkit.imitation.reaching import ReachingTask, rollout  # noqa: E402
from labkit.imitation.views import cloning, drawing  # noqa: E402


def test_the_plots_draw_both_curves():
    drift = CompoundingError(np.linspace(0.5, 0.6, 60), np.linspace(0.5, 0.1, 60), 4)
    ax = cloning.plot_compounding_error(drift, Figure().add_subplot())
    assert len(ax.lines) == 2 and np.allclose(ax.lines[0].get_ydata(), drift.own)
    result = DataEfficiency(np.array([10, 15]), np.array([0.4, 0.5]), np.array([0.4, 0.8]), 40)
    ax = cloning.plot_data_efficiency(result, Figure().add_subplot())
    assert np.allclose(ax.lines[1].get_ydata(), [40, 80])  # percent
    with pytest.raises(TypeError, match="DataEfficiency"):
        cloning.plot_data_efficiency(drift)


def test_reaching_video_puts_the_runs_side_by_side():
    task = ReachingTask(horizon=6)
    q0, goal = task.sample(np.random.default_rng(0))
    runs = {
        "expert": rollout(task, task.expert_policy, q0, goal),
        "still": rollout(task, lambda o: np.zeros(7), q0, goal),
    }
    frames = cloning.reaching_video(task, runs, fps=20, width=80, height=60)
    assert frames.shape == (7, 60, 160, 3) and frames.dtype == np.uint8
    # the still arm's half does not change; the expert's does
    assert np.array_equal(frames[0, :, 80:], frames[-1, :, 80:])
    assert not np.array_equal(frames[0, :, :80], frames[-1, :, :80])
    with pytest.raises(TypeError, match="Rollout"):
        cloning.reaching_video(task, {"q": q0})
    # the same panels, one video per label, for media.show_videos to caption
    videos = cloning.reaching_videos(task, runs, fps=20, width=80, height=60)
    assert list(videos) == ["expert", "still"]
    assert np.array_equal(np.concatenate(list(videos.values()), axis=2), frames)


def test_reaching_poses_marks_each_target():
    arm = labkit.load_arm("table")
    qs = np.array([arm.home, arm.home])
    targets = np.array([arm.fk(arm.home)[0], [1.5, 0.0, 0.5]])
    image = drawing.reaching_poses(arm, qs, targets, width=80, height=60)
    assert image.shape == (60, 160, 3)
    # the same pose; only the far target (its ball and the line to it) differ
    assert not np.array_equal(image[:, :80], image[:, 80:])
    with pytest.raises(ValueError, match=r"configurations must be \(k, 7\)"):
        drawing.reaching_poses(arm, qs, targets[:1])
