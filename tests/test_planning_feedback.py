# labkit: instructor-only
# (it wraps the reference planners to make wrong ones)
"""The planning grader's feedback: wrong answers get a message that says what is wrong.

The graded test functions are called directly with small faulty "submissions"
built from the reference planners, so each fault is one change.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

import solutions.planning as reference
from labkit.planning import Path, PlanningProblem, planner_problems
from labkit.world2d import make_world
from tests.graded import test_planning as graded


@pytest.fixture(scope="module")
def maze() -> PlanningProblem:
    return PlanningProblem.from_world(make_world("maze"), resolution=0.1)


def _submission(**faulty) -> types.SimpleNamespace:
    functions = {name: getattr(reference, name) for name in reference.__all__}
    return types.SimpleNamespace(**(functions | faulty))


def test_planner_problems_say_what_is_wrong(maze):
    good = reference.rrt_connect(maze, np.random.default_rng(0))
    assert planner_problems(maze, good, "rrt") == []
    cases = {
        "returned None": None,
        "got a list (wrap the waypoints": [maze.start, maze.goal],
        "got a ndarray (wrap": np.array([maze.start, maze.goal]),
        "contain NaN": Path(np.array([maze.start, [np.nan, 1.0], maze.goal])),
        "not at the start": Path(np.vstack([maze.start + 0.5, good.waypoints])),
        "not at the goal": Path(good.waypoints[:-1]),
        "leaves the bounds": Path(np.array([maze.start, [1.0, -1.0], maze.goal])),
        "collides at t": Path(np.array([maze.start, maze.goal])),
        "shape (N, 2)": Path(np.zeros((3, 3))),
    }
    for expected, result in cases.items():
        problems = planner_problems(maze, result, "rrt")
        assert problems and expected in " ".join(problems), (expected, problems)


def test_path_through_walls_is_reported():
    def straight(problem, rng, **kwargs):
        return Path(np.array([problem.start, problem.goal]))

    with pytest.raises(AssertionError, match=r"rrt \(seed 0\) on 'maze'.*segment 0.*collides"):
        graded.test_rrt_finds_valid_paths(_submission(rrt=straight))


def test_list_instead_of_path_is_reported():
    def as_list(problem, rng, **kwargs):
        return list(reference.rrt(problem, rng, **kwargs).waypoints)

    with pytest.raises(
        AssertionError, match="must return a labkit.planning.Path or None, got a list"
    ):
        graded.test_rrt_finds_valid_paths(_submission(rrt=as_list))


def test_global_random_state_is_reported():
    def global_rng(problem, rng, **kwargs):
        return reference.rrt(problem, np.random.default_rng(), **kwargs)

    with pytest.raises(AssertionError, match="same seed: draw every random number from rng"):
        graded.test_rrt_is_deterministic(_submission(rrt=global_rng))


def test_long_steps_are_reported():
    def long_steps(problem, rng, step_size=0.5, **kwargs):
        return reference.rrt(problem, rng, step_size=2 * step_size, **kwargs)

    with pytest.raises(AssertionError, match="> step_size"):
        graded.test_rrt_finds_valid_paths(_submission(rrt=long_steps))


def test_suboptimal_grid_search_is_reported():
    def four_connected(grid, start, goal):
        # a breadth-first search over 4 neighbours: valid, but not the 8-connected optimum
        s, g = (tuple(grid.cell_of(p)) for p in (start, goal))
        parent, frontier = {s: None}, [s]
        while frontier:
            cell = frontier.pop(0)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                nxt = (cell[0] + di, cell[1] + dj)
                inside = 0 <= nxt[0] < grid.shape[0] and 0 <= nxt[1] < grid.shape[1]
                if inside and grid.free[nxt] and nxt not in parent:
                    parent[nxt] = cell
                    frontier.append(nxt)
        cells, cell = [], g
        while cell is not None:
            cells.append(cell)
            cell = parent[cell]
        return Path(np.vstack([start, grid.cell_center(np.array(cells[::-1])), goal]))

    with pytest.raises(AssertionError, match="the shortest costs"):
        graded.test_grid_search_is_optimal(_submission(grid_search=four_connected))


def test_rrt_star_without_rewiring_is_reported():
    def first_solution(problem, rng, max_iterations=2000, **kwargs):
        return reference.rrt(problem, rng, max_iterations=max_iterations)

    with pytest.raises(AssertionError, match="never shortened the path|clearly shorter"):
        graded.test_rrt_star_cost_never_increases(_submission(rrt_star=first_solution))


def test_roadmap_with_invalid_edges_is_reported():
    def unchecked(problem, rng, n_samples=300, k=10):
        nodes, _ = reference.prm_roadmap(problem, rng, n_samples, k)
        return nodes, np.array([(i, i + 1) for i in range(len(nodes) - 1)])

    with pytest.raises(AssertionError, match="do not join k-nearest neighbours|collides"):
        graded.test_prm_roadmap_edges_are_valid(_submission(prm_roadmap=unchecked))
