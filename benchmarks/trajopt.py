"""Trajectory planning and optimisation: the reference solutions against peers, in one run.

Part 1 of the topic (the Franka optimisers follow with part 2):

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

Times are wall times on a shared machine, the best of ``--repeats`` runs; compare the
ratios, which come from the same run.

Usage: python benchmarks/trajopt.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path as FilePath

import casadi as ca
import mujoco
import numpy as np
from scipy.optimize import minimize

ROOT = FilePath(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # `solutions` is not an installed package

import labkit  # noqa: E402
import solutions.trajopt as reference  # noqa: E402
from labkit.trajopt import Disc, PlanarProblem  # noqa: E402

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per measurement (best kept)")
    args = parser.parse_args()
    cartesian(args.repeats)
    planar(args.repeats)


if __name__ == "__main__":
    main()
