"""Graded tests of the planning topic: grid search, PRM, RRT, RRT-Connect, RRT*, shortcutting.

Every returned path is re-checked by the grader's own problem with
:func:`labkit.planning.verify_path`, on the exact obstacles and at a quarter of
the resolution the planner used; start, goal and bounds are checked too. The
planners get a copy of the problem, so nothing they change in it can move the
start or goal the grader checks against. Optimal costs come from the grader's
own Dijkstra (``scipy``). Stochastic planners run with fixed seeds; where a
correct planner can fail by chance a test asks for most seeds, not all.

A test of a tree planner runs with the grader's ``steer`` in the submission's
(:func:`~labkit.grading.checks.graded_with`), so a wrong ``steer`` costs its own
test only. ``prm`` builds on the submission's ``prm_roadmap`` (a problem cannot
cross to the grader's side): it checks that one first, so a wrong roadmap is named
as the cause: "fix prm_roadmap first (test_prm_roadmap_edges_are_valid fails): ...".
"""

from __future__ import annotations

import copy
import functools

import numpy as np
import pytest
from scipy.sparse import coo_array
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

import labkit
from labkit.grading.checks import fmt, graded_with, prerequisite, returned_array
from labkit.planning import Path, PlanningProblem, franka_problem, planner_problems
from labkit.world2d import OccupancyGrid, Rect, World2D, make_world

# Time limits are about 5x what the reference needs when graded in the student worker (2 shared
# cores, load 4: 0.1-9.4 s per test), at least 10 s.


@pytest.fixture
def planning():
    """The implementation being graded (``LABKIT_SUBMISSION``)."""
    return labkit.exercise("planning")


def _problem(world: str, seed: int = 0, resolution: float = 0.1) -> PlanningProblem:
    return PlanningProblem.from_world(make_world(world, seed), resolution=resolution)


def _copy(problem: PlanningProblem) -> PlanningProblem:
    """The problem a planner gets: its own start, goal and bounds (the grader keeps the originals)."""
    given = copy.copy(problem)
    for name in ("lower", "upper", "start", "goal"):
        setattr(given, name, getattr(problem, name).copy())
    return given


def _solved(problem: PlanningProblem, result: object, function: str) -> Path:
    """``result`` if it is a valid path, else an AssertionError with the grader's findings."""
    problems = planner_problems(problem, result, function)
    if problems and isinstance(result, Path) and _moved_end(problem, result.waypoints):
        problems.insert(
            1,
            "  (the first or last waypoint moved: a tree's root changes when its array is "
            "changed in place after it was added, e.g. by a steer that writes into q_from — "
            "np.asarray does not copy)",
        )
    assert not problems, "\n".join(problems)
    return result


def _moved_end(problem: PlanningProblem, waypoints) -> bool:
    """Whether the path begins away from the start or ends away from the goal (and is not
    simply reversed)."""
    try:
        ends = np.array(waypoints, dtype=float)[[0, -1]]
    except (TypeError, ValueError, IndexError):
        return False
    if ends.shape != (2, problem.dof):
        return False
    off = np.linalg.norm(ends - [problem.start, problem.goal], axis=1)
    reversed_ = np.linalg.norm(ends - [problem.goal, problem.start], axis=1)
    return bool(off.max() > 1e-6 and reversed_.max() > 1e-6)


def _most_seeds(planner, problem: PlanningProblem, function: str, seeds, needed: int, **kwargs):
    """Run ``planner`` on ``seeds``: every path must be valid and at least ``needed`` found."""
    paths = {}
    for seed in seeds:
        result = planner(_copy(problem), np.random.default_rng(seed), **kwargs)
        if result is not None:
            paths[seed] = _solved(problem, result, f"{function} (seed {seed})")
    assert len(paths) >= needed, (
        f"{function} found a path on {problem.name!r} for {len(paths)} of {len(seeds)} seeds "
        f"({kwargs}); a correct planner finds one for at least {needed}"
    )
    return paths


# ------------------------------------------------------------ grid search
def _grid_costs(grid: OccupancyGrid, start_cell, moves) -> np.ndarray:
    """The grader's shortest centre-to-centre costs from ``start_cell`` over ``moves``
    (Dijkstra on the free cells), as an (nx, ny) array."""
    nx, ny = grid.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, weights = [], [], []
    for di, dj in moves:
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
    return costs.reshape(nx, ny)


EIGHT = [(1, 0), (0, 1), (1, 1), (1, -1)]
FOUR = [(1, 0), (0, 1)]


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
    optimum = float(_grid_costs(grid, s, EIGHT)[tuple(g)])
    cost = Path(centres).length()
    if cost <= optimum + 1e-6:
        return
    if not np.any(steps.sum(axis=1) == 2):
        four = float(_grid_costs(grid, s, FOUR)[tuple(g)])
        raise AssertionError(
            f"on {world.name!r} the path through the cell centres costs {cost:.4f}, the shortest "
            f"costs {optimum:.4f}, and it never moves diagonally (the best path without diagonal "
            f"moves costs {four:.4f}): grid_search must consider all 8 neighbouring cells, "
            "diagonal moves included"
        )
    raise AssertionError(
        f"on {world.name!r} the path through the cell centres costs {cost:.4f}, the shortest "
        f"costs {optimum:.4f}: revisit what A* orders its frontier by, whether the heuristic "
        "can overestimate, and when a cell is closed (only when it is popped)"
    )


@pytest.mark.points(3)
@pytest.mark.time_limit(10)
def test_grid_search_is_optimal(planning):
    """grid_search finds the shortest 8-connected path in the maze"""
    _check_grid_path(planning, make_world("maze"))


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_grid_search_reports_no_path(planning):
    """grid_search returns None when the goal is walled in"""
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
@pytest.mark.time_limit(10)
def test_grid_search_other_worlds(planning):
    """grid_search is optimal in the forest and among polygons"""
    _check_grid_path(planning, make_world("forest", 7))
    _check_grid_path(planning, make_world("polygons"), resolution=0.05)


# -------------------------------------------------------------------- PRM
def _check_roadmap(planning, problem: PlanningProblem, n_samples: int, k: int) -> None:
    nodes, edges = planning.prm_roadmap(_copy(problem), np.random.default_rng(3), n_samples, k)
    nodes = returned_array(nodes, "prm_roadmap (nodes)", (None, problem.dof))
    edges = returned_array(edges, "prm_roadmap (edges)", (None, 2))
    # valid share of uniform samples: forest 0.77, polygons 0.86 (20000 samples)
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
        assert hit is None, (
            f"roadmap edge {a}–{b} collides at q = {fmt(hit[1], 3)}: keep only the "
            "connections whose straight edge is collision-free"
        )
    valid = [pair for pair in candidates if problem.edge_valid(nodes[pair[0]], nodes[pair[1]])]
    # the reference keeps every valid k-nearest connection (1.0); 0.9 leaves room for ties
    assert len(given) >= 0.9 * len(valid), (
        f"the roadmap keeps {len(given)} edges, but {len(valid)} of the k-nearest connections "
        "are valid: connect each node to its k nearest neighbours"
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_prm_roadmap_edges_are_valid(planning):
    """prm_roadmap keeps valid nodes and the valid k-nearest edges"""
    _check_roadmap(planning, _problem("forest"), n_samples=200, k=8)


@pytest.mark.points(2)
@pytest.mark.time_limit(25)
def test_prm_finds_paths(planning):
    """prm finds valid paths in the forest and the maze"""
    with prerequisite("prm_roadmap", "test_prm_roadmap_edges_are_valid"):
        _check_roadmap(planning, _problem("forest"), n_samples=60, k=6)
    # success of the reference: forest 40 of 40 seeds, maze 38 of 40 (fails on 31, 36)
    _most_seeds(planning.prm, _problem("forest"), "prm", range(4), 3, n_samples=150, k=10)
    _most_seeds(planning.prm, _problem("maze"), "prm", range(3), 2, n_samples=300, k=15)


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(25)
def test_prm_other_worlds(planning):
    """prm_roadmap and prm work among polygons and around a cup"""
    _check_roadmap(planning, _problem("polygons"), n_samples=150, k=6)
    _most_seeds(planning.prm, _problem("local_minimum"), "prm", range(4), 3, n_samples=300)


# -------------------------------------------------------------------- RRT
def _steer(planning, q_from, q_to, step_size: float) -> np.ndarray:
    start, end = np.array(q_from, dtype=float), np.array(q_to, dtype=float)
    result = returned_array(planning.steer(start, end, step_size), "steer", np.shape(q_from))
    # what steer does to its arguments comes back from the student's process
    assert np.array_equal(start, q_from) and np.array_equal(end, q_to), (
        f"steer({fmt(q_from)}, {fmt(q_to)}, {step_size}) changed its arguments to {fmt(start)} "
        f"and {fmt(end)}: in a planner q_from is a node of the tree, so the node itself would "
        "move. Return a new array (np.asarray does not copy)"
    )
    return result


def _check_steer(planning) -> None:
    q_from, q_to = np.array([1.0, 2.0, 3.0]), np.array([4.0, 6.0, 3.0])  # 5 apart
    got = _steer(planning, q_from, q_to, 2.0)
    step = got - q_from
    length, along = float(np.linalg.norm(step)), float(step @ (q_to - q_from)) / 5
    if not np.allclose(got, [2.2, 3.6, 3.0], atol=1e-9):
        if along < 0:
            why = "it moves away from q_to: check the direction of the step"
        elif abs(length - 2.0) > 1e-6:
            why = f"the step has length {length:.4g}, not step_size 2: scale the direction"
        else:
            why = "the step of length 2 does not point at q_to"
        raise AssertionError(
            f"steer({fmt(q_from)}, {fmt(q_to)}, 2.0) (5 apart) gave {fmt(got)}, expected "
            f"[2.2, 3.6, 3.0]: {why}"
        )
    got = _steer(planning, q_from, q_to, 7.0)
    assert np.allclose(got, q_to, atol=1e-12), (
        f"steer({fmt(q_from)}, {fmt(q_to)}, 7.0) gave {fmt(got)}: within step_size of q_from, "
        "steer returns q_to itself"
    )
    got = _steer(planning, [0.0, 0.0], [3.0, 4.0], 1.0)
    assert np.allclose(got, [0.6, 0.8], atol=1e-9), (
        f"steer([0, 0], [3, 4], 1.0) gave {fmt(got)}, expected [0.6, 0.8]"
    )


def _grader_steer(q_from, q_to, step_size: float) -> np.ndarray:
    start, end = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    gap = float(np.linalg.norm(end - start))
    return end.copy() if gap <= step_size else start + (step_size / gap) * (end - start)


def _graded_with_steer(planning):
    """The trees are graded with the grader's steer where the submission's fails its check:
    a wrong steer costs test_steer only."""
    return graded_with(planning, {"steer": _check_steer}, steer=_grader_steer)


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_steer(planning):
    """steer takes one step of at most step_size towards q_to"""
    _check_steer(planning)


def _check_steps(paths: dict[int, Path], step_size: float, function: str) -> None:
    for seed, path in paths.items():
        longest = float(np.linalg.norm(np.diff(path.waypoints, axis=0), axis=1).max(initial=0))
        assert longest <= step_size + 1e-9, (
            f"{function} (seed {seed}) has a segment of length {longest:.3f} > step_size "
            f"{step_size}: every tree edge is one steer step, the one to the goal too"
        )


@pytest.mark.points(3)
@pytest.mark.time_limit(20)
def test_rrt_finds_valid_paths(planning):
    """rrt finds valid paths of short steps in the maze and the forest"""
    with _graded_with_steer(planning):
        # the reference finds a path for 20 of 20 seeds in both worlds
        for world in ("maze", "forest"):
            paths = _most_seeds(planning.rrt, _problem(world), "rrt", range(4), 3, step_size=0.5)
            _check_steps(paths, 0.5, "rrt")


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_rrt_is_deterministic(planning):
    """rrt draws its random numbers from the rng it is given"""
    with _graded_with_steer(planning):
        problem = _problem("forest")
        first, again, other = (
            _solved(
                problem,
                planning.rrt(_copy(problem), np.random.default_rng(seed)),
                f"rrt (seed {seed})",
            )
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
@pytest.mark.time_limit(10)
def test_rrt_other_worlds(planning):
    """rrt works among polygons and around a cup, with other step sizes"""
    with _graded_with_steer(planning):
        for world, step in (("polygons", 0.4), ("local_minimum", 0.6)):
            paths = _most_seeds(planning.rrt, _problem(world), "rrt", range(4), 3, step_size=step)
            _check_steps(paths, step, "rrt")


# ------------------------------------------------------------ RRT-Connect
@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_rrt_connect_2d(planning):
    """rrt_connect finds valid paths through a narrow gap"""
    with _graded_with_steer(planning):
        # the reference finds a path for 19 of 20 seeds (not seed 9)
        _most_seeds(planning.rrt_connect, _problem("narrow_gap"), "rrt_connect", range(4), 3)


def _franka_paths(planning, problem: PlanningProblem, seeds, step_size: float = 0.5) -> None:
    for seed in seeds:
        result = planning.rrt_connect(
            _copy(problem), np.random.default_rng(seed), step_size=step_size, max_iterations=5000
        )
        _solved(problem, result, f"rrt_connect (seed {seed})")


@pytest.mark.points(3)
@pytest.mark.time_limit(30)  # 12 s was exceeded once on 2 cores under a load average of 6
def test_rrt_connect_franka(planning):
    """rrt_connect plans for the Franka at a table, a shelf and a wall"""
    with _graded_with_steer(planning):
        for scene in ("table_clutter", "shelf", "narrow_passage"):
            _franka_paths(planning, franka_problem(scene), seeds=(0, 1))


@pytest.mark.points(3)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_rrt_connect_franka_other_scene(planning):
    """rrt_connect plans for the Franka past a fence and a lamp"""
    from labkit.robots.scenes import Box, Sphere  # this scene is known to the hidden test only

    with _graded_with_steer(planning):
        obstacles = [
            Box((0.5, 0.0, 0.42), (0.12, 0.015, 0.17), name="fence"),
            Sphere((0.62, 0.0, 0.66), 0.07, name="lamp"),
        ]
        problem = franka_problem("table_clutter", arm=labkit.load_arm("table", obstacles))
        _franka_paths(planning, problem, seeds=(5, 6, 7), step_size=0.4)


# ------------------------------------------------------------------ RRT*
def _same_answer(a: object, b: object) -> bool:
    if a is None or b is None:
        return a is b
    return np.array_equal(a.waypoints, b.waypoints)


@pytest.mark.points(2)
@pytest.mark.time_limit(15)
def test_rrt_star_cost_never_increases(planning):
    """rrt_star's path never gets longer with more iterations"""
    with _graded_with_steer(planning):
        problem = _problem("forest")
        for seed in (0, 1):
            runs = {}
            for iterations in (250, 500, 1000):
                result = planning.rrt_star(
                    _copy(problem), np.random.default_rng(seed), max_iterations=iterations
                )
                if result is not None:
                    _solved(problem, result, f"rrt_star ({iterations} iterations, seed {seed})")
                runs[iterations] = result
            again = planning.rrt_star(
                _copy(problem), np.random.default_rng(seed), max_iterations=500
            )
            assert _same_answer(runs[500], again), (
                f"rrt_star gave two different paths for the same seed ({seed}, 500 iterations): "
                "draw every random number from the rng you are given, in rrt_star and in every "
                "helper it calls (also one it shares with rrt), never from np.random or random"
            )
            costs = [np.inf if r is None else r.length() for r in runs.values()]
            assert np.isfinite(costs[-1]), (
                f"rrt_star found no path in 1000 iterations (seed {seed})"
            )
            assert all(b <= a + 1e-9 for a, b in zip(costs[:-1], costs[1:], strict=True)), (
                f"with seed {seed} the path lengths after 250, 500, 1000 iterations are "
                f"{np.round(costs, 3).tolist()}: more iterations must never give a longer path "
                "(run all iterations, return the cheapest goal connection, and draw random numbers "
                "iteration by iteration so that a shorter run repeats the start of a longer one)"
            )


@functools.lru_cache(maxsize=4)
def _grid_optimum(world_name: str, resolution: float) -> float:
    """Length of the shortest 8-connected path through cell centres, start and goal included."""
    world = make_world(world_name)
    grid = world.occupancy_grid(resolution, conservative=True)
    s, g = grid.cell_of(world.start), grid.cell_of(world.goal)
    ends = np.linalg.norm(grid.cell_center(np.array([s, g])) - [world.start, world.goal], axis=1)
    return float(_grid_costs(grid, s, EIGHT)[tuple(g)] + ends.sum())


@pytest.mark.points(3)
@pytest.mark.time_limit(45)
def test_rrt_star_approaches_optimum(planning):
    """rrt_star's paths come close to the shortest path (rewiring works)"""
    with _graded_with_steer(planning):
        problem = _problem("polygons")
        optimum = _grid_optimum("polygons", 0.05)  # 12.41
        lengths = []
        for seed in range(4):
            result = planning.rrt_star(
                _copy(problem), np.random.default_rng(seed), max_iterations=1200
            )
            lengths.append(_solved(problem, result, f"rrt_star (seed {seed})").length())
        ratio = float(np.mean(lengths)) / optimum
        # length / optimum after 1200 iterations, mean over seeds 0-3 (and over the 4-seed blocks
        # up to seed 19): reference 1.055 (1.037, 1.020, 1.038, 1.033), without rewiring 1.195
        # (1.127, 1.122, 1.161, 1.177), RRT's first solution 1.233: the threshold 1.09 is 0.035
        # above the worst reference block and 0.032 below the best block without rewiring
        assert ratio <= 1.09, (
            f"after 1200 iterations rrt_star's paths on {problem.name!r} average "
            f"{np.mean(lengths):.2f} over 4 seeds, {ratio:.3f}× the grid optimum {optimum:.2f}; "
            "a correct RRT* comes within 1.09×: does each new node take the cheapest parent within "
            "the radius, and are the near nodes rewired through it, with the costs of their "
            "subtrees lowered too?"
        )


# -------------------------------------------------------------- shortcut
def _staircase(world: World2D) -> Path:
    """The grader's own valid but jagged path: 4-connected grid steps through free cells."""
    grid = world.occupancy_grid(0.1, conservative=True)
    nx, ny = grid.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    rows, cols = [], []
    for di, dj in FOUR:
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
        _copy(problem), Path(path.waypoints.copy()), np.random.default_rng(0), iterations=300
    )
    _solved(problem, result, "shortcut")
    assert result.length() <= path.length() + 1e-9, (
        f"shortcut made the path longer on {world.name!r}: {path.length():.3f} → "
        f"{result.length():.3f}"
    )
    return path.length(), result.length()


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_shortcut_shortens_and_stays_valid(planning):
    """shortcut shortens jagged paths and keeps them valid"""
    before, after = np.array(
        [_check_shortcut(planning, make_world(w)) for w in ("forest", "maze")]
    ).T
    # after / before: reference 0.838 (0.842, 0.841 with seeds 1, 2), the path returned
    # unchanged 1.0; the threshold 0.9 is 0.058 above the reference
    assert sum(after) <= 0.9 * sum(before), (
        f"shortcut shortened staircase paths of total length {sum(before):.2f} only to "
        f"{sum(after):.2f}: try straight edges between points of the path"
    )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_shortcut_other_worlds(planning):
    """shortcut shortens a jagged path among polygons"""
    before, after = _check_shortcut(planning, make_world("polygons"))
    # after / before: reference 0.759 (0.757, 0.755 with seeds 1, 2), unchanged 1.0
    assert after <= 0.9 * before, (
        f"shortcut shortened the path only from {before:.2f} to {after:.2f}"
    )
