"""labkit.trajopt's part-1 library: polynomials, Cartesian-line helpers, the 2-D problem."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import labkit
from labkit.returns import by_tag, by_value
from labkit.trajopt import (
    CartesianLine,
    Disc,
    PiecewisePolynomial,
    PlanarProblem,
    Polynomial,
    line_targets,
    manipulability,
    pose_error,
)


# ------------------------------------------------------------ polynomials
def test_a_polynomial_and_its_derivatives():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(6, 3))
    p = Polynomial(a, 2.0)
    t = np.linspace(0.1, 1.9, 7)
    h = 1e-5
    for order in range(1, 4):
        numeric = (p.derivative(t + h, order - 1) - p.derivative(t - h, order - 1)) / (2 * h)
        assert np.allclose(p.derivative(t, order), numeric, atol=1e-6)
    assert np.allclose(p.position(0.0), a[0]) and p.position(0.0).shape == (3,)
    assert np.allclose(p.derivative(1.0, 5), 120 * a[5])
    assert np.allclose(p.derivative(1.0, 6), 0.0)  # beyond the order: zero
    times, positions = p.sample(11)
    assert times.shape == (11,) and positions.shape == (11, 3)


def test_a_polynomial_rejects_bad_input():
    with pytest.raises(ValueError, match="lowest power first"):
        Polynomial(np.zeros((2, 2, 2)), 1.0)
    with pytest.raises(ValueError, match="duration must be a positive"):
        Polynomial(np.zeros((4, 2)), 0.0)
    with pytest.raises(ValueError, match="finite"):
        Polynomial([[np.nan]], 1.0)
    with pytest.raises(ValueError, match=r"must lie in \[0, 1\]"):
        Polynomial(np.zeros((4, 2)), 1.0).position(1.5)


def test_a_piecewise_polynomial_plays_its_segments_in_turn():
    first = Polynomial([[0.0], [1.0]], 1.0)  # q = t
    second = Polynomial([[1.0], [0.0], [1.0]], 2.0)  # q = 1 + t²
    piece = PiecewisePolynomial((first, second))
    assert np.allclose(piece.knot_times, [0, 1, 3]) and piece.duration == 3.0
    assert np.allclose(piece.position([0.5, 1.0, 2.0, 3.0])[:, 0], [0.5, 1.0, 2.0, 5.0])
    assert np.allclose(piece.velocity([0.5, 2.0])[:, 0], [1.0, 2.0])
    with pytest.raises(ValueError, match="same number of joints"):
        PiecewisePolynomial((first, Polynomial(np.zeros((2, 2)), 1.0)))
    with pytest.raises(ValueError, match="non-empty sequence of Polynomial"):
        PiecewisePolynomial(())


def test_polynomials_and_lines_cross_the_wire_as_plain_data():
    piece = PiecewisePolynomial(
        (Polynomial(np.ones((4, 2)), 1.0), Polynomial(np.ones((4, 2)), 2.0))
    )
    entry = by_value(piece)
    rebuilt = by_tag(entry.tag).from_plain(*entry.to_plain(piece))
    assert np.allclose(rebuilt.position([0.3, 2.5]), piece.position([0.3, 2.5]))
    with pytest.raises(TypeError):
        by_tag(entry.tag).from_plain("not", "lists")
    line = CartesianLine(np.zeros((3, 3)), np.zeros((1, 7)), False, "stopped")
    entry = by_value(line)
    again = by_tag(entry.tag).from_plain(*entry.to_plain(line))
    assert again.reason == "stopped" and again.configurations.shape == (1, 7)


# ------------------------------------------------------------ Cartesian helpers
def test_the_pose_error_is_the_rotation_vector_for_small_turns():
    arm = labkit.load_arm("empty")
    x, r = arm.fk(arm.home)
    assert np.allclose(pose_error(arm, arm.home, x, r), 0.0, atol=1e-12)
    turn = np.array([0.01, -0.02, 0.015])
    target = Rotation.from_rotvec(turn).as_matrix() @ r  # turned in the world frame
    error = pose_error(arm, arm.home, x + [0.1, 0, 0], target)
    assert np.allclose(error[:3], [0.1, 0, 0])
    assert np.allclose(error[3:], turn, atol=1e-5)
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        pose_error(arm, arm.home, x, np.eye(2))


def test_manipulability_falls_at_a_stretched_elbow():
    arm = labkit.load_arm("empty")
    bent = manipulability(arm, arm.home)
    stretched = arm.home.copy()
    stretched[3] = arm.upper[3]  # the elbow as straight as its limit allows (-0.07 rad)
    stretched[5] = 0.0
    assert manipulability(arm, stretched) < 0.2 * bent


def test_line_targets_and_the_line_result_check_themselves():
    targets = line_targets([0, 0, 0], [1, 2, 3], 4)
    assert targets.shape == (5, 3) and np.allclose(targets[2], [0.5, 1.0, 1.5])
    with pytest.raises(ValueError, match=r"^steps must be a whole number >= 1, got 0$"):
        line_targets([0, 0, 0], [1, 1, 1], 0)
    with pytest.raises(ValueError, match="complete=True but 1 of 5"):
        CartesianLine(targets, np.zeros((1, 7)), True)
    with pytest.raises(ValueError, match="needs a reason"):
        CartesianLine(targets, np.zeros((1, 7)), False, " ")
    with pytest.raises(ValueError, match="at most one each"):
        CartesianLine(targets, np.zeros((6, 7)), False, "too many")


# ------------------------------------------------------------ the 2-D problem
def _problem(**kwargs) -> PlanarProblem:
    return PlanarProblem(np.array([-2.0, 0.0]), np.array([2.0, 0.0]), **kwargs)


def test_planar_guesses_and_measures():
    problem = _problem(discs=(Disc((0.0, 0.0), 1.0),), safety=0.1, knots=10)
    straight = problem.straight_guess()
    assert straight.shape == (11, 2) and np.isclose(problem.cost(straight), 16 / 10)
    left, right = problem.detour_guess(1), problem.detour_guess(-1)
    assert left[5, 1] > 1.1 and right[5, 1] < -1.1  # around the disc and its safety ring
    assert not problem.violations(left) and not problem.violations(right)
    broken = problem.violations(straight)
    assert broken and "too close to the disc at (0, 0)" in broken[0]
    assert problem.clearances(straight).min() == pytest.approx(-1.1)
    moved = left.copy()
    moved[-1] += 0.5
    assert any("from the goal" in v for v in problem.violations(moved))
    with pytest.raises(ValueError, match=r"\(11, 2\)"):
        problem.cost(np.zeros((10, 2)))


def test_a_step_bound_is_checked_and_must_be_feasible():
    problem = _problem(discs=(), knots=10, max_step=0.45)
    assert not problem.violations(problem.straight_guess())  # steps of 0.4
    jumpy = problem.straight_guess()
    jumpy[5] += [0.0, 0.5]
    assert any("more than max_step" in v for v in problem.violations(jumpy))
    with pytest.raises(ValueError, match="no path of 10 steps of at most 0.3"):
        _problem(discs=(), knots=10, max_step=0.3)


def test_planar_problems_reject_bad_input():
    with pytest.raises(ValueError, match="start .* lies within the safety distance"):
        PlanarProblem(np.array([0.5, 0.0]), np.array([2.0, 0.0]))
    with pytest.raises(ValueError, match="radius must be positive"):
        Disc((0, 0), -1.0)
    with pytest.raises(ValueError, match=r"^knots must be a whole number >= 2, got 1$"):
        _problem(knots=1)
    with pytest.raises(ValueError, match="side must be"):
        _problem().detour_guess(0)
