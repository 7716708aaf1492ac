"""Library helpers that notebook 02 calls: a field plot, a run video, clearance along a run."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import labkit  # noqa: E402
from labkit import reactive  # noqa: E402
from labkit.viz import render  # noqa: E402
from labkit.viz.plot import plot_field  # noqa: E402
from labkit.world2d import make_world  # noqa: E402


def test_plot_field_draws_contours_arrows_and_paths():
    world = make_world("forest")
    goal = np.array(world.upper) - 1.0
    calls = []

    def potential(p):
        calls.append(p)
        return float(np.sum((p - goal) ** 2))

    ax = plot_field(
        world, goal, potential, lambda p: goal - p, paths=[np.array([[1, 1], [2, 2]])], n=8
    )
    assert 0 < len(calls) <= 64  # free grid points only
    assert ax.collections and len(ax.lines) >= 3  # contours/arrows, the path, start, goal
    plt.close("all")
    with pytest.raises(ValueError, match="at least 2"):
        plot_field(world, goal, potential, lambda p: p, n=1)


def test_run_video_and_clearance_along_a_run():
    arm = labkit.load_arm("table")
    goal = arm.fk(arm.home)[0] + np.array([0.0, 0.05, 0.0])
    student = labkit.load_arm("table")

    def controller(t, q, qd):
        return student.jacobian(q)[:3].T @ (20.0 * (goal - student.fk(q)[0]))

    run = reactive.simulate(arm, controller, 0.2, goal, obstacles=["table"])
    frames = render.run_video(arm, run, fps=20, width=64, height=48)
    assert frames.shape == (5, 48, 64, 3)
    t, gaps = reactive.clearance_along(arm, run, ["table"], every=50)
    assert t.shape == gaps.shape == (5,)
    # the run measured up to 0.2 m, the helper up to 1 m: they agree below 0.2 m
    np.testing.assert_allclose(np.minimum(gaps, 0.2), run.clearance[::50], atol=1e-9)
    assert np.all(gaps > 0.2)  # the hand stays about 22 cm above the table here
    with pytest.raises(ValueError, match="distance must be positive"):
        render.look_at((0, 0, 0), 0.0, 0, 0)
