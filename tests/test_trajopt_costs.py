"""``labkit.trajopt.costs``: CHOMP's obstacle potential, the sphere model's obstacle cost of a
trajectory (value, per-knot split, gradient), the smoothness costs and the objective.

The colliding trajectory is the straight joint-space line of table_clutter's query: the
hand passes through the pillar (the sphere model is 78 mm deep at the worst knot). The clear
one is a slow move in the empty scene, 0.27 m from the floor at its closest.
"""

from __future__ import annotations

import numpy as np
import pytest

import labkit
from labkit.geometry.symbolic import SymbolicArm
from labkit.planning import FRANKA_QUERIES
from labkit.trajopt.costs import (
    ObstacleCost,
    TrajectoryObjective,
    obstacle_potential,
    smoothness,
)
from labkit.trajopt.problem import GoalRegion, TrajectoryProblem

#: the hand at (0.45, ∓0.35, 0.42), pointing down (tests/test_trajopt_verify.py)
START = np.array([-0.262, -0.15, -0.34, -2.082, -0.276, 2.22, 2.356])
END = START * np.array([-1, 1, -1, 1, -1, 1, 1])


def _problem(scene: str, start, goal, knots: int = 20) -> TrajectoryProblem:
    arm = labkit.load_arm(scene)
    position, rotation = arm.fk(goal)
    region = GoalRegion(position, np.full(3, 0.02), rotation[:, 2], np.radians(10))
    return TrajectoryProblem(arm, np.array(start), region, 5.0, knots=knots, name=scene)


@pytest.fixture(scope="module")
def clutter():
    start, goal = FRANKA_QUERIES["table_clutter"]
    problem = _problem("table_clutter", start, goal)
    return problem, ObstacleCost(problem, epsilon=0.05, resolution=3), np.array(goal)


@pytest.fixture(scope="module")
def line(clutter):
    problem, _, goal = clutter
    return problem.straight_line(goal)


# ------------------------------------------------------------------ potential
def test_potential_is_chomps_piecewise_cost():
    eps = 0.05
    d = np.array([0.2, 0.05, 0.03, 0.0, -0.01, -0.1])
    value, slope = obstacle_potential(d, eps)
    expected = [0.0, 0.0, 0.02**2 / (2 * eps), eps / 2, eps / 2 + 0.01, eps / 2 + 0.1]
    np.testing.assert_allclose(value, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(slope, [0.0, 0.0, -0.4, -1.0, -1.0, -1.0], atol=1e-15)


def test_potential_slope_is_its_derivative_and_continuous():
    eps = 0.05
    d = np.linspace(-0.1, 0.1, 401) + 1e-4  # off the kinks at 0 and ε
    h = 1e-7
    _, slope = obstacle_potential(d, eps)
    up, _ = obstacle_potential(d + h, eps)
    down, _ = obstacle_potential(d - h, eps)
    np.testing.assert_allclose(slope, (up - down) / (2 * h), atol=1e-6)
    # continuous at the kinks: both pieces meet at d = 0 and d = ε
    for kink in (0.0, eps):
        left, _ = obstacle_potential(kink - 1e-12, eps)
        right, _ = obstacle_potential(kink + 1e-12, eps)
        assert abs(left - right) < 1e-10


@pytest.mark.parametrize("eps", [0.0, -0.01, np.inf, np.nan])
def test_potential_rejects_a_bad_margin(eps):
    with pytest.raises(ValueError, match="epsilon must be a positive number"):
        obstacle_potential([0.0], eps)


# ------------------------------------------------------------- obstacle cost
def test_cost_is_the_potential_summed_over_the_clearance_rows(clutter, line):
    problem, cost, _ = clutter
    distances = cost.symbolic.clearances(line)  # (N+1, rows)
    expected = obstacle_potential(distances, cost.epsilon)[0].sum(axis=1)
    np.testing.assert_allclose(cost.configuration_cost(line), expected, rtol=1e-12)
    assert expected.max() > 0.5  # the hand inside the pillar: 78 mm deep, > 10 rows


def test_cost_of_a_trajectory_samples_every_interval(clutter, line):
    problem, cost, _ = clutter
    r = cost.resolution
    s = np.arange(r)[None, :, None] / r
    samples = np.concatenate(
        [((1 - s) * line[:-1, None] + s * line[1:, None]).reshape(-1, 7), line[-1:]]
    )
    terms = cost.evaluate(line)
    assert terms.total == pytest.approx(cost.configuration_cost(samples).sum() / r, rel=1e-12)
    assert terms.per_knot.sum() == pytest.approx(terms.total, rel=1e-12)
    assert terms.per_knot.shape == (problem.knots + 1,)
    least = cost.symbolic.clearances(samples).min(axis=1)
    assert terms.least.min() == pytest.approx(least.min(), abs=1e-12)
    assert terms.least.min() < -0.07  # measured −0.078 m: the pillar


def test_gradient_matches_central_differences(clutter, line):
    _, cost, _ = clutter
    gradient = cost.gradient(line)
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(3):
        direction = rng.standard_normal(line.shape)
        numeric = (cost.value(line + h * direction) - cost.value(line - h * direction)) / (2 * h)
        # measured relative error 1e-11 .. 6e-11; a gradient that puts each sample on the
        # knot before it (no (1 − s) / s split) is off by 3–20 %, one without the 1/r weight
        # by 200 %
        assert np.sum(gradient * direction) == pytest.approx(numeric, rel=1e-6)


def test_cost_is_zero_beyond_the_margin():
    problem = _problem("empty", START, END)
    cost = ObstacleCost(problem, epsilon=0.05)
    terms = cost.evaluate(problem.straight_line(END))
    assert terms.least.min() > 0.2  # measured 0.27 m: the margin 0.05 m is far away
    assert terms.total == 0.0
    assert not terms.gradient.any()
    # a margin beyond the clearance makes it count
    assert (
        ObstacleCost(problem, epsilon=0.3, symbolic=cost.symbolic).value(problem.straight_line(END))
        > 0
    )


def test_pushing_along_minus_the_gradient_lowers_the_cost(clutter, line):
    _, cost, _ = clutter
    terms = cost.evaluate(line)
    moved = line - 1e-3 * terms.gradient / np.abs(terms.gradient).max()
    assert cost.value(moved) < terms.total
    assert cost.value(line + 1e-3 * terms.gradient / np.abs(terms.gradient).max()) > terms.total


def test_evaluate_many_equals_one_at_a_time(clutter, line):
    _, cost, _ = clutter
    shifted = line + np.linspace(0, 0.05, len(line))[:, None]
    both = cost.evaluate_many(np.stack([line, shifted]), gradient=True)
    for terms, knots in zip(both, (line, shifted), strict=True):
        alone = cost.evaluate(knots)
        assert terms.total == pytest.approx(alone.total, rel=1e-12)
        np.testing.assert_allclose(terms.per_knot, alone.per_knot, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(terms.gradient, alone.gradient, rtol=1e-12, atol=1e-15)


def test_self_pairs_add_rows():
    problem = _problem("empty", START, END, knots=4)
    with_self = ObstacleCost(problem, self_pairs=True)
    assert with_self.symbolic.size > SymbolicArm.from_arm(problem.arm).size


def test_obstacle_cost_rejects_bad_input(clutter, line):
    problem, cost, _ = clutter
    with pytest.raises(ValueError, match="TrajectoryProblem"):
        ObstacleCost("table_clutter")
    with pytest.raises(ValueError, match="epsilon must be a positive number"):
        ObstacleCost(problem, epsilon=0, symbolic=cost.symbolic)
    with pytest.raises(
        ValueError, match=r"^resolution \(points per interval\) must be a whole number >= 1, got 0$"
    ):
        ObstacleCost(problem, resolution=0, symbolic=cost.symbolic)
    with pytest.raises(ValueError, match="self_pairs"):
        ObstacleCost(problem, self_pairs=True, symbolic=cost.symbolic)
    with pytest.raises(ValueError, match=r"shape \(21, 7\)"):
        cost.evaluate(line[:-1])
    with pytest.raises(ValueError, match=r"\(K, 21, 7\)"):
        cost.evaluate_many(line)
    with pytest.raises(ValueError, match=r"shape \(M, 7\)"):
        cost.configuration_cost(np.zeros((3, 6)))


# ------------------------------------------------------------------ smoothness
def test_smoothness_sums_squared_differences():
    rng = np.random.default_rng(0)
    q = rng.standard_normal((6, 7))
    velocity = sum(np.sum((q[k + 1] - q[k]) ** 2) for k in range(5)) / 2
    padded = [q[0], *q, q[-1]]
    acceleration = (
        sum(np.sum((padded[k + 1] - 2 * padded[k] + padded[k - 1]) ** 2) for k in range(1, 7)) / 2
    )
    assert smoothness(q, 1) == pytest.approx(velocity, rel=1e-12)
    assert smoothness(q, 2) == pytest.approx(acceleration, rel=1e-12)
    # the rest before and after counts: a straight line at constant speed still accelerates
    # at its two ends, and a still arm costs nothing
    ramp = np.linspace(0, 1, 6)[:, None] * np.ones(7)
    assert smoothness(ramp, 2) == pytest.approx(2 * 7 * 0.2**2 / 2, rel=1e-12)
    assert smoothness(np.ones((6, 7)), 1) == smoothness(np.ones((6, 7)), 2) == 0.0


def test_smoothness_rejects_bad_input():
    with pytest.raises(ValueError, match="order must be 1"):
        smoothness(np.zeros((4, 7)), 3)
    with pytest.raises(ValueError, match=r"shape \(N\+1, dof\)"):
        smoothness(np.zeros(7))


def test_objective_weights_its_terms(clutter, line):
    _, cost, _ = clutter
    chomp = TrajectoryObjective(cost, obstacle_weight=0.1, order=1)
    stomp = TrajectoryObjective(cost, smoothness_weight=2.0, order=2)
    value = cost.value(line)
    assert chomp(line) == pytest.approx(smoothness(line, 1) + 0.1 * value, rel=1e-12)
    assert stomp(line) == pytest.approx(2 * smoothness(line, 2) + value, rel=1e-12)
    np.testing.assert_allclose(chomp.along(np.stack([line, line])), [chomp(line)] * 2)
    with pytest.raises(ValueError, match="obstacle_weight must be a number >= 0"):
        TrajectoryObjective(cost, obstacle_weight=-1)
    with pytest.raises(ValueError, match="ObstacleCost"):
        TrajectoryObjective("cost")
    with pytest.raises(ValueError, match=r"iterations \+ 1"):
        chomp.along(line)
