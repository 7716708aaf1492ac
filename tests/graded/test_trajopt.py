"""Graded tests of the trajectory topic: polynomials, time scaling, Cartesian lines, the 2-D
optimisation.

The grader evaluates every returned polynomial itself (its own powers of t, not the
library's evaluation), re-checks Cartesian configurations with MuJoCo's forward kinematics,
and solves the 2-D problem with its own IPOPT formulation (``nlpsol`` on a flat vector) from
the same initial guess. A test of a function that needs another exercise (the via points
need ``cubic_coefficients``, CHOMP and STOMP their matrices) checks that one first and, where
it is wrong, runs with the grader's own in its place, so a wrong helper costs its own tests.

The grader keeps a copy of every array it passes and compares the argument with it after
the call (``_untouched``): a function that writes into its input is told "changed its
argument … in place", and the expectations come from the grader's own data.
"""

from __future__ import annotations

import functools
import types
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import labkit
from labkit.grading.checks import fmt, graded_with, returned_array, untouched
from labkit.planning.franka import FRANKA_QUERIES
from labkit.robots.scenes import Box
from labkit.trajopt import CartesianLine, Disc, PiecewisePolynomial, PlanarProblem
from labkit.trajopt.franka import FrankaTrajectory

# Time limits are about 10x what the reference needs in the student worker (under 0.3 s per
# test on 2 shared cores), at least 10 s.


@pytest.fixture
def trajopt():
    """The implementation being graded (``LABKIT_SUBMISSION``)."""
    return labkit.exercise("trajopt")


def _untouched(module, name: str, *args, **kwargs):
    """``module.<name>(*args, **kwargs)``, failing when it writes into an array argument."""
    return untouched(module, "trajopt", name, *args, **kwargs)


def _powers(coefficients: np.ndarray, t: float, order: int) -> np.ndarray:
    """The grader's own ``order``-th derivative of ``Σ_i a_i t^i`` at ``t`` (dof,)."""
    out = np.zeros(coefficients.shape[1])
    for i in range(order, len(coefficients)):
        factor = np.prod(np.arange(i - order + 1, i + 1)) if order else 1.0
        out += factor * coefficients[i] * t ** (i - order)
    return out


_NAMES = ("position", "velocity", "acceleration")


def _check_conditions(coefficients, conditions, duration, function, hints) -> None:
    """Each (time, order, expected) condition holds to 1e-8 (relative to the data's scale)."""
    for label, t, order, expected in conditions:
        got = _powers(coefficients, t, order)
        error = np.abs(got - expected)
        scale = 1.0 + np.abs(expected)
        worst = int(np.argmax(error / scale))
        assert error[worst] <= 1e-8 * scale[worst] * max(1.0, duration**3), (
            f"{function}: the {_NAMES[order]} at t = {t:g} s ({label}) is "
            f"{got[worst]:.6g} on joint {worst}, the condition asks {expected[worst]:.6g}: "
            f"{hints[order]}"
        )


def _data(seed: int, dof: int) -> dict:
    rng = np.random.default_rng(seed)
    return {k: rng.uniform(-2, 2, dof) for k in ("q0", "qf", "v0", "vf", "a0", "af")}


_CUBIC_HINTS = (
    "a cubic has four coefficients for four conditions; the position conditions fix the "
    "polynomial's value, so check a0 and the t = T equation",
    "check a1 = v0 and the velocity equation at t = T (the derivative of t^i is i t^(i-1))",
    "",
)
_QUINTIC_HINTS = (
    "check the position equations (a0 = q0, and q(T) = Σ a_i T^i)",
    "check the velocity equations (a1 = v0, and q̇(T) = Σ i a_i T^(i-1))",
    "check the acceleration equations: q̈(0) = 2 a2, so a2 = a0 / 2, and q̈(T) = Σ i(i-1) a_i "
    "T^(i-2)",
)


def _check_cubic(trajopt, seed: int, dof: int, duration: float) -> None:
    d = _data(seed, dof)
    a = _untouched(trajopt, "cubic_coefficients", d["q0"], d["qf"], d["v0"], d["vf"], duration)
    a = returned_array(a, "cubic_coefficients", (4, dof))
    _check_conditions(
        a,
        [
            ("start", 0.0, 0, d["q0"]),
            ("start", 0.0, 1, d["v0"]),
            ("end", duration, 0, d["qf"]),
            ("end", duration, 1, d["vf"]),
        ],
        duration,
        "cubic_coefficients",
        _CUBIC_HINTS,
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_cubic_coefficients(trajopt):
    """cubic_coefficients meets position and velocity at both ends"""
    _check_cubic(trajopt, 0, 7, 2.0)
    _check_cubic(trajopt, 1, 1, 0.5)


def _check_quintic(trajopt, seed: int, dof: int, duration: float) -> None:
    d = _data(seed, dof)
    args = (d["q0"], d["qf"], d["v0"], d["vf"], d["a0"], d["af"], duration)
    a = returned_array(
        _untouched(trajopt, "quintic_coefficients", *args), "quintic_coefficients", (6, dof)
    )
    _check_conditions(
        a,
        [
            ("start", 0.0, 0, d["q0"]),
            ("start", 0.0, 1, d["v0"]),
            ("start", 0.0, 2, d["a0"]),
            ("end", duration, 0, d["qf"]),
            ("end", duration, 1, d["vf"]),
            ("end", duration, 2, d["af"]),
        ],
        duration,
        "quintic_coefficients",
        _QUINTIC_HINTS,
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_quintic_coefficients(trajopt):
    """quintic_coefficients meets position, velocity and acceleration at both ends"""
    _check_quintic(trajopt, 2, 7, 1.5)
    _check_quintic(trajopt, 3, 1, 3.0)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_quintic_rest_to_rest_is_symmetric(trajopt):
    """a rest-to-rest quintic and the other durations"""
    _check_quintic(trajopt, 4, 3, 0.25)
    q0, qf, duration = np.array([0.3, -1.0]), np.array([1.1, 0.5]), 2.0
    zeros = [np.zeros(2) for _ in range(4)]  # one array per argument: each is checked
    a = returned_array(
        _untouched(trajopt, "quintic_coefficients", q0.copy(), qf.copy(), *zeros, duration),
        "quintic_coefficients",
        (6, 2),
    )
    # the rest-to-rest profile is q0 + (qf - q0)(10 s^3 - 15 s^4 + 6 s^5), s = t / T
    for s in (0.2, 0.5, 0.9):
        expected = q0 + (qf - q0) * (10 * s**3 - 15 * s**4 + 6 * s**5)
        got = _powers(a, s * duration, 0)
        assert np.allclose(got, expected, atol=1e-9), (
            f"quintic_coefficients: at rest at both ends the profile at t = {s * duration:g} s "
            f"must be {fmt(expected)}, got {fmt(got)}"
        )


# ------------------------------------------------------------ via points
def _heuristic(points: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The grader's own via-point velocities (Craig's heuristic), joint by joint."""
    out = np.zeros_like(points)
    for k in range(1, len(points) - 1):
        before = (points[k] - points[k - 1]) / (times[k] - times[k - 1])
        after = (points[k + 1] - points[k]) / (times[k + 1] - times[k])
        for j in range(points.shape[1]):
            if before[j] * after[j] > 0 or before[j] == after[j] == 0:
                out[k, j] = 0.5 * (before[j] + after[j])
    return out


def _check_via(trajopt, points: np.ndarray, times: np.ndarray) -> None:
    with _graded_with(trajopt, "cubic_coefficients"):
        result = _untouched(trajopt, "via_point_trajectory", points.copy(), times.copy())
        assert isinstance(result, PiecewisePolynomial), (
            "via_point_trajectory must return a labkit.trajopt.PiecewisePolynomial (one Polynomial "
            f"per segment), got {type(result).__name__}"
        )
        assert len(result.segments) == len(points) - 1, (
            f"{len(points)} via points make {len(points) - 1} segments, got {len(result.segments)}"
        )
        durations = np.array([s.duration for s in result.segments])
        assert np.allclose(durations, np.diff(times)), (
            f"segment durations {fmt(durations)} must be the gaps between the times {fmt(times)}"
        )
        expected_v = _heuristic(points, times)
        for k, segment in enumerate(result.segments):
            a = returned_array(segment.coefficients, f"segment {k}'s coefficients", (None, None))
            for end, t, target, velocity in (
                ("start", 0.0, points[k], expected_v[k]),
                ("end", segment.duration, points[k + 1], expected_v[k + 1]),
            ):
                q = _powers(a, t, 0)
                assert np.allclose(q, target, atol=1e-8), (
                    f"segment {k} must {'start' if end == 'start' else 'end'} at via point "
                    f"{k if end == 'start' else k + 1} = {fmt(target)}, it is at {fmt(q)}"
                )
                v = _powers(a, t, 1)
                if not np.allclose(v, velocity, atol=1e-8):
                    j = int(np.argmax(np.abs(v - velocity)))
                    where = k if end == "start" else k + 1
                    rest = where in (0, len(points) - 1)
                    raise AssertionError(
                        f"the velocity at via point {where} (segment {k}'s {end}) is {v[j]:.4g} on "
                        f"joint {j}, expected {velocity[j]:.4g}: "
                        + (
                            "the trajectory starts and ends at rest"
                            if rest
                            else "use the average of the neighbouring slopes where they have the "
                            "same sign and 0 where the joint turns round (and the same value on "
                            "both segments, so the velocity is continuous)"
                        )
                    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_via_point_trajectory(trajopt):
    """via_point_trajectory passes every via point with the heuristic's velocities"""
    points = np.array([[0.0, 1.0], [0.5, 0.2], [1.5, 0.4], [1.0, 1.2], [0.2, 1.0]])
    _check_via(trajopt, points, np.array([0.0, 1.0, 2.0, 3.5, 4.0]))


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_via_point_trajectory_seven_joints(trajopt):
    """via points for seven joints and uneven times"""
    points = np.random.default_rng(6).uniform(-1, 1, (6, 7))
    _check_via(trajopt, points, np.array([0.0, 0.4, 1.0, 1.3, 2.2, 3.0]))


# ------------------------------------------------------------ time scaling
def _profile_peaks(profile: str, distance: np.ndarray, duration: float) -> tuple[np.ndarray, ...]:
    """Peak |q̇| and |q̈| of the grader's own rest-to-rest profile, sampled densely."""
    s = np.linspace(0.0, 1.0, 20001)
    if profile == "cubic":  # 3 s^2 - 2 s^3
        ds, dds = 6 * s - 6 * s**2, 6 - 12 * s
    else:  # 10 s^3 - 15 s^4 + 6 s^5
        ds, dds = 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3
    return (
        distance * np.abs(ds).max() / duration,
        distance * np.abs(dds).max() / duration**2,
    )


def _duration_slip(profile: str, distance, v_max, a_max, duration: float) -> str | None:
    """The idea a wrong duration misses, where it is one of the typical slips."""
    c_v, c_a = (float(peak[0]) for peak in _profile_peaks(profile, np.ones(1), 1.0))
    by_velocity, by_acceleration = c_v * distance / v_max, c_a * distance / a_max
    slips = (
        (
            np.maximum(by_velocity, by_acceleration).max(),
            "the acceleration peaks at c_a D / T², so its limit bounds T by a square root, "
            "T ≥ √(c_a D / a): solve the peak for T, not for T²",
        ),
        (
            np.maximum(by_velocity, np.sqrt(by_acceleration)).min(),
            "all joints share one T, so it must satisfy every joint's bound: the largest of "
            "them, not the smallest",
        ),
    )
    for value, idea in slips:
        if np.isclose(duration, value, rtol=1e-6):
            return idea
    return None


def _check_duration(trajopt, q0, qf, v_max, a_max, profile: str) -> None:
    got = _untouched(
        trajopt, "minimum_duration", q0.copy(), qf.copy(), v_max.copy(), a_max.copy(), profile
    )
    duration = float(returned_array(got, "minimum_duration", ()))
    assert duration > 0, f"minimum_duration returned {duration:g} s; a duration is positive"
    distance = np.abs(np.asarray(qf) - np.asarray(q0))
    v, a = _profile_peaks(profile, distance, duration)
    # sampled peaks lie within 1e-8 of the true ones; the reference's margin is 1e-15
    over = np.flatnonzero((v > v_max * (1 + 1e-6)) | (a > a_max * (1 + 1e-6)))
    slip = _duration_slip(profile, distance, v_max, a_max, duration)
    assert not len(over), (
        f"minimum_duration({profile!r}) returned {duration:.4g} s, but then joint {over[0]} "
        f"peaks at |q̇| = {v[over[0]]:.4g} (limit {v_max[over[0]]:g}) and |q̈| = "
        f"{a[over[0]]:.4g} (limit {a_max[over[0]]:g}): "
        + (
            slip
            or f"find where the {profile} profile's velocity and acceleration peak and how "
            "they scale with T"
        )
    )
    v, a = _profile_peaks(profile, distance, 0.99 * duration)
    assert np.any(v > v_max) or np.any(a > a_max), (
        f"minimum_duration({profile!r}) returned {duration:.4g} s, but 1 % less still keeps "
        "every joint within its limits: the duration is longer than it needs to be ("
        + (
            slip
            or "every joint's limits give a lower bound on T; the answer is the largest of them"
        )
        + ")"
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_minimum_duration(trajopt):
    """minimum_duration gives the shortest quintic and cubic within the limits"""
    arm_v = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
    q0 = np.zeros(7)
    # velocity-bound: far and gentle limits on acceleration; acceleration-bound: short moves
    _check_duration(trajopt, q0, np.full(7, 2.0), arm_v, np.full(7, 15.0), "quintic")
    _check_duration(trajopt, q0, np.linspace(0.05, 0.3, 7), arm_v, np.full(7, 1.0), "quintic")
    _check_duration(trajopt, q0, np.linspace(-2.0, 1.0, 7), arm_v, np.full(7, 5.0), "cubic")


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_minimum_duration_rejects_unknown_profiles(trajopt):
    """minimum_duration refuses an unknown profile and names the valid ones"""
    try:
        trajopt.minimum_duration(np.zeros(2), np.ones(2), np.ones(2), np.ones(2), "trapezoid")
    except ValueError as error:
        text = str(error)
        assert "cubic" in text and "quintic" in text, (
            f"the ValueError for an unknown profile must list the valid ones, got {text!r}"
        )
        return
    raise AssertionError("minimum_duration(..., 'trapezoid') must raise ValueError")


# ------------------------------------------------------------ Cartesian lines
@functools.cache
def _arm():
    return labkit.load_arm("table")


def _rotation_error(r: np.ndarray, target: np.ndarray) -> float:
    """The angle (rad) between two rotations."""
    cos = (np.trace(r.T @ target) - 1) / 2
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def _check_line(trajopt, q_start, x_goal, steps: int, must_finish: bool) -> CartesianLine:
    arm = _arm()
    tolerance = 1e-3
    q_start, x_goal = np.array(q_start, dtype=float), np.array(x_goal, dtype=float)
    line = _untouched(
        trajopt, "cartesian_line", arm, q_start.copy(), x_goal.copy(), steps, tolerance
    )
    assert isinstance(line, CartesianLine), (
        f"cartesian_line must return a labkit.trajopt.CartesianLine, got {type(line).__name__}"
    )
    x0, r0 = arm.fk(q_start)
    targets = x0 + np.linspace(0, 1, steps + 1)[:, None] * (np.asarray(x_goal) - x0)
    assert line.targets.shape == targets.shape and np.allclose(line.targets, targets, atol=1e-9), (
        f"the line's targets must be the {steps + 1} evenly spaced points from the hand at "
        f"q_start {fmt(x0)} to x_goal {fmt(x_goal)}"
    )
    qs = line.configurations
    assert len(qs) and np.allclose(qs[0], q_start, atol=0.05), (
        "the first configuration must be (close to) q_start: the line starts where the hand is"
    )
    for k, q in enumerate(qs):
        if not arm.within_limits(q):
            raise AssertionError(f"configuration {k} {fmt(q, 3)} is outside the joint limits")
        x, r = arm.fk(q)
        # the 6-D error's norm is at most the tolerance: position and angle each below it
        gap, turn = float(np.linalg.norm(x - targets[k])), _rotation_error(r, r0)
        assert gap <= 1.5 * tolerance and turn <= 1.5 * tolerance, (
            f"configuration {k} puts the hand {gap * 1e3:.2f} mm from target {k} and turns it "
            f"{np.degrees(turn):.2f}° from the start's orientation (tolerance {tolerance}): "
            "iterate the damped least-squares step until the whole 6-D pose error is small, and "
            "where the steps cannot get there, stop (complete=False, with a reason) instead of "
            "keeping a configuration off the line"
        )
    if len(qs) > 1:
        jumps = np.abs(np.diff(qs, axis=0)).max(axis=1)
        # the reference's largest joint change between neighbours: 0.03 rad here (50 steps)
        assert jumps.max() <= 0.3, (
            f"between targets {int(np.argmax(jumps))} and {int(np.argmax(jumps)) + 1} a joint "
            f"moves {jumps.max():.2f} rad: warm-start each inverse kinematics from the previous "
            "solution so that neighbouring configurations stay close"
        )
    if must_finish:
        assert line.complete and len(qs) == steps + 1, (
            f"this line is reachable, but cartesian_line stopped after {len(qs)} of {steps + 1} "
            f"targets ({line.reason!r}): check the step and the number of iterations"
        )
    return line


@pytest.mark.points(3)
@pytest.mark.time_limit(10)
def test_cartesian_line_follows_the_line(trajopt):
    """cartesian_line keeps the hand on a reachable line at a fixed orientation"""
    arm = _arm()
    _check_line(trajopt, arm.home, arm.fk(arm.home)[0] + [0.15, 0.2, -0.25], 50, True)


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_cartesian_line_reports_what_it_cannot_reach(trajopt):
    """cartesian_line stops with a reason where the line leaves the workspace"""
    arm = _arm()
    x_goal = arm.fk(arm.home)[0] + [0.9, 0.0, 0.0]  # 1.2 m out: beyond the arm's reach
    line = _check_line(trajopt, arm.home, x_goal, 50, False)
    assert not line.complete, (
        f"the line to {fmt(x_goal)} leaves the workspace (the hand reaches about 0.85 m from the "
        "shoulder), yet cartesian_line says it is complete"
    )
    # the reference reaches 21 of 51 targets; the hand can follow at least the first 0.25 m
    assert len(line.configurations) >= 12, (
        f"cartesian_line stopped after {len(line.configurations)} targets, but the first 0.25 m "
        "of this line are reachable: stop at the first target the steps cannot reach, not before"
    )


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_cartesian_line_other_lines(trajopt):
    """cartesian_line on other lines, one downwards and one across"""
    arm = _arm()
    q = np.array([0.4, 0.2, -0.3, -2.0, 0.1, 2.2, 0.6])
    _check_line(trajopt, q, arm.fk(q)[0] + [-0.1, -0.3, -0.15], 40, True)
    _check_line(trajopt, arm.home, arm.fk(arm.home)[0] + [0.0, 0.0, -0.9], 30, False)


# ------------------------------------------------------------ 2-D optimisation
def _reference_planar(problem: PlanarProblem, initial: np.ndarray) -> np.ndarray:
    """The grader's own IPOPT solution: nlpsol on the flat vector of points."""
    n = problem.knots
    x = ca.SX.sym("x", 2 * (n + 1))
    points = ca.reshape(x, 2, n + 1).T  # row n is P_n
    steps = points[1:, :] - points[:-1, :]
    g, lower, upper = (
        [points[0, :].T - problem.start, points[n, :].T - problem.goal],
        [0] * 4,
        [0] * 4,
    )
    for disc in problem.discs:
        for k in range(n + 1):
            g.append(ca.sumsqr(points[k, :].T - ca.DM(disc.centre)))
            lower.append((disc.radius + problem.safety) ** 2)
            upper.append(ca.inf)
    if problem.max_step is not None:
        for k in range(n):
            g.append(ca.sumsqr(steps[k, :]))
            lower.append(0)
            upper.append(problem.max_step**2)
    solver = ca.nlpsol(
        "reference",
        "ipopt",
        {"x": x, "f": ca.sumsqr(steps), "g": ca.vertcat(*g)},
        {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10}},
    )
    solution = solver(x0=np.asarray(initial).reshape(-1), lbg=lower, ubg=upper)
    return np.array(solution["x"]).reshape(n + 1, 2)


def _check_planar(trajopt, problem: PlanarProblem, initial: np.ndarray, label: str) -> None:
    result = _untouched(trajopt, "optimise_planar_path", problem, initial.copy())
    points = returned_array(result, "optimise_planar_path", (problem.knots + 1, 2))
    broken = problem.violations(points, tolerance=1e-6)
    if broken:
        ideas = []
        if any("too close" in b for b in broken):
            ideas.append("every point must keep r + δ from every disc")
        if any("from the start" in b or "from the goal" in b for b in broken):
            ideas.append("the ends are fixed")
        if any("max_step" in b for b in broken):
            ideas.append(
                "when problem.max_step is set, the bound ‖P_n − P_{n−1}‖² ≤ s² between "
                "neighbouring points is a constraint of the programme like the discs (here it "
                "binds: without it the optimum takes longer steps)"
            )
        shown = [b for b in broken if "max_step" not in b][:2] + [
            b for b in broken if "max_step" in b
        ][:1]
        raise AssertionError(
            f"optimise_planar_path ({label}) returned a path that breaks constraints: "
            + "; ".join(shown)
            + (f"; and {len(broken) - len(shown)} more" if len(broken) > len(shown) else "")
            + " — "
            + "; ".join(ideas)
        )
    reference = _reference_planar(problem, initial)
    cost, best = problem.cost(points), problem.cost(reference)
    # the reference matches the grader's own solution to 1e-7 of the cost; a path around the
    # other side of the offset disc costs 24 % less or 32 % more (measured), so 1 % tells
    # the two local optima apart
    if cost > 1.01 * best:
        raise AssertionError(
            f"optimise_planar_path ({label}) returned a path of cost {cost:.4f} where IPOPT "
            f"from the same initial guess reaches {best:.4f}: minimise the sum of squared steps "
            "Σ‖P_n − P_{n−1}‖² and let the solver converge"
        )
    if cost < 0.99 * best:
        raise AssertionError(
            f"optimise_planar_path ({label}) returned a path of cost {cost:.4f}, a different "
            f"local optimum from the one IPOPT reaches from the initial guess it was given "
            f"({best:.4f}): the problem is not convex, so where the solver starts decides which "
            "side of a disc the path takes — set the initial value of the points to the guess"
        )


def _offset_problem(**kwargs) -> PlanarProblem:
    return PlanarProblem(
        np.array([-2.0, 0.0]), np.array([2.0, 0.0]), (Disc((0.0, 0.3), 1.0),), **kwargs
    )


@pytest.mark.points(3)
@pytest.mark.time_limit(10)
def test_planar_path_around_a_disc(trajopt):
    """optimise_planar_path finds the local optimum on the side of its initial guess"""
    problem = _offset_problem(safety=0.1, knots=20)
    _check_planar(trajopt, problem, problem.detour_guess(+1), "guess on the left")
    _check_planar(trajopt, problem, problem.detour_guess(-1), "guess on the right")


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_planar_path_step_bound_binds(trajopt):
    """optimise_planar_path with a step bound that binds: six steps past a disc on the line"""
    # Measured (the reference and the grader's nlpsol agree to 5e-9 of the cost): with
    # max_step = 0.7 the largest step is 0.700000 from either guess, 3 of the 6 steps on the
    # bound; the same problem without the bound takes a step of 0.828 from the left guess and
    # 0.784 from the right one (12-18 % over it), so a programme that leaves it out breaks it.
    problem = PlanarProblem(
        np.array([-2.0, 0.0]),
        np.array([2.0, 0.0]),
        (Disc((0.2, 0.05), 0.5),),
        safety=0.05,
        knots=6,
        max_step=0.7,
    )
    _check_planar(trajopt, problem, problem.detour_guess(+1), "step bound 0.7, guess on the left")
    _check_planar(trajopt, problem, problem.detour_guess(-1), "step bound 0.7, guess on the right")


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(20)
def test_planar_path_more_constraints(trajopt):
    """optimise_planar_path with several discs, a larger safety distance and a step bound"""
    discs = (Disc((-0.6, 0.2), 0.5), Disc((0.7, -0.3), 0.6), Disc((0.2, 1.1), 0.3))
    problem = PlanarProblem(
        np.array([-2.0, -0.5]), np.array([2.0, 0.6]), discs, safety=0.2, knots=30, max_step=0.2
    )
    _check_planar(trajopt, problem, problem.detour_guess(-1), "three discs, step bound")


# ------------------------------------------------------------ CHOMP and STOMP
# The Franka problems of labkit.trajopt.franka; the grader builds each problem and its
# obstacle cost once per process (1-2 s each) and recomputes every objective itself with
# TrajectoryObjective (its smoothness is np.diff of the knots, not the student's matrix).


# A hidden test's problem is a FrankaTrajectory of its own, its warm start beside the hidden
# tests (tests/graded/hidden_data/, which the student release leaves out).
@functools.cache
def _franka(name):
    from labkit.trajopt import ObstacleCost
    from labkit.trajopt.franka import trajectory_problem

    problem = trajectory_problem(name)
    return problem, ObstacleCost(problem)


def _initial(name, start: str) -> np.ndarray:
    from labkit.trajopt.franka import trajectory_spec, warm_start

    problem, _ = _franka(name)
    if start == "straight":
        return problem.straight_line(np.array(trajectory_spec(name).goal_q))
    return warm_start(name)


#: held back for the hidden tests: the table without its clutter, a thin wall across the way
#: of the clutter's query (its warm start: RRT-Connect + shortcut, scripts/make_warm_starts.py)
TABLE_WALL = FrankaTrajectory(
    "table",
    *FRANKA_QUERIES["table_clutter"],
    3.0,
    obstacles=(Box(pos=(0.5, 0.0, 0.40), size=(0.10, 0.015, 0.12), name="wall"),),
    name="table_wall",
    warm_starts=Path(__file__).with_name("hidden_data") / "trajopt_warm_starts.npz",
)


def _grader_difference_matrix(n: int, order: int) -> np.ndarray:
    """The grader's own map from the interior knots (n−1) of one joint to its differences:
    order 1 the n steps, order 2 the n+1 second differences of the knots padded at rest."""
    interior = np.eye(n + 1)[:, 1:-1]  # (n+1, n−1): the knots, ends zero (they are fixed)
    if order == 1:
        return np.diff(interior, axis=0)
    padded = np.concatenate([interior[:1], interior, interior[-1:]])
    return np.diff(padded, n=2, axis=0)


def _check_matrix(trajopt, function: str, order: int, idea: str) -> None:
    for n in (2, 5, 50):
        difference = _grader_difference_matrix(n, order)
        expected = difference.T @ difference
        got = returned_array(getattr(trajopt, function)(n), function, (n - 1, n - 1))
        error = np.abs(got - expected)
        i, j = np.unravel_index(int(np.argmax(error)), error.shape)
        assert error[i, j] <= 1e-12, (
            f"{function}({n}): entry ({i}, {j}) is {got[i, j]:.6g}, which is not what {idea} "
            "gives — write the difference matrix of the interior knots first (one row per "
            "difference, the fixed ends left out) and multiply its transpose by it"
        )


# ------------------------------------------------- the grader's own helpers
# A test of a function that builds on another exercise runs with the grader's version of
# that one where the submission's fails its own check (graded_with).
def _grader_cubic(q0, qf, v0, vf, duration: float) -> np.ndarray:
    t = float(duration)
    conditions = np.array(
        [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [1.0, t, t**2, t**3],
            [0.0, 1.0, 2 * t, 3 * t**2],
        ]
    )
    values = np.stack([np.asarray(v, dtype=float).reshape(-1) for v in (q0, v0, qf, vf)])
    return np.linalg.solve(conditions, values)


def _grader_gram(n: int, order: int) -> np.ndarray:
    difference = _grader_difference_matrix(int(n), order)
    return difference.T @ difference


GRADER = {
    "cubic_coefficients": _grader_cubic,
    "smoothness_matrix": lambda n: _grader_gram(n, 1),
    "acceleration_matrix": lambda n: _grader_gram(n, 2),
}
CHECKS = {
    "cubic_coefficients": lambda trajopt: _check_cubic(trajopt, 5, 3, 1.0),
    "smoothness_matrix": lambda trajopt: _check_matrix(
        trajopt, "smoothness_matrix", 1, "the n steps q_{k+1} − q_k"
    ),
    "acceleration_matrix": lambda trajopt: _check_matrix(
        trajopt, "acceleration_matrix", 2, "the n+1 second differences"
    ),
}


def _graded_with(trajopt, name: str):
    """The block runs with the grader's ``name`` where the submission's fails its check."""
    return graded_with(trajopt, {name: CHECKS[name]}, **{name: GRADER[name]})


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_smoothness_matrix(trajopt):
    """smoothness_matrix is KᵀK of the velocity differences, ends fixed"""
    _check_matrix(trajopt, "smoothness_matrix", 1, "the n steps q_{k+1} − q_k")


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_acceleration_matrix(trajopt):
    """acceleration_matrix is AᵀA of the second differences, the knots padded at rest"""
    _check_matrix(
        trajopt,
        "acceleration_matrix",
        2,
        "the n+1 second differences q_{k+1} − 2q_k + q_{k−1} on the knots padded with "
        "q_{−1} = q_0 and q_{N+1} = q_N",
    )


def _iterates(result, function: str, problem, iterations: int, initial: np.ndarray) -> np.ndarray:
    shape = (iterations + 1, *problem.shape)
    iterates = returned_array(result, function, shape)
    assert np.allclose(iterates[0], initial, atol=1e-12), (
        f"{function}: the first iterate must be the initial guess"
    )
    moved = np.abs(iterates[:, [0, -1]] - initial[[0, -1]]).max()
    assert moved <= 1e-9, (
        f"{function}: the start or end knot moved by {moved:.3g} rad: only the interior knots "
        "are optimised, q_0 and q_N stay where the initial guess puts them"
    )
    return iterates


def _check_descent(function: str, objective, iterates: np.ndarray, label: str, fall: float):
    values = objective.along(iterates)
    rises = np.flatnonzero(np.diff(values) > 1e-9 * max(1.0, abs(values[0])))
    assert not len(rises), (
        f"{function} ({label}): the objective rose from {values[rises[0]]:.6g} to "
        f"{values[rises[0] + 1]:.6g} at iteration {rises[0] + 1} ({len(rises)} rises in all): "
        "a step that raises it must not be taken"
    )
    assert values[-1] <= fall * values[0], (
        f"{function} ({label}): the objective fell only from {values[0]:.4g} to "
        f"{values[-1]:.4g} in {len(values) - 1} iterations: check the direction and size of "
        "the update"
    )


def _check_valid(function: str, problem, knots: np.ndarray, label: str) -> None:
    from labkit.trajopt import verify_trajectory

    problems = verify_trajectory(problem, knots)
    assert not problems, (
        f"{function} ({label}) ends on a trajectory the grader's re-check rejects: "
        + "; ".join(problems[:2])
    )


#: chomp's iterations in the descent tests. The reference's objective ends at 5.9 % (table_clutter
#: from a straight line), 55.0 % (shelf, warm start) and 14.1 % (the hidden problem, straight
#: line) of its start, against the threshold 80 %; the wrong sign stays at 100.0 % on all three.
#: Not fewer: after 40 iterations the plain gradient (∇U for A⁻¹∇U, which only the one-step test
#: should catch) ends on table_clutter 5 % over joint 3's velocity limit.
CHOMP_ITERATIONS = 60
#: stomp's iterations in the descent tests. After 30 iterations the reference ends at 0.07-0.08 %
#: (table_clutter, straight), 0.4-0.8 % (narrow_passage, straight) and 0.12 % (the hidden
#: problem, warm) of its start against the threshold 25 %, with accelerations of 0.0008-0.0017
#: rad² against 0.01, valid on seeds 0-7 of each (after 20 iterations one seed of 8 ends invalid
#: on table_clutter). Without the smoothing M it ends invalid on all 16 straight-line runs, with
#: accelerations of 0.15-2.9 rad² (the same at 40 iterations).
STOMP_ITERATIONS = 30


def _check_chomp(trajopt, name, start: str) -> None:
    from labkit.trajopt import TrajectoryObjective

    with _graded_with(trajopt, "smoothness_matrix"):
        problem, costs = _franka(name)
        initial = _initial(name, start)
        result = _untouched(
            trajopt, "chomp", problem, initial.copy(), iterations=CHOMP_ITERATIONS, costs=costs
        )
        iterates = _iterates(result, "chomp", problem, CHOMP_ITERATIONS, initial)
        label = (
            f"{problem.name} from the {'straight line' if start == 'straight' else 'warm start'}"
        )
        # the wrong sign halves every step away: it falls by at most 1.7 %
        _check_descent("chomp", TrajectoryObjective(costs, 0.1, 1.0, 1), iterates, label, 0.8)
        _check_valid("chomp", problem, iterates[-1], label)


@pytest.mark.points(2)
@pytest.mark.time_limit(30)
def test_chomp_smoothest_step(trajopt):
    """chomp's covariant step: without obstacles one step reaches the smoothest trajectory"""
    with _graded_with(trajopt, "smoothness_matrix"):
        problem, costs = _franka("table_clutter")
        initial = _initial("table_clutter", "straight")
        result = _untouched(
            trajopt,
            "chomp",
            problem,
            initial.copy(),
            iterations=1,
            obstacle_weight=0.0,
            costs=costs,
        )
        iterates = _iterates(result, "chomp", problem, 1, initial)
        smoothest = np.linspace(initial[0], initial[-1], problem.knots + 1)
        error = np.abs(iterates[1] - smoothest).max()
        # the reference lands on it to 1e-15; a plain gradient step leaves 18-73 % of the
        # smoothness cost above the optimum (measured), 0.03 rad and more
        assert error <= 1e-6, (
            f"chomp with obstacle_weight=0 and eta=1: one step should land on the smoothest "
            f"trajectory (the knots evenly spaced on the line from q_0 to q_N), but a knot is "
            f"{error:.3g} rad from it: the covariant step is A⁻¹ ∇U, the gradient ∇U = Aξ + b "
            "with b from the fixed ends"
        )


@pytest.mark.points(3)
@pytest.mark.time_limit(60)
def test_chomp_lowers_its_objective(trajopt):
    """chomp from a straight line through the clutter: the objective falls, the result is valid"""
    _check_chomp(trajopt, "table_clutter", "straight")


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(90)
def test_chomp_other_problems(trajopt):
    """chomp from the warm start in the shelf, and from a straight line over a wall on the table"""
    _check_chomp(trajopt, "shelf", "warm")
    _check_chomp(trajopt, TABLE_WALL, "straight")


def _stomp_iterates(trajopt, problem, initial, seed: int, iterations: int, costs, **options):
    """The submission's stomp from ``initial`` with a generator seeded ``seed``, its iterates
    checked for shape, the first iterate and the fixed ends."""
    result = _untouched(
        trajopt,
        "stomp",
        problem,
        initial.copy(),
        np.random.default_rng(seed),
        iterations=iterations,
        costs=costs,
        **options,
    )
    return _iterates(result, "stomp", problem, iterations, initial)


def _check_stomp(trajopt, name, start: str, seed: int) -> None:
    from labkit.trajopt import TrajectoryObjective, smoothness

    with _graded_with(trajopt, "acceleration_matrix"):
        problem, costs = _franka(name)
        initial = _initial(name, start)
        iterates = _stomp_iterates(trajopt, problem, initial, seed, STOMP_ITERATIONS, costs)
        label = (
            f"{problem.name} from the {'straight line' if start == 'straight' else 'warm start'}"
        )
        # (margins at STOMP_ITERATIONS); the shelf's warm start is left out: at seed 4 of 8
        # STOMP (which has no torque-rate term) ends 1 % over that limit
        _check_descent("stomp", TrajectoryObjective(costs, 1.0, 1.0, 2), iterates, label, 0.25)
        if start == "straight":
            bumps = smoothness(iterates[-1], order=2)
            # see STOMP_ITERATIONS: the reference 0.0008-0.0017 rad², without M 0.15-2.9
            assert bumps <= 0.01, (
                f"stomp ({label}): the result's acceleration cost ½Σ‖q̈‖² is {bumps:.3g} rad²: "
                "the noise stays in the trajectory — smooth the update with M (R⁻¹, scaled) before "
                "adding it"
            )
        _check_valid("stomp", problem, iterates[-1], label)


@pytest.mark.points(3)
@pytest.mark.time_limit(60)
def test_stomp_lowers_its_objective(trajopt):
    """stomp from a straight line through the clutter: the objective falls, smooth and valid"""
    _check_stomp(trajopt, "table_clutter", "straight", 0)


@pytest.mark.points(2)
@pytest.mark.time_limit(30)
def test_stomp_draws_from_its_generator(trajopt):
    """stomp uses only the random generator it is given"""
    problem, costs = _franka("table_clutter")
    initial = _initial("table_clutter", "straight")

    def run(seed: int, global_seed: int) -> np.ndarray:
        np.random.seed(global_seed)  # noqa: NPY002 (a stomp on the global RNG changes with it)
        result = _untouched(
            trajopt,
            "stomp",
            problem,
            initial.copy(),
            np.random.default_rng(seed),
            iterations=3,
            costs=costs,
        )
        return returned_array(result, "stomp", (4, *problem.shape))

    first, again, other = run(1, 10), run(1, 11), run(2, 10)
    assert np.array_equal(first, again), (
        "stomp with the same generator seed gave different iterates (by up to "
        f"{np.abs(first - again).max():.3g} rad): draw the noise from the rng argument only, "
        "never from np.random's global state"
    )
    assert not np.array_equal(first, other), (
        "stomp gave the same iterates for two different generator seeds: the noise must come "
        "from the rng argument"
    )


def _recording(costs):
    """A stand-in for ``costs`` (an ObstacleCost) whose methods stay in the grader: the
    student's process calls them back, so the grader sees every trajectory stomp evaluates.
    Returns it and the list of (method, trajectories) it records."""
    seen: list[tuple[str, np.ndarray]] = []

    def evaluate_many(trajectories, gradient=False):
        batch = np.array(trajectories, dtype=float)
        seen.append(("many", batch))
        return costs.evaluate_many(batch, gradient)

    def evaluate(positions, gradient=True):
        seen.append(("one", np.array(positions, dtype=float)))
        return costs.evaluate(positions, gradient)

    def per_knot(positions):
        seen.append(("one", np.array(positions, dtype=float)))
        return costs.per_knot(positions)

    def value(positions):
        return costs.value(positions)

    def gradient(positions):
        return costs.gradient(positions)

    stand_in = types.SimpleNamespace(
        evaluate_many=evaluate_many,
        evaluate=evaluate,
        per_knot=per_knot,
        value=value,
        gradient=gradient,
        problem=costs.problem,
        epsilon=costs.epsilon,
        resolution=costs.resolution,
    )
    return stand_in, seen


def _rollouts_of(seen, iterates: np.ndarray, rollouts: int) -> list[np.ndarray]:
    """The rollouts of each iteration among the recorded trajectories: the batches of
    evaluate_many, or else the single trajectories that are not an iterate (in order; the
    objective of a candidate, evaluated after its rollouts, dropped)."""
    iterations = len(iterates) - 1
    batches = [t for kind, t in seen if kind == "many"]
    if batches and sum(len(b) for b in batches) == iterations * rollouts:
        rows = np.concatenate(batches)
        return [rows[k * rollouts : (k + 1) * rollouts] for k in range(iterations)]
    singles = [
        t for kind, t in seen if kind == "one" and not any(np.array_equal(t, q) for q in iterates)
    ]
    for group in (rollouts, rollouts + 1):
        if len(singles) == iterations * group:
            return [np.array(singles[k * group : k * group + rollouts]) for k in range(iterations)]
    raise AssertionError(
        f"stomp ({iterations} iterations of {rollouts} rollouts): the grader could not find "
        "the rollouts among the trajectories your stomp evaluated: evaluate each iteration's "
        "rollouts with costs.evaluate_many(trials) (the docstring's step 2)"
    )


def _grader_smoothing(n: int) -> np.ndarray:
    """M: the inverse of the grader's own R, each column divided by n times its largest entry."""
    inverse = np.linalg.inv(_grader_gram(n, 2))
    return inverse / (n * np.max(inverse, axis=0))


def _grader_stomp_update(problem, costs, knots, trials, sensitivity, control_weight, rule="right"):
    """The grader's own STOMP update of ``knots`` from the rollouts ``trials`` (K, N+1, 7),
    the docstring's steps 2-4 (``rule`` names a typical slip instead, for the feedback)."""
    n = problem.knots
    noise = trials[:, 1:-1] - knots[1:-1]
    # the accelerations of every rollout at every knot, padded with the arm at rest
    ends = np.concatenate([trials[:, :1], trials, trials[:, -1:]], axis=1)
    second = ends[:, :-2] - 2.0 * ends[:, 1:-1] + ends[:, 2:]
    obstacle = np.stack([terms.per_knot for terms in costs.evaluate_many(trials)])
    cost = (obstacle + 0.5 * control_weight * np.einsum("kid,kid->ki", second, second))[:, 1:-1]
    best, worst = np.min(cost, axis=0), np.max(cost, axis=0)
    scaled = (cost - best) / np.where(worst > best + 1e-12, worst - best, 1.0)
    if rule == "no exponential":
        probability = 1.0 - scaled
    elif rule == "costs not scaled":
        probability = np.exp(-sensitivity * (cost - best))
    else:
        probability = np.exp(-sensitivity * scaled)
    if rule == "not normalised":
        pass
    elif rule == "normalised over everything":
        probability = probability / np.sum(probability)
    else:
        probability = probability / np.sum(probability, axis=0, keepdims=True)
    change = np.einsum("ki,kij->ij", probability, noise)
    if rule != "not smoothed":
        change = _grader_smoothing(n) @ change
    out = np.array(knots, dtype=float)
    out[1:-1] = np.clip(knots[1:-1] + change, problem.lower, problem.upper)
    return out


_STOMP_SLIPS = {
    "no exponential": "the probabilities are not exponentials of the costs: P_{k,i} ∝ "
    "exp(−h (S_{k,i} − min_k S_{k,i}) / (max_k S_{k,i} − min_k S_{k,i})), so that the cheapest "
    "rollouts at a knot dominate its update (revisit step 3, the softmax of the scaled costs)",
    "costs not scaled": "the costs are not scaled by their range at each knot before the "
    "exponential: h multiplies (S − min_k S)/(max_k S − min_k S), which lies in [0, 1] at "
    "every knot",
    "not normalised": "the probabilities of a knot do not sum to 1 over the rollouts: "
    "normalise them at each knot, so that δθ_i is a weighted average of the noise, not a sum",
    "normalised over everything": "the probabilities are normalised over all knots at once: "
    "normalise them over the rollouts at each knot separately",
    "not smoothed": "the update is added without the smoothing matrix: θ ← θ + M δθ",
}


def _check_stomp_rule(trajopt, seed: int, iterations: int, **options) -> None:
    from labkit.trajopt import TrajectoryObjective

    with _graded_with(trajopt, "acceleration_matrix"):
        problem, costs = _franka("table_clutter")
        initial = _initial("table_clutter", "straight")
        rollouts = options.get("rollouts", 10)
        sensitivity = options.get("sensitivity", 10.0)
        control_weight = options.get("control_weight", 1.0)
        stand_in, seen = _recording(costs)
        iterates = _stomp_iterates(trajopt, problem, initial, seed, iterations, stand_in, **options)
        objective = TrajectoryObjective(costs, 1.0, control_weight, 2)
        where = f"stomp (seed {seed}, {rollouts} rollouts, h = {sensitivity:g})"
        for k, trials in enumerate(_rollouts_of(seen, iterates, rollouts)):
            assert trials.shape == (rollouts, *problem.shape), (
                f"{where}: iteration {k + 1} evaluated rollouts of shape {trials.shape}, "
                f"expected {rollouts} trajectories ({rollouts}, {problem.knots + 1}, 7)"
            )
            current = iterates[k]
            candidate = _grader_stomp_update(
                problem, costs, current, trials, sensitivity, control_weight
            )
            taken = objective(candidate) <= objective(current)
            want = candidate if taken else current
            got = iterates[k + 1]
            # the reference matches the grader's update to 2e-16 rad (the graded runs, seeds 0
            # and 5, and seeds 1-3 of the same problem; no rollout at a joint limit); the slips
            # of _STOMP_SLIPS differ from it by 1.7e-3-0.44 rad in the graded iterations
            if np.abs(got - want).max() <= 1e-8:
                continue
            if taken and np.abs(got - current).max() <= 1e-12:
                raise AssertionError(
                    f"{where}: iteration {k + 1} repeats the iterate, but the update the "
                    "grader computes from your own rollouts lowers the objective from "
                    f"{objective(current):.6g} to {objective(candidate):.6g}: check the "
                    "per-knot costs, the probabilities and the smoothed update θ + M δθ"
                )
            hint = next(
                (
                    text
                    for rule, text in _STOMP_SLIPS.items()
                    if np.abs(
                        got
                        - _grader_stomp_update(
                            problem, costs, current, trials, sensitivity, control_weight, rule
                        )
                    ).max()
                    <= 1e-8
                ),
                "recompute it as the docstring's steps 2-4: S_{k,i} the obstacle cost at knot i "
                "plus control_weight · ½‖q̈_i‖², P_{k,i} = exp(−h (S − min_k S)/(max_k S − "
                "min_k S)) normalised over the rollouts, δθ_i = Σ_k P_{k,i} ε_{k,i}, θ ← θ + M δθ",
            )
            raise AssertionError(
                f"{where}: iteration {k + 1} differs by up to {np.abs(got - want).max():.3g} "
                "rad from the update the grader computes from your own rollouts: " + hint
            )


@pytest.mark.points(2)
@pytest.mark.time_limit(
    20
)  # the reference: 1.6 s alone in the worker (the cost built), 0.9 s after
def test_stomp_update_rule(trajopt):
    """stomp's update is the probability-weighted, M-smoothed average of its rollouts' noise"""
    _check_stomp_rule(trajopt, 0, 3)
    _check_stomp_rule(trajopt, 5, 2, rollouts=6, sensitivity=4.0, control_weight=2.0)


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(90)
def test_stomp_other_problems(trajopt):
    """stomp from a straight line through the window, and from a warm start over a wall"""
    _check_stomp(trajopt, "narrow_passage", "straight", 3)
    _check_stomp(trajopt, TABLE_WALL, "warm", 4)


# ------------------------------------------------------------ SCP
@functools.cache
def _program(name, role: str = "sent"):
    """The programme of ``name``: ``"sent"`` to the student's scp, ``"grader"`` for the grader's
    own merits and violations. Two instances: evaluating one fills it with CasADi buffers that
    cannot be pickled, and a second test that sends it again would fail. A worker gets the sent
    one once (26 MB; ``TrajectoryProgram._send_once``)."""
    from labkit.trajopt import TrajectoryProgram

    return TrajectoryProgram(_franka(name)[0])


#: convex steps the warm-start tests allow scp. The reference runs 168 (table_clutter) and 154
#: (the hidden problem) to its tolerance, 4.5 and 3.0 s; its first 30 accept 19 steps on each,
#: every one lowering the merit, and end valid (0.7 s). Taking every step raises the merit at
#: accepted step 3 (table_clutter) and 2 (the hidden problem), within 11 and 9 steps: the cap
#: loses none of the test.
WARM_QPS = 30


def _check_scp(trajopt, name, initial_penalty: float | None = None) -> None:
    from labkit.trajopt import ScpResult
    from labkit.trajopt.franka import warm_start

    problem, program = _franka(name)[0], _program(name, "grader")
    initial = warm_start(name)
    options = {"max_qps": WARM_QPS} if initial_penalty is None else {"penalty": initial_penalty}
    result = _untouched(trajopt, "scp", _program(name), initial.copy(), **options)
    assert isinstance(result, ScpResult), (
        f"scp must return a labkit.trajopt.ScpResult (positions and the accepted iterates), got "
        f"{type(result).__name__}"
    )
    positions = returned_array(result.positions, "scp's positions", problem.shape)
    accepted = list(result.accepted)
    assert len(accepted) >= 2, (
        f"scp accepted {len(accepted) - 1} steps from a warm start that is not optimal: list the "
        "initial guess and every accepted iterate, each with its penalty"
    )
    for i in range(1, len(accepted)):
        (before, _), (after, penalty) = accepted[i - 1], accepted[i]
        old = program.merit(
            returned_array(before, "scp's accepted iterates", problem.shape), penalty
        )
        new = program.merit(
            returned_array(after, "scp's accepted iterates", problem.shape), penalty
        )
        assert new <= old + 1e-9 * max(1.0, abs(old)), (
            f"scp ({problem.name}) accepted step {i}, which raised the merit f + μ·violation at μ = "
            f"{penalty:g} from {old:.6g} to {new:.6g}: accept a step only when the actual "
            "improvement is at least a fraction of the improvement the convex model predicted, "
            "and shrink the trust region otherwise"
        )
    assert np.allclose(positions, accepted[-1][0], atol=1e-12), (
        "scp's positions must be its last accepted iterate"
    )
    penalties = [float(mu) for _, mu in accepted]
    falls = [i for i in range(1, len(penalties)) if penalties[i] < penalties[i - 1]]
    assert not falls, (
        f"scp ({problem.name}): accepted step {falls[0]} has the penalty μ = "
        f"{penalties[falls[0]]:g}, after {penalties[falls[0] - 1]:g} before it: μ only grows "
        "(×10 each time the inner loop ends with the constraints still violated)"
    )
    if initial_penalty is not None:
        violation = program.violation(positions)
        # measured from table_clutter's warm start with μ₀ = 0.02-0.07: the reference (and
        # variants that clamp μ at max_penalty or keep the radius) end at violations of
        # 1e-18-5e-9 with μ raised to 10³-10⁵; a μ that never grows ends at 0.041-0.34, the
        # goal missed by 4-29 cm (μ₀ = 0.05 here: 9e-11 against 0.058)
        assert violation <= 1e-6 or max(penalties) > penalties[0], (
            f"scp ({problem.name}) from the warm start with the initial penalty μ = "
            f"{penalties[0]:g} ends with the constraints violated by {violation:.3g} (ℓ1), and "
            f"every accepted iterate has μ = {penalties[0]:g}: at a small μ the merit "
            "f + μ·violation is lowest outside the feasible set, so the inner loop settles "
            "there. The outer loop must raise the penalty (×10, up to max_penalty) while the "
            "violation is not (near) zero, and run the inner loop again"
        )
    _check_valid("scp", problem, positions, f"{problem.name} from the warm start")


@pytest.mark.points(3)
@pytest.mark.time_limit(240)
def test_scp_accepts_only_improvements(trajopt):
    """scp from the warm start in the clutter: every accepted step lowers the merit, the result is valid"""
    _check_scp(trajopt, "table_clutter")


@pytest.mark.points(2)
@pytest.mark.time_limit(
    45
)  # the reference: 4.3 s alone in the worker (the programme built), 1.3 s after
def test_scp_raises_the_penalty(trajopt):
    """scp from the warm start in the clutter with a small initial penalty: μ must grow to feasibility"""
    _check_scp(trajopt, "table_clutter", initial_penalty=0.05)


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(240)
def test_scp_other_problem(trajopt):
    """scp from the warm start over a wall on the table (a scene the notebook does not show)"""
    _check_scp(trajopt, TABLE_WALL)
