"""Trajectory planning and optimisation: the reference solutions against peers, in one run.

Part 1, the planning half of the topic:

- **Cartesian lines.** ``solutions.trajopt.cartesian_line`` (damped least squares, 6-D pose
  error, warm-started from the previous target) against dm_control's
  ``utils.inverse_kinematics.qpos_from_site_pose`` (Levenberg–Marquardt on the same site,
  also warm-started, ``tol`` set to the same 1e-3 pose error) on the same lines in the
  ``table`` scene: time per target, and the worst position error and joint jump along the
  line, re-measured with MuJoCo's forward kinematics. A line that leaves the workspace is
  included: both must stop (dm_control reports ``success=False``).
- **The 2-D optimisation.** ``solutions.trajopt.optimise_planar_path`` (CasADi ``Opti``, MX,
  IPOPT) against the same programme as an ``nlpsol`` on SX (what the grader uses) and
  against SciPy's SLSQP (``scipy.optimize.minimize``, analytic gradients), from the same
  initial guesses: solve time, cost, and how far the worst point comes inside a disc's
  safety distance (m; 0 when none does).

Part 2, the Franka optimisers (issue 12)
----------------------------------------
The notebook's three problems (``labkit.trajopt.franka.SHOWN``: table_clutter, shelf,
narrow_passage; N = 50 knots, T = 3 s), each from two guesses: **cold**, the straight joint
line to the problem's goal configuration (``problem.straight_line(goal_q)``), and **warm**,
the stored RRT-Connect warm start (``warm_start(name)``). The solvers: ``solve_ipopt`` on a
``TrajectoryProgram`` (IPOPT, exact Hessians, clearance rows added in rounds), the reference
SCP loop on the same programme (``solutions.trajopt.scp``),
the reference ``chomp`` and ``stomp`` (seed 0) on one ``ObstacleCost``, and the peer,
Drake's ``KinematicTrajectoryOptimization`` (``benchmarks/drake_peer.py``: a cubic B-spline
with 20 control points, SNOPT) on the same problem, parsed from the same MJCF. Each row:
the build time (programme, cost model or Drake scene and programme: everything before the
first iteration), the solve time, its ratio to Drake's on the same problem and guess, the
iterations as the solver counts them, what the solver says, and what the grader says of
the knots (``verify_trajectory``: valid, or how many problems and the first), with the
path length (rad), integrated squared jerk (rad²/s⁵) and peak torque / limit of
``trajectory_report``. Without pydrake (CI has no ``bench`` extra) the Drake rows are
skipped with a message.

What dominates each solver's time (measured by the run: the last lines of the table split
every solve, from IPOPT's callback timers in ``IpoptResult.history``, from the
``ConvexStep`` timers for SCP, and by timing the ``ObstacleCost`` calls for CHOMP/STOMP).
Measured in one run, alone on 2 cores (all three problems, cold and warm, with Drake):

- **IPOPT** (exact Hessian and Jacobian assembled by ``TrajectoryProgram`` from small mapped
  CasADi functions, passed as callbacks; one soft-minimum row per point and obstacle):
  warm starts 0.17 / 0.27 / 0.22 s (table_clutter / shelf / narrow_passage, 20–29
  iterations, one round each), cold 0.29 / 0.86 / 0.20 s. **The issue's target, warm-started
  IPOPT or SCP within 0.3 s with every trajectory valid, is met by IPOPT.** Of its 2.0 s of
  solves the callbacks took 81 % (constraints 20 %, Jacobian 39 %, Hessian 22 %: CasADi's VM
  on the sphere centres, their Jacobians and the distances), IPOPT itself (MUMPS, line
  search) 19 %. Before the soft minimum (one row per sphere, up to 3522 rows) IPOPT itself
  was 58 % and the warm solves 0.50 / 1.64 / 0.62 s (docs/design-decisions.md, "Speed of
  the Franka solvers").
- **SCP**: linearising 46 % of 6.8 s, the QP solver (PIQP) 38 %, the true merit 15 %;
  ~10 ms a QP, 61–200 QPs, 0.54–1.75 s. The steps stay at the trust region's radius: the
  linearised clearances are good for a few centiradians only.
- **CHOMP and STOMP**: the obstacle cost, 99 % (``ObstacleCost.evaluate``,
  ``evaluate_many``); the covariant step's (N−1)-by-(N−1) solve and STOMP's sampling are
  the rest. 0.3–0.7 s and 0.8–1.8 s; the grader accepted CHOMP 4/6 (from the cold starts
  on shelf and narrow_passage it breaks a torque-rate or velocity limit), STOMP 6/6.
- **Drake** (SNOPT, 20 control points): 1.1–1.8 s, its constraint evaluations
  (``benchmarks/drake_peer.py`` measured 20–25 µs per clearance constraint and 1 ms per
  effort constraint). Our solve time over Drake's, median over the six problem × guess
  pairs: IPOPT 0.16, SCP 0.72. The grader accepted IPOPT 6/6, SCP 6/6, Drake 6/6 (SNOPT
  reports info 41, "current point cannot be improved", on five of them, at valid points).

Times are wall times on a shared machine, the best of ``--repeats`` runs (part 1) or of
``--franka-repeats`` (part 2, default 1); compare the ratios, which come from the same run.

Usage: python benchmarks/trajopt.py [--repeats 5] [--parts cartesian planar franka]
    [--scenes table_clutter shelf narrow_passage] [--starts cold warm]
    [--solvers ipopt scp chomp stomp drake] [--franka-repeats 1] [--ipopt-wall-time 120]
    [--drake-solver snopt] [--control-points 20]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path as FilePath

import casadi as ca
import mujoco
import numpy as np
from scipy.optimize import minimize

ROOT = FilePath(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # `solutions` is not an installed package

import drake_peer  # noqa: E402  (benchmarks/, next to this file)

import labkit  # noqa: E402
import solutions.trajopt as reference  # noqa: E402
from labkit.trajopt import (  # noqa: E402
    Disc,
    ObstacleCost,
    PlanarProblem,
    TrajectoryProblem,
    TrajectoryProgram,
    franka,
    solve_ipopt,
    trajectory_report,
    verify_trajectory,
)

#: (start configuration, hand displacement (m), steps) of the benchmark's lines
LINES = (
    ("home", (0.15, 0.2, -0.25), 50),
    ("home", (0.0, -0.3, -0.3), 50),
    ("reach", (-0.1, -0.3, -0.15), 40),
    ("home", (0.9, 0.0, 0.0), 50),  # leaves the workspace
)
REACH = np.array([0.4, 0.2, -0.3, -2.0, 0.1, 2.2, 0.6])


def best(fn, repeats: int):
    """(fastest wall time, last result) of ``repeats`` calls."""
    fastest, result = np.inf, None
    for _ in range(repeats):
        started = time.perf_counter()
        result = fn()
        fastest = min(fastest, time.perf_counter() - started)
    return fastest, result


def dm_control_line(physics, arm, q_start, targets, quat):
    """dm_control's IK at every target, warm-started; stops at the first failure."""
    from dm_control.utils import inverse_kinematics as ik

    joints = [f"joint{i}" for i in range(1, 8)]
    physics.data.qpos[arm.qpos_adr] = q_start
    found = []
    for target in targets:
        result = ik.qpos_from_site_pose(
            physics, "ee", target_pos=target, target_quat=quat, joint_names=joints,
            tol=1e-3, max_steps=50, inplace=True,
        )  # fmt: skip
        if not result.success:
            break
        found.append(physics.data.qpos[arm.qpos_adr].copy())
    return np.array(found).reshape(-1, 7)


def line_quality(arm, qs, targets) -> tuple[float, float]:
    """(worst hand position error in mm, largest joint change between neighbours in rad)."""
    if not len(qs):
        return np.nan, np.nan
    gaps = [np.linalg.norm(arm.fk(q)[0] - t) for q, t in zip(qs, targets, strict=False)]
    jumps = np.abs(np.diff(qs, axis=0)).max(initial=0.0)
    return 1e3 * max(gaps), float(jumps)


def cartesian(repeats: int) -> None:
    from dm_control import mujoco as dm_mujoco

    arm = labkit.load_arm("table")
    physics = dm_mujoco.Physics.from_model(dm_mujoco.wrapper.MjModel(arm.model))
    print("Cartesian lines in the 'table' scene (time per target; errors re-measured by MuJoCo)")
    print(
        f"{'line':28} {'method':10} {'reached':>9} {'ms/target':>10} {'err mm':>7} {'jump rad':>9}"
    )
    ratios = []
    for start, offset, steps in LINES:
        q0 = arm.home if start == "home" else REACH
        x0, r0 = arm.fk(q0)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, r0.reshape(-1))
        goal = x0 + np.array(offset)
        label = f"{start} + {tuple(offset)}"
        t_ref, line = best(partial(reference.cartesian_line, arm, q0, goal, steps), repeats)
        targets = line.targets
        t_dm, qs_dm = best(partial(dm_control_line, physics, arm, q0, targets, quat), repeats)
        for method, seconds, qs in (
            ("labkit", t_ref, line.configurations),
            ("dm_control", t_dm, qs_dm),
        ):
            err, jump = line_quality(arm, qs, targets)
            per = 1e3 * seconds / max(len(qs), 1)
            print(
                f"{label:28} {method:10} {len(qs):>4}/{len(targets):<4} {per:10.3f} "
                f"{err:7.2f} {jump:9.3f}"
            )
        ratios.append((t_ref / max(len(line.configurations), 1)) / (t_dm / max(len(qs_dm), 1)))
    print(f"time per target labkit/dm_control: median {np.median(ratios):.2f}\n")


def planar_nlpsol(problem: PlanarProblem):
    n = problem.knots
    x = ca.SX.sym("x", 2 * (n + 1))
    p = ca.reshape(x, 2, n + 1).T
    steps = p[1:, :] - p[:-1, :]
    g = [p[0, :].T - problem.start, p[n, :].T - problem.goal]
    lbg, ubg = [0] * 4, [0] * 4
    for d in problem.discs:
        g.append(ca.sum2((p - ca.repmat(ca.DM(d.centre).T, n + 1, 1)) ** 2))
        lbg += [(d.radius + problem.safety) ** 2] * (n + 1)
        ubg += [np.inf] * (n + 1)
    if problem.max_step is not None:
        g.append(ca.sum2(steps**2))
        lbg += [0] * n
        ubg += [problem.max_step**2] * n
    solver = ca.nlpsol(
        "planar", "ipopt", {"x": x, "f": ca.sumsqr(steps), "g": ca.vertcat(*g)},
        {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}},
    )  # fmt: skip

    def solve(initial):
        return np.array(solver(x0=initial.reshape(-1), lbg=lbg, ubg=ubg)["x"]).reshape(n + 1, 2)

    return solve


def planar_slsqp(problem: PlanarProblem, initial: np.ndarray) -> np.ndarray:
    n = problem.knots
    centres = np.array([d.centre for d in problem.discs])
    reach = np.array([d.radius + problem.safety for d in problem.discs])

    def cost(x):
        steps = np.diff(x.reshape(n + 1, 2), axis=0)
        return float(np.sum(steps**2))

    def cost_grad(x):
        p = x.reshape(n + 1, 2)
        steps = np.diff(p, axis=0)
        grad = np.zeros_like(p)
        grad[1:] += 2 * steps
        grad[:-1] -= 2 * steps
        return grad.reshape(-1)

    def discs(x):
        p = x.reshape(n + 1, 2)
        return (((p[:, None] - centres[None]) ** 2).sum(axis=2) - reach**2).reshape(-1)

    def discs_jac(x):
        p = x.reshape(n + 1, 2)
        jac = np.zeros((n + 1, len(centres), n + 1, 2))
        for k in range(n + 1):
            jac[k, :, k] = 2 * (p[k] - centres)
        return jac.reshape((n + 1) * len(centres), -1)

    ends = np.concatenate([problem.start, problem.goal])
    constraints = [
        {"type": "ineq", "fun": discs, "jac": discs_jac},
        {"type": "eq", "fun": lambda x: np.concatenate([x[:2], x[-2:]]) - ends},
    ]
    if problem.max_step is not None:
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: (
                    problem.max_step**2 - (np.diff(x.reshape(n + 1, 2), axis=0) ** 2).sum(axis=1)
                ),
            }
        )
    result = minimize(
        cost, initial.reshape(-1), jac=cost_grad, constraints=constraints, method="SLSQP",
        options={"maxiter": 500, "ftol": 1e-10},
    )  # fmt: skip
    return result.x.reshape(n + 1, 2)


def planar(repeats: int) -> None:
    problems = {
        "one offset disc, N = 20": PlanarProblem(
            np.array([-2.0, 0.0]), np.array([2.0, 0.0]), (Disc((0.0, 0.3), 1.0),), 0.1, 20
        ),
        "three discs + step bound, N = 30": PlanarProblem(
            np.array([-2.0, -0.5]),
            np.array([2.0, 0.6]),
            (Disc((-0.6, 0.2), 0.5), Disc((0.7, -0.3), 0.6), Disc((0.2, 1.1), 0.3)),
            safety=0.2,
            knots=30,
            max_step=0.2,
        ),
    }
    print("The 2-D optimisation (same initial guesses; violation = worst broken constraint)")
    print(f"{'problem':34} {'guess':6} {'method':14} {'ms':>8} {'cost':>9} {'violation':>10}")
    ratios = []
    for name, problem in problems.items():
        solve_nlpsol = planar_nlpsol(problem)
        for side, label in ((1, "left"), (-1, "right")):
            guess = problem.detour_guess(side)
            rows = {
                "labkit (Opti)": best(
                    partial(reference.optimise_planar_path, problem, guess), repeats
                ),
                "nlpsol (SX)": best(partial(solve_nlpsol, guess), repeats),
                "scipy SLSQP": best(partial(planar_slsqp, problem, guess), repeats),
            }
            for method, (seconds, points) in rows.items():
                worst = max(0.0, -float(problem.clearances(points).min(initial=0.0)))
                print(
                    f"{name:34} {label:6} {method:14} {1e3 * seconds:8.1f} "
                    f"{problem.cost(points):9.4f} {worst:10.1e}"
                )
            ratios.append(rows["labkit (Opti)"][0] / rows["nlpsol (SX)"][0])
    print(f"time labkit (Opti)/nlpsol (SX): median {np.median(ratios):.2f}")


# ------------------------------------------------------------ part 2: the Franka optimisers
#: the sections of the benchmark
PARTS = ("cartesian", "planar", "franka")
#: the Franka solvers of part 2, in table order ("drake" is the peer)
SOLVERS = ("ipopt", "scp", "chomp", "stomp", "drake")
#: the initial guesses: the straight joint line to the goal configuration, the stored warm start
STARTS = ("cold", "warm")
#: characters of the grader's first message kept in the table
VERDICT_WIDTH = 90


@dataclass(frozen=True, eq=False)
class FrankaRun:
    """One solver's run on one problem from one guess: the knots ``positions`` (N+1, 7), the
    ``build_seconds`` (programme, cost model or scene: everything before the first
    iteration) and ``solve_seconds``, ``iterations`` as the solver counts them (text),
    ``says`` (the solver's own verdict) and ``split`` (label → seconds of the solve)."""

    solver: str
    start: str
    positions: np.ndarray
    build_seconds: float
    solve_seconds: float
    iterations: str
    says: str
    split: dict[str, float] = field(default_factory=dict)


class _Stopwatch:
    """Seconds per label, counting only the outermost of nested calls."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._depth = 0

    def wrap(self, label: str, function):
        def timed(*args, **kwargs):
            self._depth += 1
            started = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self._depth -= 1
                if self._depth == 0:
                    self.add(label, time.perf_counter() - started)

        return timed

    def add(self, label: str, seconds: float) -> None:
        self.seconds[label] = self.seconds.get(label, 0.0) + seconds

    def take(self) -> dict[str, float]:
        seconds, self.seconds = self.seconds, {}
        return seconds


class _TimedCosts(ObstacleCost):
    """An :class:`ObstacleCost` that records the time CHOMP and STOMP spend in it."""

    def __init__(self, problem: TrajectoryProblem, watch: _Stopwatch):
        super().__init__(problem)
        for name in ("evaluate", "evaluate_many", "value"):
            setattr(self, name, watch.wrap("obstacle cost", getattr(self, name)))


class _TimedProgram(TrajectoryProgram):
    """A :class:`TrajectoryProgram` that records the time SCP spends linearising, in the QP
    solver and in the true merit."""

    def __init__(self, problem: TrajectoryProblem, watch: _Stopwatch):
        super().__init__(problem)
        self._watch = watch
        for name in ("merit", "violation"):
            setattr(self, name, watch.wrap("merit", getattr(self, name)))

    def convex_step(self, Q, radius, penalty):
        step = super().convex_step(Q, radius, penalty)
        self._watch.add("linearise", step.seconds)
        self._watch.add("QP solver", step.qp_seconds)
        return step


def scp_function():
    """``scp(program, initial) -> ScpResult``: the reference solution's."""
    return reference.scp


def run_ipopt(program, initial, start, program_seconds, repeats, options) -> FrankaRun:
    _, result = best(partial(solve_ipopt, program, initial, options=options), repeats)
    split: dict[str, float] = {}
    for round_ in result.history:
        for label, seconds in round_.get("evaluation_seconds", {}).items():
            split[f"callback {label}"] = split.get(f"callback {label}", 0.0) + seconds
    return FrankaRun(
        "ipopt", start, result.positions, program_seconds + result.build_seconds,
        result.solve_seconds, f"{result.iterations} ({result.rounds} rd)", result.status, split,
    )  # fmt: skip


def run_scp(scp, program, watch, initial, start, program_seconds, repeats) -> FrankaRun:
    watch.take()
    seconds, result = best(partial(scp, program, initial), repeats)
    split = {k: v / repeats for k, v in watch.take().items()}
    violation = program.violation(result.positions)
    says = "feasible" if violation < 1e-9 else f"violation {violation:.2g}"
    return FrankaRun(
        "scp", start, result.positions, program_seconds, seconds,
        f"{result.qps} QP ({len(result.accepted) - 1} acc)", says, split,
    )  # fmt: skip


def run_descent(solver, problem, costs, watch, initial, start, cost_seconds, repeats):
    if solver == "chomp":
        function = partial(reference.chomp, problem, initial, costs=costs)
    else:
        function = partial(reference.stomp, problem, initial, np.random.default_rng(0), costs=costs)
    watch.take()
    seconds, iterates = best(function, repeats)
    split = {k: v / repeats for k, v in watch.take().items()}
    taken = int(np.count_nonzero(np.any(np.diff(iterates, axis=0) != 0, axis=(1, 2))))
    return FrankaRun(
        solver, start, iterates[-1], cost_seconds, seconds,
        f"{len(iterates) - 1} ({taken} moved)", "(fixed iterations)", split,
    )  # fmt: skip


def run_drake(problem, scene, initial, start, args) -> FrankaRun:
    result = drake_peer.solve_with_drake(
        problem, initial, control_points=args.control_points, solver=args.drake_solver,
        scene=scene,
    )  # fmt: skip
    return FrankaRun(
        "drake", start, result.positions, scene.build_seconds + result.build_seconds,
        result.solve_seconds, f"{result.rounds} rd", result.status,
    )  # fmt: skip


def verdict(problem: TrajectoryProblem, positions) -> str:
    """``valid``, or the grader's first message shortened and how many there are."""
    found = verify_trajectory(problem, positions)
    if not found:
        return "valid"
    first = found[0] if len(found[0]) <= VERDICT_WIDTH else found[0][: VERDICT_WIDTH - 1] + "…"
    return f"{len(found)}: {first}"


def franka_runs(name: str, args, scp) -> list[tuple[FrankaRun, object, str]]:
    """Every chosen solver from every chosen guess on problem ``name``: (run, its
    :class:`~labkit.trajopt.TrajectoryReport`, the grader's verdict), printed as they come."""
    problem = franka.trajectory_problem(name)
    guesses = {
        "cold": problem.straight_line(np.array(franka.PROBLEMS[name].goal_q)),
        "warm": franka.warm_start(name),
    }
    watch = _Stopwatch()
    program = costs = scene = None
    program_seconds = cost_seconds = 0.0
    limit = {"max_wall_time": float(args.ipopt_wall_time)}
    rows = []
    for start in args.starts:
        initial = guesses[start]
        runs: dict[str, FrankaRun] = {}
        # Drake first, so that every row of ours can print its time ratio
        for solver in sorted(args.solvers, key=lambda s: s != "drake"):
            if solver in ("ipopt", "scp") and program is None:
                began = time.perf_counter()
                program = _TimedProgram(problem, watch)
                program_seconds = time.perf_counter() - began
            if solver in ("chomp", "stomp") and costs is None:
                began = time.perf_counter()
                costs = _TimedCosts(problem, watch)
                cost_seconds = time.perf_counter() - began
            if solver == "ipopt":
                run = run_ipopt(
                    program, initial, start, program_seconds, args.franka_repeats, limit
                )
            elif solver == "scp":
                if scp is None:
                    continue
                run = run_scp(
                    scp, program, watch, initial, start, program_seconds, args.franka_repeats
                )
            elif solver in ("chomp", "stomp"):
                run = run_descent(
                    solver, problem, costs, watch, initial, start, cost_seconds,
                    args.franka_repeats,
                )  # fmt: skip
            else:
                if drake_peer.DRAKE_MISSING is not None:
                    continue
                if scene is None:
                    scene = drake_peer.drake_scene(problem.arm)
                run = run_drake(problem, scene, initial, start, args)
            runs[solver] = run
            report = trajectory_report(problem, run.positions)
            said = verdict(problem, run.positions)
            rows.append((run, report, said))
            drake = runs.get("drake")
            ratio = (
                f"{run.solve_seconds / drake.solve_seconds:7.2f}"
                if drake is not None and solver != "drake"
                else f"{'–':>7}"
            )
            print(
                f"{name:15} {start:5} {solver:6} {run.build_seconds:7.2f} "
                f"{run.solve_seconds:7.2f} {ratio} {run.iterations:18} {run.says[:30]:30} "
                f"{report.path_length:5.2f} {report.jerk:9.3g} {report.peak_torque_ratio:5.2f}  "
                f"{said}",
                flush=True,
            )
    return rows


def franka_section(args) -> None:
    scp = scp_function() if "scp" in args.solvers else None
    peer = "drake" in args.solvers
    print(
        "\nThe Franka optimisers, N = 50 knots (cold = the straight joint line to the goal "
        "configuration, warm = the stored RRT-Connect warm start; grader = verify_trajectory)"
    )
    if peer and drake_peer.DRAKE_MISSING is not None:
        print(f"Drake skipped: {drake_peer.DRAKE_MISSING}")
    elif peer:
        print(
            f"peer: Drake KinematicTrajectoryOptimization ({args.drake_solver}, "
            f"{args.control_points} control points); ×Drake = our solve time / Drake's"
        )
    print(
        f"{'scene':15} {'start':5} {'solver':6} {'build s':>7} {'solve s':>7} {'×Drake':>7} "
        f"{'iterations':18} {'solver says':30} {'rad':>5} {'jerk':>9} {'τ/τ̄':>5}  grader"
    )
    rows = []
    for name in args.scenes:
        rows += franka_runs(name, args, scp)
    solvers = [s for s in SOLVERS if any(run.solver == s for run, _, _ in rows)]
    if not solvers:
        return
    print("valid (grader): " + ", ".join(
        f"{s} {sum(said == 'valid' for run, _, said in rows if run.solver == s)}"
        f"/{sum(run.solver == s for run, _, _ in rows)}"
        for s in solvers
    ))  # fmt: skip
    if "drake" in solvers:
        medians = []
        for s in solvers:
            if s == "drake":
                continue
            ratios = _ratios(rows, s)
            if ratios:
                medians.append(f"{s} {np.median(ratios):.2f}")
        print("solve time ours/Drake: median " + ", ".join(medians))
    print("where the solve time went (sum over the runs above):")
    for s in solvers:
        total = sum(run.solve_seconds for run, _, _ in rows if run.solver == s)
        split: dict[str, float] = {}
        for run, _, _ in rows:
            if run.solver == s:
                for label, seconds in run.split.items():
                    split[label] = split.get(label, 0.0) + seconds
        if not split or total <= 0:
            continue
        rest = total - sum(split.values())
        parts = [f"{label} {100 * v / total:.0f} %" for label, v in split.items()]
        parts.append(f"{'IPOPT itself' if s == 'ipopt' else 'the rest'} {100 * rest / total:.0f} %")
        print(f"  {s:6} {total:7.1f} s: " + ", ".join(parts))


def _ratios(rows, solver: str) -> list[float]:
    """Our solve time / Drake's for ``solver``, per (scene, start) block that has both."""
    ratios, drake = [], None
    for run, _, _ in rows:
        if run.solver == "drake":
            drake = run.solve_seconds
        elif run.solver == solver and drake:
            ratios.append(run.solve_seconds / drake)
    return ratios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per measurement (best kept)")
    parser.add_argument(
        "--parts", nargs="+", default=list(PARTS), choices=PARTS, help="sections to run"
    )
    parser.add_argument("--scenes", nargs="+", default=list(franka.SHOWN), choices=franka.SHOWN)
    parser.add_argument("--starts", nargs="+", default=list(STARTS), choices=STARTS)
    parser.add_argument("--solvers", nargs="+", default=list(SOLVERS), choices=SOLVERS)
    parser.add_argument(
        "--franka-repeats", type=int, default=1, help="runs per Franka solve (best kept)"
    )
    parser.add_argument(
        "--ipopt-wall-time", type=float, default=120.0, help="IPOPT's max_wall_time a round, s"
    )
    parser.add_argument("--drake-solver", default="snopt", choices=("snopt", "ipopt"))
    parser.add_argument("--control-points", type=int, default=20, help="Drake's B-spline")
    args = parser.parse_args()
    if "cartesian" in args.parts:
        cartesian(args.repeats)
    if "planar" in args.parts:
        planar(args.repeats)
    if "franka" in args.parts:
        franka_section(args)


if __name__ == "__main__":
    main()
