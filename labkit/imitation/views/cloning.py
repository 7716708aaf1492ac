"""Pictures of behaviour cloning and DAgger (notebook 04): drift, data efficiency, a video.

* :func:`plot_compounding_error` — a policy's action error along its own rollouts against
  along the expert's (:class:`~labkit.imitation.dagger.CompoundingError`);
* :func:`plot_data_efficiency` — success against the number of labelled episodes, behaviour
  cloning and DAgger (:class:`~labkit.imitation.dagger.DataEfficiency`);
* :func:`reaching_videos` — a video of each rollout of the reaching task by its label, the
  hand's path traced, for :func:`labkit.viz.media.show_videos` to show under the labels;
* :func:`reaching_video` — the same videos joined side by side into one (for a file).
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes

from labkit.imitation.dagger import CompoundingError, DataEfficiency
from labkit.imitation.reaching import ReachingTask, Rollout
from labkit.viz.cameras import Camera, look_at

__all__ = ["plot_compounding_error", "plot_data_efficiency", "reaching_video", "reaching_videos"]


def plot_compounding_error(drift: CompoundingError, ax: Axes | None = None) -> Axes:
    """The mean action error (rad/s) at each step, on the policy's own states and on the
    expert's: where the two part, the learner has left the expert's state distribution."""
    if not isinstance(drift, CompoundingError):
        raise TypeError(f"drift must be a CompoundingError, got {type(drift).__name__}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3))
    steps = np.arange(len(drift.own))
    ax.plot(steps, drift.own, label="on its own states")
    ax.plot(steps, drift.expert, label="on the expert's states")
    ax.set_xlabel("step")
    ax.set_ylabel("‖π(o) − π*(o)‖ (rad/s)")
    ax.set_title(f"action error, mean over {drift.episodes} episodes")
    ax.legend()
    return ax


def plot_data_efficiency(result: DataEfficiency, ax: Axes | None = None) -> Axes:
    """Success rate against labelled episodes for behaviour cloning and DAgger."""
    if not isinstance(result, DataEfficiency):
        raise TypeError(f"result must be a DataEfficiency, got {type(result).__name__}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3))
    ax.plot(result.episodes, 100 * result.bc, "o-", label="behaviour cloning (expert episodes)")
    ax.plot(result.episodes, 100 * result.dagger, "s-", label="DAgger (expert + its own, labelled)")
    ax.set_xlabel("labelled episodes")
    ax.set_ylabel(f"success over {result.test_episodes} episodes (%)")
    ax.set_ylim(-5, 105)
    ax.legend(loc="lower right")
    return ax


def reaching_videos(
    task: ReachingTask,
    runs: Mapping[str, Rollout],
    fps: float = 20,
    camera: Camera = None,
    width: int = 320,
    height: int = 240,
) -> dict[str, np.ndarray]:
    """Frames (T, height, width, 3) of each rollout by its label, in real time (``task.dt``
    per step), with the hand's path traced. The default camera looks at the ball from in
    front of the arm, so that the way over it shows."""
    from labkit.viz.render import render_trajectory

    if not isinstance(task, ReachingTask):
        raise TypeError(f"task must be a ReachingTask, got {type(task).__name__}")
    if not runs or not all(isinstance(r, Rollout) for r in runs.values()):
        raise TypeError("runs must map labels to Rollout objects (labkit.imitation.reaching)")
    if camera is None:
        camera = look_at(task.ball.pos, 1.3, azimuth=180.0, elevation=-20.0)
    return {
        label: render_trajectory(
            task.arm,
            run.q,
            dt=task.dt,
            fps=fps,
            camera=camera,
            width=width,
            height=height,
            trace_site="ee",
        )
        for label, run in runs.items()
    }


def reaching_video(
    task: ReachingTask,
    runs: Mapping[str, Rollout],
    fps: float = 20,
    camera: Camera = None,
    width: int = 320,
    height: int = 240,
) -> np.ndarray:
    """Frames (T, height, width · len(runs), 3): the :func:`reaching_videos` joined left to
    right in the order given, without their labels (to show them captioned, pass
    :func:`reaching_videos` to :func:`labkit.viz.media.show_videos`)."""
    videos = reaching_videos(task, runs, fps, camera, width, height)
    return np.concatenate(list(videos.values()), axis=2)
