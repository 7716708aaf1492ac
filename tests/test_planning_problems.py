"""``labkit.planning.planner_problems``: what a planner returned, in words a student can act on."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.planning import Path, PlanningProblem, planner_problems
from labkit.world2d import make_world

#: a valid path through the maze by hand: up beside wall_1, between stub_1 and wall_2, over
#: wall_3, down past stub_2 on its right
MAZE_PATH = [(1, 1), (1, 8), (4.2, 8), (4.2, 2), (6, 2), (6, 8), (9.6, 8), (9.6, 1), (9, 1)]


@pytest.fixture(scope="module")
def maze() -> PlanningProblem:
    return PlanningProblem.from_world(make_world("maze"), resolution=0.1)


def test_planner_problems_say_what_is_wrong(maze):
    good = Path(np.array(MAZE_PATH, dtype=float))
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
