"""labkit.rl.views: notebook 05's learning curves and the video of an episode."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import labkit  # noqa: E402, F401  (picks the rendering backend before mujoco is imported)
from labkit.rl import views  # noqa: E402
from labkit.rl.training import Training  # noqa: E402


def test_the_pictures():
    ax = views.plot_curves(
        {"one": np.arange(5.0), "seeds": np.ones((3, 5))}, Figure().add_subplot()
    )
    assert len(ax.lines) == 2 and len(ax.collections) == 1  # the band of the seeded curves
    frames = views.episode_video(
        Training.untrained("cartpole/swingup"), 0, width=64, height=48, time_limit=0.4
    )
    assert frames.shape == (11, 48, 64, 3) and frames.dtype == np.uint8
