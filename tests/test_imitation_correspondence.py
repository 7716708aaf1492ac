"""labkit.imitation.correspondence and what_to_imitate: the correspondence solver, the human
demonstrator and the imitation metrics."""

from __future__ import annotations

import numpy as np
import pytest

import labkit
from labkit.imitation import what_to_imitate as im
from labkit.imitation.correspondence import HumanArm, Weights, closest_motion, reach_pose
from labkit.imitation.drawing import DrawingPlane, scaled


@pytest.fixture(scope="module")
def arm() -> labkit.FrankaArm:
    return labkit.load_arm("table")


# ---------------------------------------------------------- correspondence
def _circle(plane: DrawingPlane, samples: int = 40) -> np.ndarray:
    """A circle of radius 80 mm through the plane's origin, in the world (m)."""
    s = np.linspace(0, 2 * np.pi, samples)
    return plane.to_world(np.stack([80 * np.cos(s) - 80, 80 * np.sin(s)], axis=1))


def test_a_reachable_path_is_matched_with_no_residual(arm):
    plane = DrawingPlane()
    found = closest_motion(
        arm, _circle(plane), rotation=plane.rotation, weights=Weights(orientation=1e-2)
    )
    # measured: 0.005 mm at most (the tiny posture weight), 0.003° from the pen rotation
    assert found.max_position_error < 5e-5
    assert np.nanmax(found.orientation_error) < np.radians(0.05)
    assert np.nanmax(found.direction_error) < np.radians(0.5)
    assert np.all(found.q >= arm.lower) and np.all(found.q <= arm.upper)
    reached = np.array([arm.fk(q)[0] for q in found.q])
    assert reached == pytest.approx(found.hand, abs=1e-12)
    assert found.reachable().all()


def test_a_path_beyond_reach_has_a_positive_residual(arm):
    # the circle drawn 6 times bigger reaches 1.21 m from the shoulder; the Franka 0.95 m
    too_big = scaled(DrawingPlane(), 6.0)
    found = closest_motion(arm, _circle(too_big))
    # measured: 263 mm at worst, with 42 % of the samples reached
    assert found.max_position_error > 0.15
    assert 0.1 < found.reachable().mean() < 0.9
    assert np.all(found.q >= arm.lower) and np.all(found.q <= arm.upper)


def test_a_longer_arm_demonstrates_what_the_franka_cannot_reach(arm):
    human = HumanArm()
    yaw = np.linspace(-0.8, 0.8, 30)
    angles = np.stack([yaw, np.full(30, -0.3), np.full(30, 0.1), np.full(30, 0.1)], axis=1)
    demo = human.fk(angles)  # an arc 1.147 m from the shoulder
    found = closest_motion(arm, demo)
    # the Franka gets as close as its reach: 197 mm short at every sample (measured 199.5)
    assert found.position_error == pytest.approx(np.full(30, found.position_error[0]), abs=2e-3)
    assert 0.15 < found.position_error.min() < 0.25
    # ... and still moves along the demonstration: the direction term holds
    assert np.nanmax(found.direction_error) < np.radians(2.0)


def test_the_posture_term_pulls_towards_the_demonstrated_posture(arm):
    targets = _circle(DrawingPlane(), 8)
    loose = closest_motion(arm, targets)
    reference = np.tile(loose.q[0] + 0.3 * np.array([1, 0, 1, 0, 1, 0, 1]), (8, 1))
    held = closest_motion(arm, targets, posture_reference=reference, weights=Weights(posture=1e-2))
    assert held.posture_error.mean() < np.linalg.norm(loose.q - reference, axis=1).mean()


def test_correspondence_refuses_bad_input(arm):
    with pytest.raises(ValueError, match=r"\(T, 3\)"):
        closest_motion(arm, np.zeros((5, 2)))
    with pytest.raises(ValueError, match="rotation"):
        closest_motion(arm, np.full((2, 3), 0.4), weights=Weights(orientation=1.0))
    with pytest.raises(ValueError, match="posture_reference"):
        closest_motion(arm, np.full((2, 3), 0.4), posture_reference=np.zeros(6))
    with pytest.raises(ValueError, match="Weights.direction"):
        Weights(direction=-1.0)
    with pytest.raises(ValueError, match=r"^position must have shape \(3,\), got shape \(2,\)$"):
        reach_pose(arm, [2.0, 0.0], np.eye(3))


# ----------------------------------------------------------------- human arm
def test_human_arm_kinematics():
    human = HumanArm(shoulder=(0.0, 0.0, 1.0), links=(0.3, 0.3, 0.1))
    assert human.reach == pytest.approx(0.7)
    assert human.fk([0.0, 0.0, 0.0, 0.0]) == pytest.approx([0.7, 0.0, 1.0])
    # yaw a quarter turn, elbow bent down a quarter turn
    joints = human.joint_positions([np.pi / 2, 0.0, -np.pi / 2, 0.0])
    assert joints[1] == pytest.approx([0.0, 0.3, 1.0], abs=1e-12)
    assert joints[3] == pytest.approx([0.0, 0.3, 0.6], abs=1e-12)
    angles = np.random.default_rng(1).uniform(-2, 2, (10, 4))
    segments = np.linalg.norm(np.diff(human.joint_positions(angles), axis=1), axis=2)
    assert segments == pytest.approx(np.tile([0.3, 0.3, 0.1], (10, 1)))
    with pytest.raises(ValueError, match="links"):
        HumanArm(links=(0.3, -0.3, 0.1))


# ------------------------------------------------------------------ metrics
def test_metrics_tell_the_senses_of_the_same_motion_apart():
    t = np.linspace(0, 1, 50)
    a = np.stack([np.cos(3 * t), np.sin(3 * t)], axis=1) * 50
    bigger = 2 * a  # same direction, other place and speed
    faster = a[np.minimum(2 * np.arange(50), 49)]  # same path, twice as fast
    assert np.nanmax(im.direction_error(a, bigger)) < 1e-6
    assert im.position_error(a, bigger).mean() > 10
    assert im.speed_error(a, bigger, 0.02).mean() > 10
    assert im.target_error(a, a) == 0.0
    # same start and end, another timing: no target error, a position and a speed error
    assert im.target_error(a, faster) == 0.0 and im.position_error(a, faster).max() > 10
    steps = np.linalg.norm(np.diff(a[:25], axis=0), axis=1)
    assert im.speed_error(a[:25], faster[:25], 0.02) == pytest.approx(steps / 0.02, rel=2e-3)
    errors = im.compare_motions(a, bigger, 0.02)
    assert errors.direction < 1e-6 and errors.position > 10
    assert np.isnan(errors.posture)
    q = np.zeros((50, 7))
    assert im.compare_motions(a, a, 0.02, q, q + 0.1).posture == pytest.approx(0.1 * np.sqrt(7))


def test_direction_error_of_a_pause_is_nan_and_of_a_reversal_is_pi():
    a = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 0.0], [-1.0, 0.0], [-2.0, 0.0]])
    error = im.direction_error(a, b)
    assert error[0] == pytest.approx(np.pi) and np.isnan(error[1])


def test_metrics_refuse_motions_of_other_shapes():
    with pytest.raises(ValueError, match="same shape"):
        im.position_error(np.zeros((5, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"\(T, d\)"):
        im.direction_error(np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match="dt"):
        im.speed_error(np.zeros((5, 2)), np.zeros((5, 2)), 0.0)
