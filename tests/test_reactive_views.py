# labkit: instructor-only
# (it draws the reference's potentials from solutions/)
"""labkit.reactive.views: the figures of notebook 02 draw the data they are given."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from labkit import reactive  # noqa: E402
from labkit.reactive import views  # noqa: E402
from labkit.world2d import Circle, Rect, World2D  # noqa: E402
from solutions import potential_fields as pf  # noqa: E402

WORLD = World2D(
    (0, 0), (10, 10), [Circle((4.5, 5.5), 1.2, "disc"), Rect((6.5, 1.5), (8.0, 4.0), "block")]
)
GOAL = np.array([9.0, 6.0])
GAINS = dict(attractive_gain=1.0, threshold=2.0, repulsive_gain=1.0, influence=1.0)


def _axes(count: int = 1):
    figure = Figure()
    return [figure.add_subplot(1, count, k + 1) for k in range(count)]


def test_potential_profiles_are_the_functions_along_a_line():
    left, right = views.plot_potential_profiles(pf, gain=2.0, threshold=1.0, axes=_axes(2))
    d, potential = left.lines[0].get_data()
    assert potential[-1] == pytest.approx(pf.attractive_potential([d[-1]], np.zeros(1), 2.0, 1.0))
    # |F_att| grows linearly up to d* = 1, then stays at k d* = 2
    force = left.lines[1].get_ydata()
    assert force[d > 1.0] == pytest.approx(np.full((d > 1.0).sum(), 2.0))
    D, push = right.lines[1].get_data()
    assert push[D > 1.0] == pytest.approx(np.zeros((D > 1.0).sum()))  # beyond Q* = 1
    assert right.lines[2].get_xdata()[0] == 1.0  # the dashed Q*


def test_potential_2d_sums_the_attraction_and_every_obstacle():
    p = np.array([3.0, 5.0])
    expected = pf.attractive_potential(p, GOAL, 1.0, 2.0) + sum(
        pf.repulsive_potential(o.distance_and_gradient(p[None])[0][0], 1.0, 1.0)
        for o in WORLD.obstacles
    )
    assert views.potential_2d(pf, WORLD, p, GOAL, **GAINS) == pytest.approx(expected)
    assert views.potential_2d(pf, WORLD, p, GOAL, **GAINS | dict(repulsive_gain=0.0)) == (
        pytest.approx(pf.attractive_potential(p, GOAL, 1.0, 2.0))
    )


def test_field_2d_figure_draws_the_field_and_the_paths():
    path = pf.descend_2d(WORLD, [1.0, 5.0], GOAL, step=0.05, **GAINS)
    ax = views.plot_field_2d(pf, WORLD, GOAL, paths=[path], n=8, ax=_axes()[0], **GAINS)
    drawn = [line for line in ax.lines if len(line.get_xdata()) == len(path)]
    assert len(drawn) == 1 and np.allclose(np.column_stack(drawn[0].get_data()), path)
    assert len(ax.collections) >= 2  # the contours and the arrows


def test_distance_to_goal_and_traces():
    paths = {"a": np.array([[0.0, 0.0], [3.0, 4.0]]), "b": np.array([[9.0, 6.0], [9.0, 7.0]])}
    ax = views.plot_distance_to_goal(paths, (0.0, 0.0), ax=_axes()[0])
    assert np.allclose(ax.lines[0].get_ydata(), [0.0, 5.0]) and ax.get_yscale() == "log"
    axes = views.plot_traces(WORLD, GOAL, paths, axes=_axes(2))
    assert [a.get_title() for a in axes] == ["a", "b"]
    assert np.allclose(np.column_stack(axes[1].lines[0].get_data()), paths["b"])
    with pytest.raises(ValueError, match="one axes per trace"):
        views.plot_traces(WORLD, GOAL, paths, axes=_axes(1))


def test_unicycle_figure_draws_the_path_and_headings():
    states = np.column_stack([np.linspace(1, 8, 121), np.full(121, 5.0), np.zeros(121)])
    run = reactive.UnicycleRun(states, np.zeros(120))
    ax = views.plot_unicycle(WORLD, GOAL, run, every=60, ax=_axes()[0])
    assert np.allclose(ax.lines[0].get_xdata(), states[:, 0])
    arrows = [c for c in ax.collections if hasattr(c, "U")]
    assert len(arrows) == 1 and len(arrows[0].U) == 3 and np.allclose(arrows[0].U, 1.0)


@pytest.fixture(scope="module")
def dodge_runs():
    """Two short runs of a ball thrown at the held hand: with and without its velocity."""
    hold = np.array([0.45, 0.0, 0.45])
    thrown = reactive.SinusoidPath(hold, (0.0, 2.0, 0.0), 2 * np.pi, phase=-np.arcsin(0.5))
    scene = reactive.Scenario(
        hold,
        start=hold,
        scene="moving_obstacle",
        path=thrown,
        seconds=0.8,
        acceleration_limits=True,
    )
    return {
        f"horizon {h}": reactive.run_scenario(
            scene,
            lambda arm, t, q, qd, h=h: pf.moving_obstacle_controller(
                arm, q, hold, thrown.position(t), thrown.velocity(t), horizon=h
            ),
        )
        for h in (0.2, 0.0)
    }


def test_runs_figure_caps_the_clearance(dodge_runs):
    ax = views.plot_runs(dodge_runs, cap=0.1, ax=_axes()[0])
    run = dodge_runs["horizon 0.2"].run
    assert np.allclose(ax.lines[0].get_ydata(), run.goal_error)
    assert np.allclose(ax.lines[1].get_ydata(), np.minimum(run.clearance, 0.1))
    assert len(ax.lines) == 2 * len(dodge_runs) + 1  # and the zero line


def test_box_figure_shows_each_coordinate_and_its_faces(dodge_runs):
    run = dodge_runs["horizon 0.0"].run
    lower, upper = run.ee[0] - 0.1, run.ee[0] + 0.1
    ax = views.plot_box(run, lower, upper, ax=_axes()[0])
    assert len(ax.lines) == 9  # x, y, z and two faces each
    assert np.allclose(ax.lines[3].get_ydata(), run.ee[:, 1])
    assert ax.lines[4].get_ydata()[0] == pytest.approx(upper[1])


def test_dodge_figure_measures_the_clearance_to_the_ball(dodge_runs):
    top, bottom = views.plot_dodge(dodge_runs, axes=_axes(2))
    result = dodge_runs["horizon 0.2"]
    t, gap = reactive.clearance_along(result.arm, result.run, ["moving_obstacle"])
    assert np.allclose(top.lines[0].get_ydata(), gap * 1000)
    assert f"closest {gap.min() * 1000:.0f} mm" in top.lines[0].get_label()
    # the field that sees the velocity keeps the ball farther away (measured 319 vs -28 mm)
    blind = top.lines[1].get_ydata()
    assert gap.min() * 1000 > blind.min() + 30
    assert np.allclose(bottom.lines[1].get_ydata(), dodge_runs["horizon 0.0"].run.goal_error)


def test_explore_gains_draws_once_unattended():
    before = set(plt.get_fignums())
    views.explore_gains(pf, WORLD, GOAL, start=[1.0, 5.0], n=6, **GAINS)
    new = set(plt.get_fignums()) - before
    assert len(new) == 1  # one static figure with the start values, no sliders
    ax = plt.figure(new.pop()).axes[0]
    path = pf.descend_2d(WORLD, np.array([1.0, 5.0]), GOAL, step=0.05, **GAINS)
    assert any(len(line.get_xdata()) == len(path) for line in ax.lines)
    plt.close("all")
