"""Regenerate the stored warm starts of the Franka trajectory problems: the library's
(:data:`labkit.trajopt.franka.PROBLEMS`, into ``labkit/trajopt/data/warm_starts.npz``) and
the hidden tests' own (each :class:`~labkit.trajopt.franka.FrankaTrajectory` of
``tests/graded/test_trajopt.py``, into the file its ``warm_starts`` names, under
``tests/graded/hidden_data/``).

For each problem: RRT-Connect and random shortcutting of the reference planner
(``solutions.planning``, seeds fixed) on the problem's scene and query, the path resampled
by arc length to ``knots + 1`` knots with the quintic rest-to-rest profile
``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` (so the warm start starts and stops at rest, as the
trajectory model does). Not released to students (it imports the solutions).

    .venv/bin/python scripts/make_warm_starts.py
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import solutions.planning as reference  # noqa: E402
from labkit.planning import PlanningProblem  # noqa: E402
from labkit.trajopt.franka import (  # noqa: E402
    PROBLEMS,
    WARM_STARTS,
    FrankaTrajectory,
    resample_by_arc_length,
    scene_arm,
)

GRADED = Path(__file__).resolve().parents[1] / "tests" / "graded" / "test_trajopt.py"


def hidden_problems() -> list[FrankaTrajectory]:
    """The problems the hidden tests define for themselves (module-level specs)."""
    spec = importlib.util.spec_from_file_location("_graded_trajopt", GRADED)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return [v for v in vars(module).values() if isinstance(v, FrankaTrajectory)]


def plan(spec: FrankaTrajectory, seed: int = 0) -> np.ndarray:
    """Waypoints (W, 7) of RRT-Connect + shortcut for problem ``spec``."""
    arm = scene_arm(spec)
    problem = PlanningProblem.from_arm(arm, spec.start, spec.goal_q)
    for attempt in range(10):
        rng = np.random.default_rng(seed + attempt)
        path = reference.rrt_connect(problem, rng)
        if path is not None:
            return reference.shortcut(problem, path, rng, iterations=200).waypoints
    raise RuntimeError(f"RRT-Connect found no path for {spec.name}")


def main() -> None:
    files: dict[Path, dict[str, np.ndarray]] = {}
    for spec in [*PROBLEMS.values(), *hidden_problems()]:
        waypoints = plan(spec)
        file = spec.warm_starts or WARM_STARTS
        files.setdefault(file, {})[spec.name] = resample_by_arc_length(waypoints, spec.knots)
        length = np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum()
        print(f"{spec.name}: {len(waypoints)} waypoints, {length:.3f} rad, {spec.duration} s")
    for file, starts in files.items():
        file.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(file, **starts)
        print(f"wrote {file}")


if __name__ == "__main__":
    main()
