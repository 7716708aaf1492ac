"""labkit.planning.views: notebook 01's planner comparison, its tree-planner explorer and the
pictures of the Franka's planning queries."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from _figures import straight_tree  # noqa: E402

from labkit.planning import Path, PlanningProblem, franka_problem, views  # noqa: E402
from labkit.world2d import make_world  # noqa: E402


# ------------------------------------------------------------ the comparison
def test_compare_planners_counts_verifies_and_shortcuts():
    maze = PlanningProblem.from_world(make_world("maze"))
    seen = []

    def straight(problem, rng):  # through the walls: verify_path rejects it
        seen.append(rng.integers(1000))
        problem.edge_valid(problem.start, problem.goal)
        return Path(np.array([problem.start, problem.goal]))

    def around(problem, rng):  # the maze's corridors, valid
        problem.is_valid_batch(np.zeros((7, 2)) + 1)
        points = [maze.start, (1, 8.5), (2.75, 8.5), (2.75, 1.5), (6, 1.5), (6, 8.5), (9.6, 8.5)]
        return Path(np.array([*points, (9.6, 1), maze.goal]))

    def never(problem, rng):
        return None

    def halve(problem, path, rng):  # a "shortcut" that keeps only the ends: invalid here
        return Path(path.waypoints[[0, -1]])

    result = views.compare_planners(
        maze, {"straight": straight, "around": around, "none": never}, [4, 5]
    )
    assert seen == [np.random.default_rng(s).integers(1000) for s in (4, 5)]  # one rng per seed
    rows = {r.name: r for r in result.rows}
    assert [r.solved for r in result.rows] == [0, 2, 0] and rows["around"].runs == 2
    assert rows["around"].checks == 7  # counters reset per run: one run's checks, not the sum
    assert rows["straight"].checks > 0 and np.isnan(rows["straight"].length)
    assert (
        len(rows["straight"].problems) == 2 and "seed 4: segment 0" in rows["straight"].problems[0]
    )
    np.testing.assert_allclose(rows["around"].length, Path(around(maze, None).waypoints).length())
    assert np.isnan(rows["around"].shortcut_length)  # no shortcut given
    table = str(result).splitlines()
    assert table[0].split() == ["planner", "solved", "time", "(ms)", "checks", "length"]
    assert table[2].split()[:2] == ["around", "2/2"] and table[2].split()[-2] == "→"
    assert table[4].startswith("  straight: seed 4: segment 0")

    shortened = views.compare_planners(maze, {"around": around}, [0], shortcut=halve)
    assert shortened.row("around").solved == 1 and np.isnan(shortened.row("around").shortcut_length)
    assert "after shortcut" in shortened.row("around").problems[0]
    with pytest.raises(ValueError, match="planners: 'around'"):
        shortened.row("RRT")
    with pytest.raises(ValueError, match="at least one planner and one seed"):
        views.compare_planners(maze, {"around": around}, seeds=[])
    with pytest.raises(TypeError, match="PlanningProblem"):
        views.compare_planners(make_world("maze"), {"around": around})


# -------------------------------------------------------------- the explorer
def test_tree_plan_explorer_draws_the_start_values_unattended():
    calls = []

    def planner(problem, rng, step_size):
        calls.append((problem.name, step_size))
        return straight_tree(problem, rng, step_size)

    views.explore_planner(
        planner, worlds=("empty", "maze"), seed=(0, 5, 3), step_size=(0.1, 2, 0.5)
    )
    assert calls == [("empty", 0.5)]  # no widgets under pytest: one picture, the start values
    ax = plt.gcf().axes[0]
    assert ax.get_title().startswith("seed 3, step 0.5\nlength 11.31")  # long: two lines
    assert len(ax.collections[0].get_segments()) == 23  # ceil(11.31 / 0.5) edges
    plt.close("all")
    with pytest.raises(ValueError, match="valid worlds: empty, maze"):
        views.plot_tree_plan(planner, "mase", 0, 0.5)
    with pytest.raises(ValueError, match=r"step_size must be \(minimum, maximum, start\)"):
        views.explore_planner(planner, step_size=(0.1, 2.0, 3.0))
    with pytest.raises(ValueError, match="worlds must be names among"):
        views.explore_planner(planner, worlds=("moon",))


# ------------------------------------------------------- the Franka's queries
def test_plot_queries_pictures_start_above_goal():
    problems = {scene: franka_problem(scene) for scene in ("table_clutter", "shelf")}
    before = {scene: p.arm.q for scene, p in problems.items()}
    figure = views.plot_queries(
        problems, camera={"table_clutter": "front", "shelf": "back"}, width=64, height=48
    )
    axes = np.array(figure.axes).reshape(2, 2)
    assert [ax.get_title() for ax in axes[:, 1]] == ["shelf: start", "shelf: goal"]
    pictures = [[ax.images[0].get_array() for ax in row] for row in axes]
    assert pictures[0][0].shape == (48, 64, 3)
    assert np.abs(pictures[0][0].astype(int) - pictures[1][0]).sum() > 0  # start ≠ goal
    for scene, p in problems.items():
        np.testing.assert_array_equal(p.arm.q, before[scene])  # the arms are left alone
    with pytest.raises(ValueError, match="not arm problems"):
        views.plot_queries({"maze": PlanningProblem.from_world(make_world("maze"))})
    plt.close("all")
