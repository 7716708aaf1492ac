"""The drawing primitives that the notebooks call (labkit.viz): notebook 00's arm views, the
plots of 2-D worlds, trees and paths of notebook 01, notebook 02's field plot, run video and
clearance along a run. The topics' own views are tested beside them (tests/test_<topic>_views*.py)."""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from _figures import straight_tree  # noqa: E402

import labkit  # noqa: E402
from labkit import reactive  # noqa: E402
from labkit.planning import Path, PlanningProblem  # noqa: E402
from labkit.viz import arm_views, render  # noqa: E402
from labkit.viz.plot import (  # noqa: E402
    plot_configuration_space,
    plot_convergence,
    plot_field,
    plot_plan,
)
from labkit.world2d import Circle, TwoLinkArm, World2D, make_world  # noqa: E402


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


# ------------------------------------------------------- notebook 01: plots
def _figure_axes(count: int = 1):
    figure = plt.figure()
    return [figure.add_subplot(1, count, k + 1) for k in range(count)]


def test_two_link_configuration_space_is_drawn_next_to_the_arm():
    workspace = World2D((-2, -2), (2, 2), [Circle((1.1, 1.0), 0.35, "disc")], "workspace")
    arm = TwoLinkArm((1.0, 0.8))
    poses = [[0.3, 0.4], [1.2, -0.9], [-0.6, 1.5]]
    cspace = arm.configuration_space(workspace, cells=90)
    left, right = plot_configuration_space(workspace, arm, poses, cspace, axes=_figure_axes(2))
    assert len(left.lines) == 3  # one polyline (base, elbow, hand) per pose
    np.testing.assert_allclose(left.lines[0].get_xydata(), arm.joints(poses[0])[0])
    assert len(right.images) == 1 and len(right.lines) == 3  # the C-obstacle, one dot per pose
    image = right.images[0]
    np.testing.assert_allclose(image.get_extent(), (-np.pi, np.pi, -np.pi, np.pi))
    np.testing.assert_array_equal(image.get_array(), cspace.occupied.T)  # [θ2, θ1]: θ1 across
    np.testing.assert_allclose(right.get_xlim(), (-np.pi, np.pi))
    assert "disc" in left.get_title() and "C-obstacle" in right.get_title()
    plt.close("all")


def test_plot_plan_draws_what_the_planner_built():
    maze = make_world("maze")
    grid = maze.occupancy_grid(0.5)
    closed = np.zeros(grid.shape, dtype=bool)
    closed[:4, :3] = True
    waypoints = np.array([maze.start, [1.5, 8.5], [3.5, 8.5], maze.goal])
    ax_grid, ax_tree, ax_map, ax_none = _figure_axes(4)

    plot_plan(ax_grid, maze, Path(waypoints, {"closed": closed, "expanded": 12}), grid, "h = 0.5")
    assert len(ax_grid.images) == 2  # the occupancy grid and the expanded cells
    np.testing.assert_array_equal(ax_grid.images[1].get_array(), closed.T.astype(float))
    assert ax_grid.get_title().startswith("h = 0.5: length ") and "12 cells" in ax_grid.get_title()

    problem = PlanningProblem.from_world(make_world("empty"))
    tree = straight_tree(problem, None, step_size=1.0)
    plot_plan(ax_tree, make_world("empty"), tree, label="seed 0")
    segments = ax_tree.collections[0].get_segments()
    assert len(segments) == len(tree.waypoints) - 1  # one edge per node but the root
    assert f"{len(tree.waypoints)} nodes, 2 ms" in ax_tree.get_title()

    nodes = np.array([[1.0, 1], [2, 2], [3, 1], [9, 9]])
    roadmap = Path(nodes[[0, 1, 3]], {"nodes": nodes, "edges": [[0, 1], [1, 2], [1, 3]]})
    plot_plan(ax_map, make_world("empty"), roadmap)
    assert len(ax_map.collections[0].get_segments()) == 3  # edges, not a tree of parents
    np.testing.assert_allclose(ax_map.lines[-1].get_xydata(), nodes[[0, 1, 3]])  # the path

    plot_plan(ax_none, maze, None, label="h = 0.8")
    assert ax_none.get_title() == "h = 0.8: no path"
    assert not ax_none.collections and not ax_none.images
    plt.close("all")


def test_plot_plan_puts_a_long_title_on_two_lines():
    (ax,) = _figure_axes()
    path = Path(np.array([[1.0, 1], [9, 9]]), {"nodes": np.zeros((1001, 2)), "time": 0.256})
    plot_plan(ax, make_world("empty"), path, label="RRT* (1000 iterations)")
    assert ax.get_title() == "RRT* (1000 iterations)\nlength 11.31, 1001 nodes, 256 ms"
    plt.close("all")


def test_plot_convergence_draws_lengths_and_references():
    (ax,) = _figure_axes()
    paths = {1000: Path(np.array([[0.0, 0], [3, 4]])), 250: None, 500: Path([[0.0, 0], [6, 8]])}
    plot_convergence(ax, paths, label="RRT*", references={"RRT": 12.0, "optimum": 4.5})
    budgets, lengths = ax.lines[0].get_data()
    np.testing.assert_array_equal(budgets, [250, 500, 1000])  # sorted by budget
    np.testing.assert_array_equal(lengths, [np.nan, 10.0, 5.0])  # None is a gap
    assert [line.get_ydata()[0] for line in ax.lines[1:]] == [12.0, 4.5]
    assert ax.get_xscale() == "log"
    np.testing.assert_array_equal(ax.get_xticks(), [250, 500, 1000])  # also the one without a path
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["RRT*", "RRT", "optimum"]
    with pytest.raises(ValueError, match="at least one iteration budget"):
        plot_convergence(ax, {})
    plt.close("all")


# ---------------------------------------------------- notebook 00: the arm
def test_hold_video_falls_without_torques_and_holds_with_gravity_compensation():
    arm = labkit.load_arm("empty", actuation="torque")
    falling = arm_views.hold_video(arm, lambda q: np.zeros(7), 0.5, width=64, height=48)
    assert falling.frames.shape == (10, 48, 64, 3)
    assert falling.drift > 0.3  # measured 0.72 rad after 0.5 s
    holding = arm_views.hold_video(arm, arm.gravity_torques, 0.5, width=64, height=48)
    assert holding.drift < 1e-4  # measured 3.3e-7 rad with MuJoCo's own gravity torques
    changed = np.abs(falling.frames[-1].astype(int) - holding.frames[-1]).sum(axis=-1) > 40
    assert changed.sum() > 50  # measured 116 of 3072 pixels: the fallen arm is elsewhere
    with pytest.raises(ValueError, match="7 finite joint torques"):
        arm_views.hold_video(arm, lambda q: np.zeros(3), 0.1, width=64, height=48)
    with pytest.raises(ValueError, match="actuation='torque'"):
        arm_views.hold_video(labkit.load_arm("empty"), arm.gravity_torques, 0.1)


def test_pose_sliders_show_home_once_unattended(capsys):
    arm = labkit.load_arm("table")
    arm.set_q(arm.home + 0.1)
    arm_views.pose_sliders(arm, width=64, height=48)
    out = capsys.readouterr().out
    assert out.count("ee position:") == 1 and "64×48 image" in out
    np.testing.assert_allclose(arm.q, arm.home)  # the sliders start at home
    shown = re.search(r"ee position: \[([^\]]*)\]   in collision: False", out)
    np.testing.assert_allclose(np.array(shown[1].split(), float), arm.fk(arm.home)[0], atol=1e-6)
