"""labkit.imitation.drawing: the drawing plane, the pen's rotation error and the field driven on
the simulated arm."""

from __future__ import annotations

import numpy as np
import pytest

import labkit
from labkit.imitation.drawing import (
    DrawingPlane,
    HandRun,
    drive_hand,
    drive_hands,
    perturbed_starts,
    rotation_error,
    scaled,
)

START = np.array([-60.0, 80.0])  # mm, 100 mm from the target


@pytest.fixture(scope="module")
def arm() -> labkit.FrankaArm:
    return labkit.load_arm("table")


@pytest.fixture(scope="module")
def converging(arm) -> HandRun:
    """ẋ = −2 x from START for 2 s (400 steps of 5 ms) on the table plane."""
    return drive_hand(arm, lambda x: -2.0 * x, DrawingPlane(), START)


# ------------------------------------------------------------------- plane
@pytest.mark.parametrize("plane", [DrawingPlane(), DrawingPlane.table(), DrawingPlane.wall()])
def test_plane_maps_round_trip_and_the_pen_points_at_it(plane):
    xy = np.random.default_rng(0).uniform(-150, 150, (20, 2))
    world = plane.to_world(xy)
    assert world.shape == (20, 3)
    assert plane.to_plane(world) == pytest.approx(xy, abs=1e-9)
    assert plane.off_plane(world) == pytest.approx(np.zeros(20), abs=1e-12)
    # 1 mm of data is `scale` metres on the plane; the normal is the distance off it
    assert np.linalg.norm(world[1] - world[0]) == pytest.approx(
        plane.scale * np.linalg.norm(xy[1] - xy[0])
    )
    assert plane.off_plane(world[0] + 0.02 * plane.normal) == pytest.approx(0.02)
    rotation = plane.rotation
    assert rotation.T @ rotation == pytest.approx(np.eye(3), abs=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    assert rotation[:, 2] == pytest.approx(-plane.normal)  # the pen


def test_plane_batches_keep_their_leading_shape():
    plane = DrawingPlane()
    assert plane.to_world(np.zeros((4, 5, 2))).shape == (4, 5, 3)
    assert plane.to_world([0.0, 0.0]) == pytest.approx(plane.origin)


def test_table_plane_holds_the_pen_as_the_home_pose(arm):
    # the table preset's hand rotation is that of the Franka's home pose (pen down)
    assert DrawingPlane.table().rotation == pytest.approx(arm.fk(arm.home)[1], abs=1e-6)


def test_scaled_plane_draws_bigger_around_the_same_origin():
    plane = DrawingPlane()
    big = scaled(plane, 5.0)
    assert big.scale == pytest.approx(5 * plane.scale)
    assert big.to_world([10.0, 0.0]) - big.origin == pytest.approx(
        5 * (plane.to_world([10.0, 0.0]) - plane.origin)
    )
    with pytest.raises(ValueError, match="factor"):
        scaled(plane, 0.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(u=(0.0, -2.0, 0.0)), "unit vector"),
        (dict(v=(0.0, -0.6, 0.8)), "orthogonal"),
        (dict(scale=-1e-3), "scale"),
        (
            dict(origin=(0.5, 0.0)),
            r"^DrawingPlane.origin must have shape \(3,\), got shape \(2,\)$",
        ),
    ],
)
def test_bad_planes_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DrawingPlane(**kwargs)


def test_plane_maps_refuse_wrong_shapes():
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        DrawingPlane().to_world(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        DrawingPlane().to_plane(np.zeros(2))


def test_rotation_error_is_the_small_rotation_vector():
    angle = 0.01
    turn = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    assert rotation_error(np.eye(3), turn) == pytest.approx([0, 0, angle], rel=1e-4)
    assert rotation_error(turn, turn) == pytest.approx(np.zeros(3))


# ------------------------------------------------------------------ driving
def test_a_stable_linear_field_brings_the_hand_to_the_plane_origin(converging):
    run = converging
    assert run.q.shape == (401, 7) and run.hand.shape == (401, 3)
    assert run.times[-1] == pytest.approx(2.0)
    # ideal: 100 mm · e^(−4) = 1.83 mm from the target after 2 s; on the arm 1.96 (measured)
    assert np.linalg.norm(run.field_xy[-1]) == pytest.approx(100 * np.exp(-4.0), rel=1e-3)
    assert np.linalg.norm(run.plane_xy[-1]) < 2.5
    assert run.plane_xy[0] == pytest.approx(START, abs=0.1)  # settled at the start
    # the ideal path is a straight line to the origin; the arm's ends within 0.2 mm of it
    # (0.12 measured; 6.3 mm at most early on, where the arm accelerates from rest to 200 mm/s
    # within the Franka's acceleration limits)
    assert run.tracking_error[-1] < 0.3
    assert run.tracking_error.max() < 10.0


def test_the_hand_stays_on_the_plane_and_keeps_the_pen_rotation(converging):
    # measured: 0.13 mm off the plane at most, 0.04° from the pen rotation
    assert np.abs(converging.off_plane).max() < 0.5
    assert np.degrees(converging.orientation_error.max()) < 0.5
    # the hand recorded is the arm's: the forward kinematics of the recorded angles
    arm = labkit.load_arm("table")
    assert arm.fk(converging.q[-1])[0] == pytest.approx(converging.hand[-1], abs=1e-9)


def test_the_commanded_velocity_is_the_field_at_the_drawn_point(converging):
    assert converging.commanded_xy == pytest.approx(-2.0 * converging.plane_xy, abs=1e-9)


def test_perturbed_starts_surround_the_start_and_runs_from_them_converge(arm):
    starts = perturbed_starts(START, 10.0, 3)
    assert np.linalg.norm(starts - START, axis=1) == pytest.approx(np.full(3, 10.0))
    runs = drive_hands(arm, lambda x: -2.0 * x, DrawingPlane(), starts)
    assert len(runs) == 3
    for run, start in zip(runs, starts, strict=True):
        assert run.field_xy[0] == pytest.approx(start)
        assert run.plane_xy[0] == pytest.approx(start, abs=0.1)  # the arm started there
        # each ends within 0.3 mm of its own ideal path (measured: below 0.2 mm)
        assert run.tracking_error[-1] < 0.3
        assert np.linalg.norm(run.plane_xy[-1]) < 3.0


def test_driving_refuses_bad_input(arm):
    plane = DrawingPlane()
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        drive_hand(arm, lambda x: x[:, :1], plane, START, steps=2)
    with pytest.raises(ValueError, match="whole number"):
        drive_hand(arm, lambda x: -x, plane, START, dt=0.0025, steps=2)
    with pytest.raises(ValueError, match="start_xy"):
        drive_hand(arm, lambda x: -x, plane, [1.0, 2.0, 3.0], steps=2)
    with pytest.raises(ValueError, match="out of the Franka's reach"):
        drive_hand(arm, lambda x: -x, plane, [0.0, 2000.0], steps=2)
    with pytest.raises(ValueError, match="actuation='position'"):
        drive_hand(labkit.load_arm("empty", actuation="torque"), lambda x: -x, plane, START)
