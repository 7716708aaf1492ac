"""Graded tests of the planning topic: grid search, PRM, RRT, RRT-Connect, RRT*, shortcutting.

Every returned path is re-checked by the grader's own problem with
:func:`labkit.planning.verify_path`, on the exact obstacles and at a quarter of
the resolution the planner used; start, goal and bounds are checked too.
Optimal costs come from the grader's own Dijkstra (``scipy``). Stochastic
planners run with fixed seeds; where a correct planner can fail by chance a
test asks for most seeds, not all.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_array
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

import labkit
from labkit.grading.checks import returned_array
from labkit.models import Box, Sphere
from labkit.planning import Path, PlanningProblem, franka_problem, planner_problems
from labkit.world2d import OccupancyGrid, Rect, World2D, make_world

SEEDS = range(5)


@pytest.fixture
def planning():
    """The implementation being graded (``LABKIT_SUBMISSION``)."""
    return labkit.exercise("planning")


def _problem(world: str, seed: int = 0, resolution: float = 0.1) -> PlanningProblem:
    return PlanningProblem.from_world(make_world(world, seed), resolution=resolution)


def _solved(problem: PlanningProblem, result: object, function: str) -> Path:
    """``result`` if it is a valid path, else an AssertionError with the grader's findings."""
    problems = planner_problems(problem, result, function)
    assert not problems, "\n".join(problems)
    return result


def _most_seeds(planner, problem: PlanningProblem, function: str, needed: int, **kwargs):
    """Run ``planner`` on all SEEDS: every path must be valid and at least ``needed`` found."""
    paths = {}
    for seed in SEEDS:
        result = planner(problem, np.random.default_rng(seed), **kwargs)
        if result is not None:
            paths[seed] = _solved(problem, result, f"{function} (seed {seed})")
    assert len(paths) >= needed, (
        f"{function} found a path on {problem.name!r} for {len(paths)} of {len(SEEDS)} seeds "
        f"({kwargs}); a correct planner finds one for at least {needed}"
    )
    return paths


# ------------------------------------------------------------ grid search
def _optimal_grid_cost(grid: OccupancyGrid, start_cell, goal_cell) -> float:
    """The grader's shortest 8-connected centre-to-centre cost (Dijkstra on the free cells)."""
    nx, ny = grid.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, weights = [], [], []
    for di, dj in [(1, 0), (0, 1), (1, 1), (1, -1)]:
        i0, i1 = max(0, -di), nx - max(0, di)
        j0, j1 = max(0, -dj), ny - max(0, dj)
        a = index[i0:i1, j0:j1]
        b = index[i0 + di : i1 + di, j0 + dj : j1 + dj]
        both = grid.free[i0:i1, j0:j1] & grid.free[i0 + di : i1 + di, j0 + dj : j1 + dj]
        rows.append(a[both])
        cols.append(b[both])
        weights.append(np.full(both.sum(), grid.resolution * np.hypot(di, dj)))
    graph = coo_array(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
        shape=(nx * ny, nx * ny),
    )
    costs = dijkstra(graph, directed=False, indices=int(index[tuple(start_cell)]))
    return float(costs[index[tuple(goal_cell)]])


def _check_grid_path(planning, world: World2D, resolution: float = 0.1) -> None:
    grid = world.occupancy_grid(resolution, conservative=True)
    problem = PlanningProblem.from_world(world)
    result = _solved(problem, planning.grid_search(grid, world.start, world.goal), "grid_search")
    centres = result.waypoints[1:-1]
    assert len(centres) >= 1, "grid_search must pass through the cell centres"
    cells = np.floor((centres - grid.lower) / grid.resolution).astype(int)
    assert np.allclose(grid.cell_center(cells), centres, atol=1e-9), (
        "the waypoints between start and goal must be cell centres"
    )
    steps = np.abs(np.diff(cells, axis=0))
    assert np.all(steps.max(axis=1) == 1), "consecutive cells must be neighbours (8-connected)"
    assert np.all(grid.free[tuple(cells.T)]), "the path passes through an occupied cell"
    s, g = grid.cell_of(world.start), grid.cell_of(world.goal)
    assert np.array_equal(cells[0], s) and np.array_equal(cells[-1], g), (
        "the first and last cell centres must be those of the start and goal cells"
    )
    optimum = _optimal_grid_cost(grid, s, g)
    cost = Path(centres).length()
    assert cost <= optimum + 1e-6, (
        f"the path through the cell centres costs {cost:.4f}, the shortest costs {optimum:.4f}: "
        "is the heuristic admissible, and are nodes closed only when popped?"
    )


@pytest.mark.points(3)
@pytest.mark.time_limit(20)
def test_grid_search_is_optimal(planning):
    _check_grid_path(planning, make_world("maze"))


@pytest.mark.points(1)
@pytest.mark.time_limit(20)
def test_grid_search_reports_no_path(planning):
    walls = [
        Rect((7, 7), (9, 7.3)),
        Rect((7, 8.7), (9, 9)),
        Rect((7, 7.3), (7.3, 8.7)),
        Rect((8.7, 7.3), (9, 8.7)),
    ]
    world = World2D((0, 0), (10, 10), walls, "walled_goal", start=(1, 1), goal=(8, 8))
    result = planning.grid_search(world.occupancy_grid(0.1, conservative=True), (1, 1), (8, 8))
    assert result is None, (
        f"the goal is walled in, so grid_search must return None, got {type(result).__name__}"
    )


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(30)
def test_grid_search_other_worlds(planning):
    _check_grid_path(planning, make_world("forest", 7))
    _check_grid_path(planning, make_world("polygons"), resolution=0.05)


# -------------------------------------------------------------------- PRM
def _check_roadmap(planning, problem: PlanningProblem, n_samples: int, k: int) -> None:
    nodes, edges = planning.prm_roadmap(problem, np.random.default_rng(3), n_samples, k)
    nodes = returned_array(nodes, "prm_roadmap (nodes)", (None, problem.dof))
    edges = returned_array(edges, "prm_roadmap (edges)", (None, 2))
    assert 0.3 * n_samples <= len(nodes) <= n_samples, (
        f"prm_roadmap returned {len(nodes)} nodes from {n_samples} samples"
    )
    bad = np.flatnonzero(~problem.is_valid_batch(nodes))
    assert not len(bad), f"roadmap nodes {bad[:5].tolist()} are invalid: keep valid samples only"
    assert np.all(edges == np.round(edges)), "edges must hold integer node indices"
    edges = edges.astype(int)
    assert edges.min(initial=0) >= 0 and edges.max(initial=0) < len(nodes), (
        "edges must index the returned nodes"
    )
    _, neighbours = cKDTree(nodes).query(nodes, k=k + 1)
    candidates = {(min(i, int(j)), max(i, int(j))) for i, row in enumerate(neighbours) for j in row}
    candidates = {pair for pair in candidates if pair[0] != pair[1]}
    given = {(min(a, b), max(a, b)) for a, b in edges.tolist()}
    stray = given - candidates
    assert not stray, f"edges {sorted(stray)[:3]} do not join k-nearest neighbours (k = {k})"
    for a, b in sorted(given):
        hit = problem.first_invalid_on_edge(nodes[a], nodes[b], problem.resolution / 4, exact=True)
        assert hit is None, f"roadmap edge {a}–{b} collides at q = {hit[1].round(3).tolist()}"
    valid = [pair for pair in candidates if problem.edge_valid(nodes[pair[0]], nodes[pair[1]])]
    assert len(given) >= 0.9 * len(valid), (
        f"the roadmap keeps {len(given)} edges, but {len(valid)} of the k-nearest connections "
        "are valid: connect each node to its k nearest neighbours"
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(30)
def test_prm_roadmap_edges_are_valid(planning):
    _check_roadmap(planning, _problem("forest"), n_samples=200, k=8)


@pytest.mark.points(2)
@pytest.mark.time_limit(60)
def test_prm_finds_paths(planning):
    _most_seeds(planning.prm, _problem("forest"), "prm", needed=4, n_samples=250, k=10)
    _most_seeds(planning.prm, _problem("maze"), "prm", needed=3, n_samples=300, k=10)


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(60)
def test_prm_other_worlds(planning):
    _check_roadmap(planning, _problem("polygons"), n_samples=150, k=6)
    _most_seeds(planning.prm, _problem("local_minimum"), "prm", needed=4, n_samples=300)


# -------------------------------------------------------------------- RRT
@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_steer(planning):
    q_from, q_to = np.array([1.0, 2.0, 3.0]), np.array([4.0, 6.0, 3.0])  # 5 apart
    got = returned_array(planning.steer(q_from, q_to, 2.0), "steer", (3,))
    np.testing.assert_allclose(got, [2.2, 3.6, 3.0], atol=1e-9, err_msg="steer by 2 of 5")
    got = returned_array(planning.steer(q_from, q_to, 7.0), "steer", (3,))
    np.testing.assert_allclose(got, q_to, atol=1e-12, err_msg="within reach, steer gives q_to")


def _check_steps(paths: dict[int, Path], step_size: float, function: str) -> None:
    for seed, path in paths.items():
        longest = float(np.linalg.norm(np.diff(path.waypoints, axis=0), axis=1).max(initial=0))
        assert longest <= step_size + 1e-9, (
            f"{function} (seed {seed}) has a segment of length {longest:.3f} > step_size "
            f"{step_size}: every tree edge is one steer step"
        )


@pytest.mark.points(3)
@pytest.mark.time_limit(60)
def test_rrt_finds_valid_paths(planning):
    for world in ("maze", "forest"):
        paths = _most_seeds(planning.rrt, _problem(world), "rrt", needed=4, step_size=0.5)
        _check_steps(paths, 0.5, "rrt")


@pytest.mark.points(1)
@pytest.mark.time_limit(30)
def test_rrt_is_deterministic(planning):
    problem = _problem("forest")
    first, again, other = (
        _solved(problem, planning.rrt(problem, np.random.default_rng(seed)), f"rrt (seed {seed})")
        for seed in (11, 11, 12)
    )
    assert np.array_equal(first.waypoints, again.waypoints), (
        "rrt gave two different paths for the same seed: draw every random number from rng"
    )
    assert not np.array_equal(first.waypoints, other.waypoints), (
        "rrt gave the same path for two seeds: sample with the rng you are given"
    )


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(60)
def test_rrt_other_worlds(planning):
    for world, step in (("polygons", 0.4), ("local_minimum", 0.6)):
        paths = _most_seeds(planning.rrt, _problem(world), "rrt", needed=4, step_size=step)
        _check_steps(paths, step, "rrt")


# ------------------------------------------------------------ RRT-Connect
@pytest.mark.points(2)
@pytest.mark.time_limit(60)
def test_rrt_connect_2d(planning):
    _most_seeds(planning.rrt_connect, _problem("narrow_gap"), "rrt_connect", needed=5)


def _franka_paths(planning, problem: PlanningProblem, seeds, step_size: float = 0.5) -> None:
    for seed in seeds:
        result = planning.rrt_connect(
            problem, np.random.default_rng(seed), step_size=step_size, max_iterations=5000
        )
        _solved(problem, result, f"rrt_connect (seed {seed})")


@pytest.mark.points(3)
@pytest.mark.time_limit(120)
def test_rrt_connect_franka(planning):
    for scene in ("table_clutter", "shelf", "narrow_passage"):
        _franka_paths(planning, franka_problem(scene), seeds=(0, 1))


@pytest.mark.points(3)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(120)
def test_rrt_connect_franka_other_scene(planning):
    obstacles = [
        Box((0.5, 0.0, 0.42), (0.12, 0.015, 0.17), name="fence"),
        Sphere((0.62, 0.0, 0.66), 0.07, name="lamp"),
    ]
    problem = franka_problem("table_clutter", arm=labkit.load_arm("table", obstacles))
    _franka_paths(planning, problem, seeds=(5, 6, 7), step_size=0.4)


# ------------------------------------------------------------------ RRT*
@pytest.mark.points(3)
@pytest.mark.time_limit(120)
def test_rrt_star_cost_never_increases(planning):
    problem = _problem("forest", resolution=0.1)
    improved = 0
    for seed in (0, 1):
        costs = []
        for iterations in (250, 500, 1000):
            result = planning.rrt_star(
                problem, np.random.default_rng(seed), max_iterations=iterations
            )
            if result is None:
                costs.append(np.inf)
                continue
            costs.append(_solved(problem, result, f"rrt_star ({iterations} iterations)").length())
        assert np.isfinite(costs[-1]), f"rrt_star found no path in 1000 iterations (seed {seed})"
        assert all(b <= a + 1e-9 for a, b in zip(costs[:-1], costs[1:], strict=True)), (
            f"with seed {seed} the path lengths after 250, 500, 1000 iterations are "
            f"{np.round(costs, 3).tolist()}: more iterations must never give a longer path "
            "(run all iterations, return the cheapest goal connection, and draw random numbers "
            "iteration by iteration so that a shorter run repeats the start of a longer one)"
        )
        finite = [cost for cost in costs if np.isfinite(cost)]
        improved += finite[-1] < finite[0] - 1e-6
    assert improved, "more iterations never shortened the path: is the tree rewired?"


@pytest.mark.points(2)
@pytest.mark.time_limit(120)
def test_rrt_star_beats_rrt(planning):
    problem = _problem("polygons", resolution=0.1)
    star, plain = [], []
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        star.append(
            _solved(problem, planning.rrt_star(problem, rng, max_iterations=800), "rrt_star")
        )
        plain.append(_solved(problem, planning.rrt(problem, np.random.default_rng(seed)), "rrt"))
    star_mean = np.mean([p.length() for p in star])
    plain_mean = np.mean([p.length() for p in plain])
    assert star_mean <= 0.95 * plain_mean, (
        f"over {len(SEEDS)} seeds rrt_star's paths average {star_mean:.2f}, rrt's {plain_mean:.2f}: "
        "RRT* should be clearly shorter (choose the cheapest parent, then rewire)"
    )


# -------------------------------------------------------------- shortcut
def _staircase(world: World2D) -> Path:
    """The grader's own valid but jagged path: 4-connected grid steps through free cells."""
    grid = world.occupancy_grid(0.1, conservative=True)
    nx, ny = grid.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    rows, cols = [], []
    for di, dj in [(1, 0), (0, 1)]:
        a, b = index[: nx - di, : ny - dj], index[di:, dj:]
        both = grid.free[: nx - di, : ny - dj] & grid.free[di:, dj:]
        rows.append(a[both])
        cols.append(b[both])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_array((np.ones(len(rows)), (rows, cols)), shape=(nx * ny, nx * ny))
    s, g = (int(index[tuple(grid.cell_of(p))]) for p in (world.start, world.goal))
    _, predecessors = dijkstra(graph, directed=False, indices=s, return_predecessors=True)
    chain = [g]
    while chain[-1] != s:
        chain.append(int(predecessors[chain[-1]]))
    cells = np.stack(np.unravel_index(chain[::-1], (nx, ny)), axis=1)
    return Path(np.vstack([world.start, grid.cell_center(cells), world.goal]))


def _check_shortcut(planning, world: World2D) -> tuple[float, float]:
    problem = PlanningProblem.from_world(world)
    path = _staircase(world)
    assert not planner_problems(problem, path, "the grader's staircase")
    result = planning.shortcut(
        problem, Path(path.waypoints.copy()), np.random.default_rng(0), iterations=300
    )
    _solved(problem, result, "shortcut")
    assert result.length() <= path.length() + 1e-9, (
        f"shortcut made the path longer on {world.name!r}: {path.length():.3f} → "
        f"{result.length():.3f}"
    )
    return path.length(), result.length()


@pytest.mark.points(2)
@pytest.mark.time_limit(60)
def test_shortcut_shortens_and_stays_valid(planning):
    before, after = np.array(
        [_check_shortcut(planning, make_world(w)) for w in ("forest", "maze")]
    ).T
    assert sum(after) <= 0.9 * sum(before), (
        f"shortcut shortened staircase paths of total length {sum(before):.2f} only to "
        f"{sum(after):.2f}: try straight edges between points of the path"
    )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(60)
def test_shortcut_other_worlds(planning):
    before, after = _check_shortcut(planning, make_world("polygons"))
    assert after <= 0.9 * before, (
        f"shortcut shortened the path only from {before:.2f} to {after:.2f}"
    )
