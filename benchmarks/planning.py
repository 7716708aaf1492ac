"""RRT-Connect on the Franka: labkit's reference planner against OMPL's, on the same problems.

Peers, measured in the same run, interleaved per problem (the order rotates):
- ``labkit``: ``solutions.planning.rrt_connect`` (step size 0.5) on the problem
  ``PlanningProblem.from_arm(arm, start, goal, 0.05)`` gives a student: the arm's sphere
  model, edges certified free (``checker="spheres"``),
- ``labkit-mj``: the same planner with ``checker="mujoco"`` (MuJoCo's test at points
  0.05 rad apart, Euclidean; edges can graze between them),
- ``ompl``: ``ompl.geometric.RRTConnect`` (``setRange(0.5)``) through the nanobind
  bindings, its validity checker a Python callable doing MuJoCo's test (what a user would
  pick instead),
- ``ompl-sph``: the same OMPL planner with the sphere model: states checked by it, motions
  by its certified ``edge_free`` (a ``MotionValidator`` subclass).

Method. Both planners see the same MuJoCo collision test: ``mj_kinematics`` +
``mj_collision`` and "some contact has ``dist < 0``", plus the joint-limit test.
labkit runs it through ``arm.in_collision_batch`` (what its problems use); OMPL
through a per-state callback doing the identical calls on its own ``MjData``, the
cheapest per-state check we could write (no argument validation). The two are
checked to agree on random configurations before timing. OMPL checks a motion
every ``resolution x maximum extent``; the resolution is set to
``0.05 / space.getMaximumExtent()`` so both check points 0.05 rad apart, and the
count of checks on one straight edge is verified (OMPL skips the edge's first
point, labkit does not). Both get 5 s per problem (labkit through a ``SIGALRM``
interval timer that raises in the planner, so its problem stays untouched; OMPL
through ``solve(5.0)``); the time is the wall time
of the planner call only (``perf_counter``), failures counted at the time they
took. A check is one configuration tested (labkit: ``problem.checks``; OMPL:
calls of the callback).

After planning, every path is shortened with labkit's ``shortcut`` (100
iterations, same seed) so lengths compare under the same post-processing;
OMPL's own ``simplifySolution`` length is shown too. Every raw and shortened
path is re-checked with ``labkit.planning.verify_path`` at 4x finer resolution with MuJoCo,
reporting any penetration ("invalid (simpl)": raw or
shortcut paths, in brackets OMPL's simplified paths, whose B-spline smoothing is only
checked at 0.05 rad by OMPL); "deepest mm" is the deepest MuJoCo penetration over every
raw and shortcut path of the row, at the same 4x finer resolution.

Seeds: labkit's planner gets ``np.random.default_rng(seed * 1000 + pair)``; OMPL's
global seed is set once (``ompl.util.RNG.setSeed``) and each planner draws its seed from
it in turn, so OMPL's result for a problem depends on the problems run before it (a
command line gives the same numbers every run, up to the time limit). Times are wall
times on a shared machine: compare the ratios, which come from the same run. At exit
the OMPL bindings print ``nanobind: leaked ...`` lines on stderr; they are harmless.

Problems: per scene, pair 0 is the scene's ``FRANKA_QUERIES`` entry; the others
are drawn with a fixed seed: both ends uniform within the joint limits, collision
free (for the sphere model, so for MuJoCo too), the hand (``ee`` site) in the workspace in front of the robot
(0.2 <= x <= 0.8, |y| <= 0.5, 0.05 <= z <= 1.0 m, like the notebook queries), the
ends 1.5 to 4.5 rad apart (the queries are 2.6 to 3.8) and the straight edge
between them invalid, so there is something to plan.

Usage: python benchmarks/planning.py [--pairs 20] [--scenes table_clutter shelf narrow_passage]
                                     [--quick] [--seed 0] [--time-limit 5]
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from dataclasses import dataclass, field
from functools import partial
from importlib import metadata
from pathlib import Path as FilePath

import mujoco
import numpy as np

ROOT = FilePath(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # `solutions` is not an installed package

import labkit  # noqa: E402
import solutions.planning as reference  # noqa: E402
from labkit.planning import FRANKA_QUERIES, PlanningProblem, verify_path  # noqa: E402
from labkit.planning.arm_checks import sphere_model  # noqa: E402
from labkit.robots.arm import FrankaArm  # noqa: E402

try:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou
except ImportError:  # the `bench` extra
    sys.exit("benchmarks/planning.py needs OMPL: pip install 'labkit[bench]' (ompl>=2.0)")

SCENES = ("table_clutter", "shelf", "narrow_passage")
RESOLUTION = 0.05  # rad, Euclidean: labkit's default edge resolution
STEP_SIZE = 0.5  # labkit's step_size = OMPL's range
SHORTCUT_ITERATIONS = 100
WORKSPACE = (np.array([0.2, -0.5, 0.05]), np.array([0.8, 0.5, 1.0]))  # hand box, metres
DISTANCE = (1.5, 4.5)  # rad between the ends of a drawn pair


class OutOfTime(Exception):
    """Raised in labkit's planner by the interval timer once its time is up."""


@dataclass
class Run:
    """One planner on one problem."""

    solved: bool
    time: float
    checks: int
    length: float = math.nan  # raw path
    shortcut: float = math.nan  # after labkit's shortcut
    simplified: float = math.nan  # after OMPL's simplifySolution (OMPL only)
    invalid: list[str] = field(default_factory=list)  # verify_path: raw and labkit-shortcut paths
    invalid_simplified: list[str] = field(default_factory=list)  # OMPL's simplified path
    deepest: float = 0.0  # deepest MuJoCo penetration (m) of the raw and shortcut paths


# ------------------------------------------------------------ validity checks
class OmplChecker:
    """OMPL's validity callback: bounds + the same MuJoCo test as ``in_collision_batch``.

    It runs on a private ``MjData`` (fingers as in ``arm.data``) and counts its calls.
    """

    def __init__(self, arm: FrankaArm, space: ob.RealVectorStateSpace):
        self.model = arm.model
        self.data = mujoco.MjData(arm.model)
        self.data.qpos[:] = arm.data.qpos
        self.qpos = self.data.qpos[arm._qslice]
        self.space = space
        self.calls = 0

    def collides(self, q) -> bool:
        data = self.data
        self.qpos[:] = q
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_collision(self.model, data)
        # the same rule as FrankaArm: with zero geom margins any contact is a collision
        return data.ncon > 0

    def __call__(self, state) -> bool:
        self.calls += 1
        if not self.space.satisfiesBounds(state):
            return False
        return not self.collides(
            (state[0], state[1], state[2], state[3], state[4], state[5], state[6])
        )


class OmplSphereChecker:
    """OMPL's validity callback with labkit's sphere model (bounds + ``in_collision``)."""

    def __init__(self, arm: FrankaArm, space: ob.RealVectorStateSpace):
        self.model = sphere_model(arm)
        self.space = space
        self.calls = 0

    def __call__(self, state) -> bool:
        self.calls += 1
        if not self.space.satisfiesBounds(state):
            return False
        return not self.model.in_collision(
            np.array([state[0], state[1], state[2], state[3], state[4], state[5], state[6]])
        )


class OmplSphereMotions(ob.MotionValidator):
    """OMPL's motion check by the sphere model's certified ``edge_free`` (ends: the callback)."""

    def __init__(self, info: ob.SpaceInformation, checker: OmplSphereChecker):
        super().__init__(info)
        self.checker = checker

    def checkMotion(self, s1, s2, *rest) -> bool:
        a = np.array([s1[i] for i in range(7)])
        b = np.array([s2[i] for i in range(7)])
        if not self.checker(s2):
            return False
        check = self.checker.model.edge_free(a, b, resolution=RESOLUTION)
        self.checker.calls += check.checked
        return check.free


def deepest_penetration(arm: FrankaArm, waypoints, resolution: float) -> float:
    """The deepest MuJoCo contact (m, >= 0) along a path sampled every ``resolution`` rad."""
    waypoints = np.asarray(waypoints, dtype=float)
    deepest = 0.0
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        steps = max(1, math.ceil(float(np.linalg.norm(b - a)) / resolution))
        for t in np.linspace(0.0, 1.0, steps + 1):
            for _, _, depth in arm.contacts(a + t * (b - a)):
                deepest = max(deepest, -depth)
    return deepest


# ------------------------------------------------------------------- problems
def draw_pairs(arm: FrankaArm, scene: str, count: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """``count`` start/goal pairs: the scene's notebook query, then drawn ones (see the top)."""
    pairs = [tuple(np.array(q, dtype=float) for q in FRANKA_QUERIES[scene])]
    rng = np.random.default_rng([seed, SCENES.index(scene) if scene in SCENES else 99])
    probe = PlanningProblem.from_arm(arm, *pairs[0], resolution=RESOLUTION)

    def task_like() -> np.ndarray:
        while True:
            q = arm.random_configuration(rng)
            hand = arm.fk(q)[0]
            if np.all(hand >= WORKSPACE[0]) and np.all(hand <= WORKSPACE[1]):
                if probe.is_valid(q):  # valid for the spheres (and so for MuJoCo)
                    return q

    while len(pairs) < count:
        start, goal = task_like(), task_like()
        if DISTANCE[0] <= np.linalg.norm(goal - start) <= DISTANCE[1] and not probe.edge_valid(
            start, goal
        ):
            pairs.append((start, goal))
    return pairs[:count]


def ompl_setup(
    arm: FrankaArm, start, goal, spheres: bool = False
) -> tuple[og.SimpleSetup, OmplChecker | OmplSphereChecker]:
    space = ob.RealVectorStateSpace(7)
    bounds = ob.RealVectorBounds(7)
    for i in range(7):
        bounds.setLow(i, float(arm.lower[i]))
        bounds.setHigh(i, float(arm.upper[i]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    checker = OmplSphereChecker(arm, space) if spheres else OmplChecker(arm, space)
    setup.setStateValidityChecker(checker)
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(RESOLUTION / space.getMaximumExtent())
    if spheres:
        motions = OmplSphereMotions(info, checker)
        info.setMotionValidator(motions)
        checker.motions = motions  # kept alive with the checker
    planner = og.RRTConnect(info)
    planner.setRange(STEP_SIZE)
    setup.setPlanner(planner)
    ends = []
    for q in (start, goal):
        state = space.allocState()
        for i in range(7):
            state[i] = float(q[i])
        ends.append(state)
    setup.setStartAndGoalStates(*ends)
    setup.setup()
    return setup, checker


def check_fairness(arm: FrankaArm, n: int = 2000) -> tuple[float, float]:
    """Asserts both checks agree and that OMPL checks edges every 0.05 rad; µs per check."""
    rng = np.random.default_rng(12345)
    qs = rng.uniform(arm.lower, arm.upper, size=(n, 7))
    setup, checker = ompl_setup(arm, *FRANKA_QUERIES["table_clutter"])
    space, info = setup.getStateSpace(), setup.getSpaceInformation()
    states = []
    for q in qs:
        state = space.allocState()
        for i in range(7):
            state[i] = float(q[i])
        states.append(state)
    ompl_us = labkit_us = math.inf
    for _ in range(3):  # best of 3, interleaved
        started = time.perf_counter()
        ompl_flags = np.array([not checker(s) for s in states])
        ompl_us = min(ompl_us, (time.perf_counter() - started) / n * 1e6)
        started = time.perf_counter()
        labkit_flags = arm.in_collision_batch(qs)
        labkit_us = min(labkit_us, (time.perf_counter() - started) / n * 1e6)
    if not np.array_equal(ompl_flags, labkit_flags):
        raise AssertionError("the OMPL checker and arm.in_collision_batch disagree")
    # one straight free edge of 1.23 rad: OMPL checks ceil(1.23 / 0.05) = 25 points (not its
    # first), labkit's edge_points are those plus the first one
    problem = PlanningProblem.from_arm(arm, *FRANKA_QUERIES["table_clutter"], RESOLUTION)
    q_a = problem.start
    direction = np.ones(7) / math.sqrt(7)
    q_b = q_a + 1.23 * direction
    a, b = space.allocState(), space.allocState()
    for i in range(7):
        a[i], b[i] = float(q_a[i]), float(q_b[i])
    checker.calls = 0
    if not info.checkMotion(a, b):
        raise AssertionError("the probe edge should be free")
    if checker.calls != len(problem.edge_points(q_a, q_b)) - 1:
        raise AssertionError(
            f"OMPL checked {checker.calls} points on the probe edge, labkit "
            f"{len(problem.edge_points(q_a, q_b))}: the resolutions differ"
        )
    return labkit_us, ompl_us


# ------------------------------------------------------------------- planners
def waypoints_of(path: og.PathGeometric) -> np.ndarray:
    return np.array([[path.getState(k)[i] for i in range(7)] for k in range(path.getStateCount())])


def verify(problem: PlanningProblem, waypoints, label: str) -> list[str]:
    return [f"{label}: {text}" for text in verify_path(problem, waypoints)]


def judge(run: Run, arm: FrankaArm, checked: PlanningProblem, raw: np.ndarray, seed: int) -> None:
    """The same post-processing for every row: labkit's shortcut, ``verify_path`` of the raw and
    shortcut paths, and their deepest MuJoCo penetration at 4x finer resolution."""
    short = reference.shortcut(checked, raw, np.random.default_rng(seed), SHORTCUT_ITERATIONS)
    run.shortcut = short.length()
    run.invalid = verify(checked, raw, "raw") + verify(checked, short, "shortcut")
    run.deepest = max(deepest_penetration(arm, w, RESOLUTION / 4) for w in (raw, short.waypoints))


def _out_of_time(signum: int, frame: object) -> None:
    raise OutOfTime


def run_labkit(
    arm: FrankaArm,
    start,
    goal,
    seed: int,
    time_limit: float,
    checked: PlanningProblem,
    checker: str = "spheres",
) -> Run:
    problem = PlanningProblem.from_arm(arm, start, goal, RESOLUTION, checker=checker)
    rng = np.random.default_rng(seed)
    timer = hasattr(signal, "setitimer")  # else (Windows) max_iterations is the only limit
    previous = signal.signal(signal.SIGALRM, _out_of_time) if timer else None
    started = time.perf_counter()
    try:
        if timer:
            signal.setitimer(signal.ITIMER_REAL, time_limit)
        try:
            path = reference.rrt_connect(
                problem, rng, step_size=STEP_SIZE, max_iterations=10**9 if timer else 20000
            )
        finally:
            if timer:
                signal.setitimer(signal.ITIMER_REAL, 0)
    except OutOfTime:
        path = None
    finally:
        if timer:
            signal.signal(signal.SIGALRM, previous)
    elapsed = time.perf_counter() - started
    run = Run(path is not None, elapsed, problem.checks)
    if path is not None:
        run.length = path.length()
        judge(run, arm, checked, path.waypoints, seed)
    return run


def run_ompl(
    arm: FrankaArm,
    start,
    goal,
    seed: int,
    time_limit: float,
    checked: PlanningProblem,
    spheres: bool = False,
) -> Run:
    setup, checker = ompl_setup(arm, start, goal, spheres)
    checker.calls = 0
    started = time.perf_counter()
    setup.solve(time_limit)
    elapsed = time.perf_counter() - started
    solved = bool(setup.haveExactSolutionPath())
    run = Run(solved, elapsed, checker.calls)
    if solved:
        run.length = float(setup.getSolutionPath().length())
        judge(run, arm, checked, waypoints_of(setup.getSolutionPath()), seed)
        setup.simplifySolution()
        simplified = waypoints_of(setup.getSolutionPath())
        run.simplified = float(setup.getSolutionPath().length())
        run.invalid_simplified = verify(checked, simplified, "simplified")
    return run


#: the rows of the table: name → how to run it
PLANNERS = {
    "labkit": run_labkit,
    "labkit-mj": partial(run_labkit, checker="mujoco"),
    "ompl": run_ompl,
    "ompl-sph": partial(run_ompl, spheres=True),
}


# ---------------------------------------------------------------------- table
def median(values) -> float:
    values = [v for v in values if not math.isnan(v)]
    return float(np.median(values)) if values else math.nan


def _fmt(value: float, width: int) -> str:
    return f"{'-':>{width}s}" if math.isnan(value) else f"{value:{width}.2f}"


def table(title: str, runs: dict[str, list[Run]]) -> list[str]:
    rows = list(runs.values())
    count = len(rows[0])
    both = [k for k in range(count) if all(rs[k].solved for rs in rows)]
    lines = [
        f"{title}: {count} problems",
        f"{'planner':9s} {'solved':>7s} {'t med ms':>9s} {'t p90 ms':>9s} {'checks med':>10s} "
        f"{'len raw':>8s} {'len short':>9s} {'len OMPL-simpl':>14s} {'invalid (simpl)':>15s} "
        f"{'deepest mm':>10s}",
    ]
    for name, rs in runs.items():
        times = [r.time for r in rs]
        lines.append(
            f"{name:9s} {sum(r.solved for r in rs):3d}/{len(rs):<3d} "
            f"{1e3 * np.median(times):9.1f} {1e3 * np.percentile(times, 90):9.1f} "
            f"{np.median([r.checks for r in rs]):10.0f} "
            f"{_fmt(median(rs[k].length for k in both), 8)} "
            f"{_fmt(median(rs[k].shortcut for k in both), 9)} "
            f"{_fmt(median(rs[k].simplified for k in both), 14)} "
            f"{sum(bool(r.invalid) for r in rs):9d} ({sum(bool(r.invalid_simplified) for r in rs)}) "
            f"{1e3 * max(r.deepest for r in rs):10.2f}"
        )
    omp = runs["ompl"]
    for name, rs in runs.items():
        if name == "ompl":
            continue
        ratios = [a.time / b.time for a, b in zip(rs, omp, strict=True)]
        lines.append(
            f"time {name}/ompl: median of per-problem ratios {np.median(ratios):.2f} "
            f"(p10 {np.percentile(ratios, 10):.2f}, p90 {np.percentile(ratios, 90):.2f}), "
            f"ratio of medians {np.median([r.time for r in rs]) / np.median([r.time for r in omp]):.2f}"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=None, help="start/goal pairs per scene (20)")
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(FRANKA_QUERIES))
    parser.add_argument("--quick", action="store_true", help="3 pairs per scene (a smoke test)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=5.0, help="seconds per problem")
    parser.add_argument("--verbose", action="store_true", help="a line per problem")
    args = parser.parse_args()
    pairs = args.pairs if args.pairs is not None else (3 if args.quick else 20)

    ou.setLogLevel(ou.LOG_WARN)
    ou.RNG.setSeed(args.seed + 1)  # OMPL seeds every planner's RNG from this (must be > 0)
    labkit_us, ompl_us = check_fairness(labkit.load_arm("table_clutter"))
    print(
        f"RRT-Connect on the Franka: labkit (solutions.planning.rrt_connect) vs OMPL "
        f"{metadata.version('ompl')} og.RRTConnect; step/range {STEP_SIZE}, edges "
        f"checked every {RESOLUTION} rad, {args.time_limit:g} s limit, seed {args.seed}"
    )
    print(
        f"one validity check, random configurations (table_clutter): labkit in_collision_batch "
        f"{labkit_us:.1f} us/config, OMPL callback {ompl_us:.1f} us/call"
    )
    print(
        "lengths (rad) are medians over the problems both planners solved; 'len short' is after "
        f"labkit's shortcut ({SHORTCUT_ITERATIONS} iterations) for both"
    )
    print()

    everything: dict[str, list[Run]] = {name: [] for name in PLANNERS}
    for scene in args.scenes:
        arm = labkit.load_arm(scene)
        runs: dict[str, list[Run]] = {name: [] for name in PLANNERS}
        for k, (start, goal) in enumerate(draw_pairs(arm, scene, pairs, args.seed)):
            checked = PlanningProblem.from_arm(arm, start, goal, RESOLUTION)
            seed = args.seed * 1000 + k
            names = list(PLANNERS)
            order = names[k % len(names) :] + names[: k % len(names)]
            for name in order:
                runs[name].append(PLANNERS[name](arm, start, goal, seed, args.time_limit, checked))
            if args.verbose:
                print(
                    f"  {scene} {k:2d}: |goal-start| {np.linalg.norm(goal - start):.2f}  "
                    + "  ".join(
                        f"{name} {runs[name][-1].solved:d} {1e3 * runs[name][-1].time:7.1f} ms"
                        for name in PLANNERS
                    )
                )
            for name in order:
                run = runs[name][-1]
                for text in (run.invalid + run.invalid_simplified)[:1]:
                    print(f"  INVALID {name} {scene} pair {k}: {text}")
        for name in runs:
            everything[name] += runs[name]
        print("\n".join(table(scene, runs)))
        print()
    if len(args.scenes) > 1:
        print("\n".join(table("all scenes", everything)))
    bad = sum(bool(r.invalid) for r in everything["labkit"])
    sys.stdout.flush()
    if bad:
        sys.exit(f"{bad} labkit paths failed verify_path")


if __name__ == "__main__":
    main()
