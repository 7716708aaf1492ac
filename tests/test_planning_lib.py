"""The planning library: 2-D worlds, PlanningProblem, Path, verify_path and the plots."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy.spatial import cKDTree

import labkit
from labkit.planning import Path, PlanningProblem, verify_path
from labkit.viz import plot
from labkit.world2d import WORLDS, Circle, Polygon, Rect, World2D, make_world


def _grid_points(world: World2D, h: float) -> np.ndarray:
    xs = np.arange(world.lower[0], world.upper[0] + h / 2, h)
    ys = np.arange(world.lower[1], world.upper[1] + h / 2, h)
    return np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)


# ------------------------------------------------------------------ worlds
@pytest.mark.parametrize("name", ["polygons", "maze", "forest"])
def test_signed_distance_matches_brute_force(name):
    world = make_world(name)
    h = 0.02
    grid = _grid_points(world, h)
    occupied = world.in_collision_batch(grid)
    rng = np.random.default_rng(1)
    queries = rng.uniform(world.lower + 0.5, world.upper - 0.5, size=(400, 2))
    exact = world.signed_distance_batch(queries)
    inside = world.in_collision_batch(queries)
    np.testing.assert_array_equal(exact <= 0, inside)  # the sign agrees with the point test
    free_tree, occupied_tree = cKDTree(grid[~occupied]), cKDTree(grid[occupied])
    brute = np.where(inside, free_tree.query(queries)[0], occupied_tree.query(queries)[0])
    for q, d, b in zip(queries, exact, brute, strict=True):
        assert abs(d) - 1e-9 <= b <= abs(d) + h * np.sqrt(2), (q, d, b)


def test_gradient_matches_finite_differences():
    world = make_world("polygons")
    rng = np.random.default_rng(2)
    points = rng.uniform(0.5, 9.5, size=(200, 2))
    d, g = world.distance_and_gradient(points)
    eps = 1e-6
    fd = np.stack(
        [
            (
                world.signed_distance_batch(points + eps * e)
                - world.signed_distance_batch(points - eps * e)
            )
            / (2 * eps)
            for e in np.eye(2)
        ],
        axis=1,
    )
    # away from kinks (medial axis) the finite difference is the gradient
    smooth = np.linalg.norm(fd, axis=1) > 0.999
    assert smooth.sum() > 150
    np.testing.assert_allclose(g[smooth], fd[smooth], atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0)


def test_shapes_exact_values():
    rect = Rect((0, 0), (2, 1))
    d, g = rect.distance_and_gradient(np.array([[3.0, 2.0], [1.0, 0.9], [-1.0, 0.5]]))
    np.testing.assert_allclose(d, [np.sqrt(2), -0.1, 1.0])
    np.testing.assert_allclose(g, [[np.sqrt(0.5), np.sqrt(0.5)], [0, 1], [-1, 0]])
    circle = Circle((0, 0), 1.0)
    assert circle.contains(np.array([[1.0, 0.0]]))[0]  # closed set
    tri = Polygon([(0, 0), (1, 0), (0, 1)])
    assert tri.contains(np.array([[0.2, 0.2], [0.5, 0.5]])).tolist() == [True, True]
    assert not tri.contains(np.array([[0.6, 0.6]]))[0]


@pytest.mark.parametrize("conservative", [False, True])
def test_occupancy_grid_consistent_with_point_tests(conservative):
    world = make_world("polygons")
    grid = world.occupancy_grid(0.25, conservative=conservative)
    assert grid.shape == (40, 40) and grid.occupied.dtype == bool
    i, j = np.meshgrid(np.arange(40), np.arange(40), indexing="ij")
    cells = np.stack([i, j], axis=-1).reshape(-1, 2)
    centres = grid.cell_center(cells)
    np.testing.assert_array_equal(grid.cell_of(centres), cells)
    at_centre = world.in_collision_batch(centres).reshape(40, 40)
    if not conservative:
        np.testing.assert_array_equal(grid.occupied, at_centre)
    else:
        assert np.all(grid.occupied >= at_centre)
        # no colliding point may fall in a free cell
        points = _grid_points(world, 0.05)[:-1]
        points = points[(points < 10).all(axis=1) & world.in_collision_batch(points)]
        c = grid.cell_of(points)
        assert grid.occupied[c[:, 0], c[:, 1]].all()
    with pytest.raises(ValueError, match="outside the grid"):
        grid.cell_of([[10.5, 1.0]])


def test_make_world_names_and_seeds():
    for name in WORLDS:
        world = make_world(name)
        assert world.is_free(world.start) and world.is_free(world.goal), name
    a, b, c = make_world("forest", 3), make_world("forest", 3), make_world("forest", 4)
    assert [o.center.tolist() for o in a.obstacles] == [o.center.tolist() for o in b.obstacles]
    assert [o.center.tolist() for o in a.obstacles] != [o.center.tolist() for o in c.obstacles]
    with pytest.raises(ValueError, match="valid worlds: .*maze"):
        make_world("labyrinth")


# ----------------------------------------------------------------- problems
def _thin_wall_problem(resolution: float, margin: float | None = 0.0) -> PlanningProblem:
    world = World2D((0, 0), (10, 10), [Rect((4.99, 0), (5.01, 10), "thin")])
    return PlanningProblem.from_world(world, (1, 5), (9, 5), resolution=resolution, margin=margin)


def test_edge_valid_catches_thin_obstacle_only_at_fine_resolution():
    # 8 units at resolution 0.75 → 11 steps of 0.727: x = 4.64, 5.36 straddle the wall
    coarse, fine = _thin_wall_problem(0.75), _thin_wall_problem(0.01)
    assert coarse.edge_valid(coarse.start, coarse.goal)
    assert not fine.edge_valid(fine.start, fine.goal)
    problems = verify_path(coarse, Path(np.array([coarse.start, coarse.goal])), resolution=0.005)
    assert len(problems) == 1 and "segment 0" in problems[0] and "thin" in problems[0]


def test_default_margin_certifies_edges():
    # with a margin of half the resolution a coarse check cannot step over the wall
    assert not _thin_wall_problem(0.75, margin=None).edge_valid((1, 5), (9, 5))
    for name in ("polygons", "maze", "forest"):
        problem = PlanningProblem.from_world(make_world(name), resolution=0.2)
        assert problem.margin == pytest.approx(0.1)
        rng = np.random.default_rng(5)
        accepted = 0
        for _ in range(300):
            a, b = problem.sample(rng), problem.sample(rng)
            if problem.edge_valid(a, b):
                accepted += 1
                assert problem.first_invalid_on_edge(a, b, 0.002, exact=True) is None, (a, b)
        assert accepted > 20


def test_margin_explained():
    problem = PlanningProblem.from_world(make_world("maze"), resolution=0.1)
    assert not problem.is_valid([1.97, 1.0])  # 3 cm from wall_1, inside the 5 cm margin
    assert "safety margin" in problem.explain([1.97, 1.0])
    assert problem.explain([1.97, 1.0], exact=True) == "valid"
    with pytest.raises(ValueError, match="safety margin"):
        PlanningProblem.from_world(make_world("maze"), (1.97, 1.0), (9, 1), resolution=0.1)


def test_problems_pickle():
    import pickle

    problem = PlanningProblem.from_world(make_world("polygons"), resolution=0.1)
    copy = pickle.loads(pickle.dumps(problem))
    points = np.random.default_rng(0).uniform(0, 10, (100, 2))
    np.testing.assert_array_equal(copy.is_valid_batch(points), problem.is_valid_batch(points))


def test_counters_count():
    problem = PlanningProblem.from_world(make_world("empty"), resolution=0.5)
    assert problem.checks == 0
    problem.is_valid([5, 5])
    problem.is_valid_batch(np.full((7, 2), 3.0))
    assert problem.checks == 8
    # (1,1)→(1,4): 3 / 0.5 = 6 steps → 7 points, all free
    assert problem.edge_valid([1, 1], [1, 4])
    assert (problem.checks, problem.edge_checks) == (15, 1)
    verify_path(problem, [[1, 1], [9, 9]])
    assert problem.checks == 15  # the grader's checks are not counted
    problem.reset_counters()
    assert (problem.checks, problem.edge_checks) == (0, 0)


def test_edge_valid_stops_early_and_agrees_with_full_check():
    problem = PlanningProblem.from_world(make_world("maze"), resolution=0.05)
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, b = problem.sample(rng), problem.sample(rng)
        full = bool(problem._valid_uncounted(problem.edge_points(a, b)).all())
        problem.reset_counters()
        assert problem.edge_valid(a, b) == full
        assert problem.checks <= len(problem.edge_points(a, b))


def test_problem_rejects_bad_start_and_goal():
    world = make_world("maze")
    with pytest.raises(ValueError, match=r"start .* inside obstacle\(s\) wall_1"):
        PlanningProblem.from_world(world, (2.2, 1), (9, 1))
    with pytest.raises(ValueError, match=r"goal .* out of bounds: coordinate 0 = 11"):
        PlanningProblem.from_world(world, (1, 1), (11, 1))
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        PlanningProblem.from_world(world, (1, 1, 1), (9, 1))


def test_sample_distance_interpolate_deterministic():
    problem = PlanningProblem.from_world(make_world("forest"))
    a = [problem.sample(np.random.default_rng(7)) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    assert np.all(a[0] >= problem.lower) and np.all(a[0] <= problem.upper)
    assert problem.distance([0, 0], [3, 4]) == 5.0
    np.testing.assert_allclose(problem.distance(np.zeros((2, 2)), [3, 4]), [5, 5])
    np.testing.assert_allclose(problem.interpolate([0, 0], [2, 4], 0.25), [0.5, 1])
    assert problem.interpolate([0, 0], [2, 4], np.linspace(0, 1, 5)).shape == (5, 2)


# --------------------------------------------------------------- verify_path
@pytest.fixture
def maze():
    return PlanningProblem.from_world(make_world("maze"), resolution=0.05)


GOOD = [[1, 1], [1, 8], [4.25, 8], [4.25, 2], [6, 2], [6, 8], [8.5, 8], [9.6, 5], [9, 1]]


def test_verify_accepts_valid_path_array_and_list(maze):
    path = Path(np.array(GOOD, dtype=float), {"nodes": 9})
    assert verify_path(maze, path) == []
    assert verify_path(maze, GOOD) == []  # a list of waypoints is converted
    assert verify_path(maze, Path(GOOD)) == []
    assert path.length() == pytest.approx(np.sum(np.linalg.norm(np.diff(GOOD, axis=0), axis=1)))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda w: [[1, 1], [9, 1]], r"segment 0 .* collides .* wall_1"),
        (lambda w: [[1.5, 1], *w[1:]], r"starts at .* not at the start"),
        (lambda w: [*w[:-1], [9, 2]], r"ends at .* not at the goal"),
        (lambda w: [*w[:3], [3.5, 10.5], *w[3:]], r"waypoint 3 .* leaves the bounds"),
        (lambda w: [*w[:3], [2.2, 5], *w[3:]], r"waypoint 3 .* inside obstacle\(s\) wall_1"),
        (lambda w: [*w[:3], [np.nan, 5], *w[3:]], r"waypoints \[3\] contain NaN"),
        (lambda w: [p + [0] for p in w], r"shape \(N, 2\).*got shape \(9, 3\)"),
        (lambda w: w[0], r"shape \(N, 2\).*got shape \(2,\)"),
        (lambda w: "a path", r"real numbers"),
        (lambda w: {"waypoints": w}, r"real numbers"),
        (lambda w: [[1, 1], [2, 3, 4]], r"converting list failed"),
        (lambda w: None, r"got None"),
    ],
)
def test_verify_flags_each_failure(maze, change, message):
    problems = verify_path(maze, change([list(p) for p in GOOD]))
    assert problems, message
    assert any(re.search(message, p) for p in problems), problems


def test_verify_is_not_fooled_by_fake_arrays(maze):
    class Liar:
        """Claims equality with everything and gives a new array on each conversion."""

        calls = 0

        def __eq__(self, other):
            return True

        def __array__(self, dtype=None, copy=None):
            Liar.calls += 1
            bad = np.array([[1, 1], [9, 1]], dtype=float)  # through the walls
            return bad if Liar.calls == 1 else np.array(GOOD, dtype=float)

    problems = verify_path(maze, Liar())
    assert any("segment 0" in p for p in problems)

    class Raiser:
        def __array__(self, dtype=None, copy=None):
            raise RuntimeError("boom")

    assert "RuntimeError: boom" in verify_path(maze, Raiser())[0]
    path = Path(GOOD)
    path.waypoints = [[1, 1], [9, 1]]  # changed after construction: still re-checked
    assert any("segment 0" in p for p in verify_path(maze, path))


# ----------------------------------------------------------------------- arm
def test_arm_problem_names_colliding_geoms_and_verifies():
    arm = labkit.load_arm("table")
    bad = arm.home.copy()
    bad[1] = 1.2
    with pytest.raises(ValueError, match=r"start .* in collision: .*table"):
        PlanningProblem.from_arm(arm, bad, arm.home)
    outside = arm.home.copy()
    outside[3] = 0.5
    with pytest.raises(ValueError, match=r"goal .* out of bounds: coordinate 3"):
        PlanningProblem.from_arm(arm, arm.home, outside)
    goal = arm.home.copy()
    goal[0] = 0.8
    problem = PlanningProblem.from_arm(arm, arm.home, goal, resolution=0.05)
    assert problem.dof == 7 and problem.is_valid(goal) and not problem.is_valid(bad)
    assert verify_path(problem, Path(np.array([arm.home, goal]))) == []
    problems = verify_path(problem, [arm.home, bad, goal])
    assert any("waypoint 1" in p and "table" in p for p in problems), problems


#: the issue's graze: between two configurations 0.05 rad apart that MuJoCo finds free,
#: the hand goes 3.4 mm into the pillar (mid-edge)
PILLAR = labkit.Box((0.6, 0.14, 0.55), (0.03, 0.03, 0.3), name="pillar")
GRAZE = (
    np.array([0.9721, -0.2666, -0.4509, -1.4137, -0.9281, 2.5834, 0.1761]),
    np.array([0.7294, -0.1244, -0.7682, -1.3765, -1.1111, 2.3966, 0.1548]),
)


def test_arm_edges_are_certified_and_the_checker_is_named():
    arm = labkit.load_arm("table", obstacles=[PILLAR])
    sampled = PlanningProblem.from_arm(arm, *GRAZE, checker="mujoco")
    certified = PlanningProblem.from_arm(arm, *GRAZE)
    assert sampled.edge_valid(*GRAZE), "the sampled check should miss this graze"
    assert not certified.edge_valid(*GRAZE)
    problems = verify_path(certified, list(GRAZE))
    assert len(problems) == 1 and "hand_c1–pillar" in problems[0], problems
    with pytest.raises(ValueError, match="valid checkers: spheres, mujoco"):
        PlanningProblem.from_arm(arm, *GRAZE, checker="vamp")
    with pytest.raises(ValueError, match="depth_tolerance must be >= 0"):
        PlanningProblem.from_arm(arm, *GRAZE, depth_tolerance=-1)


def test_certified_edges_are_free_for_mujoco():
    """Every edge the sphere checker accepts is free at 200 points under MuJoCo; some are
    accepted (random short edges from the notebook's table_clutter start)."""
    from labkit.planning import franka_problem

    problem = franka_problem("table_clutter")
    rng = np.random.default_rng(7)
    accepted = 0
    for _ in range(60):
        q_a = problem.start + rng.normal(scale=0.3, size=7)
        q_b = q_a + rng.normal(scale=0.3, size=7)
        if not (problem.is_valid(q_a) and problem.edge_valid(q_a, q_b)):
            continue
        accepted += 1
        points = q_a + np.linspace(0, 1, 200)[:, None] * (q_b - q_a)
        assert not problem.arm.in_collision_batch(points).any()
    assert accepted >= 8, accepted  # measured: 17 of 60 (29 start valid)


def test_a_configuration_only_the_spheres_reject_is_explained():
    arm = labkit.load_arm("table_clutter")
    problem = PlanningProblem.from_arm(arm, arm.home, arm.home)
    rng = np.random.default_rng(1)
    for _ in range(5000):  # measured: the first is draw 103
        q = arm.random_configuration(rng)
        if not arm.in_collision(q) and not problem.is_valid(q):
            break
    else:
        pytest.fail("no configuration that MuJoCo accepts and the spheres reject")
    assert re.fullmatch(r"within the safety spheres \(2 mm\) of \S+–\S+.*", problem.explain(q))


def test_arm_problems_pickle_small_and_keep_certifying():
    import pickle

    arm = labkit.load_arm("table", obstacles=[PILLAR])
    problem = PlanningProblem.from_arm(arm, *GRAZE)
    data = pickle.dumps(problem)
    assert len(data) < 100_000, len(data)  # the sphere model (8.6 MB with its grid) stays home
    copy = pickle.loads(data)
    assert not copy.edge_valid(*GRAZE) and copy.is_valid(GRAZE[0])


# --------------------------------------------------------------------- plots
def test_plots_return_axes():
    ax = Figure().add_subplot()
    world = make_world("polygons")
    assert plot.plot_world(world, ax, labels=True) is ax
    nodes = np.array([[1, 1], [2, 2], [3, 1.5]])
    assert plot.plot_tree(ax, nodes, [-1, 0, 1]) is ax
    assert plot.plot_roadmap(ax, nodes, [(0, 1), (1, 2)]) is ax
    assert plot.plot_path(ax, Path(nodes), color="k") is ax
    assert plot.plot_grid(ax, world.occupancy_grid(0.5)) is ax
    other = Figure().add_subplot()
    assert plot.plot_learning_curve(other, np.arange(20.0), label="x", smooth=5) is other
    with pytest.raises(ValueError, match="extent"):
        plot.plot_grid(ax, np.zeros((3, 3)))


def test_collision_profile_counts_and_restores():
    """collision_profile times every collision call and puts the problem back, even on error."""
    from labkit.planning.stats import collision_profile

    problem = PlanningProblem.from_world(make_world("forest"))
    original = problem._collision_batch

    def three_edges(p):
        return [p.edge_valid(p.start, p.goal), p.is_valid(p.start), p.is_valid(p.goal)]

    profile = collision_profile(problem, three_edges)
    assert profile.edge_checks == 1 and profile.result[1:] == [True, True]
    assert profile.calls >= 3 and profile.checks >= 3
    assert 0 < profile.collision_time <= profile.total_time
    assert problem._collision_batch is original

    def fails(p):
        p.is_valid(p.start)
        raise RuntimeError("planner bug")

    with pytest.raises(RuntimeError, match="planner bug"):
        collision_profile(problem, fails)
    assert problem._collision_batch is original and problem.edge_valid(problem.start, problem.start)
