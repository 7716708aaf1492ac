"""The labkit.world2d package: its public names, pickling, and the two-link arm's C-space.

Signed distances, grids and the named worlds are tested in tests/test_planning_lib.py.
"""

from __future__ import annotations

import importlib
import pickle

import numpy as np
import pytest

import labkit.world2d as world2d
from labkit.planning import PlanningProblem
from labkit.world2d import Circle, OccupancyGrid, Polygon, Rect, TwoLinkArm, World2D, make_world

#: the names students and the exercises import (``from labkit.world2d import ...``)
PUBLIC = {"Rect", "Circle", "Polygon", "Shape", "World2D", "OccupancyGrid", "WORLDS", "make_world"}


def test_every_public_name_is_importable_from_the_package():
    assert PUBLIC | {"TwoLinkArm"} == set(world2d.__all__)
    for name in world2d.__all__:
        assert getattr(world2d, name) is not None
    for module in ("shapes", "world", "grid", "worlds", "two_link"):
        part = importlib.import_module(f"labkit.world2d.{module}")
        for name in part.__all__:  # each concept module's names are the package's
            assert getattr(world2d, name) is getattr(part, name), (module, name)


@pytest.mark.parametrize("name", ["polygons", "forest", "maze"])
def test_worlds_and_problems_pickle_and_answer_the_same(name):
    world = make_world(name, seed=3)
    copy = pickle.loads(pickle.dumps(world))
    points = np.random.default_rng(0).uniform(0, 10, size=(50, 2))
    np.testing.assert_array_equal(
        copy.signed_distance_batch(points), world.signed_distance_batch(points)
    )
    assert [type(o) for o in copy.obstacles] == [type(o) for o in world.obstacles]
    problem = pickle.loads(pickle.dumps(PlanningProblem.from_world(world)))
    np.testing.assert_array_equal(
        problem.is_valid_batch(points),
        world.is_free_batch(points) & (world.signed_distance_batch(points) > problem.margin),
    )


def test_shapes_check_their_input():
    with pytest.raises(
        ValueError, match=r"^Circle.center \(x, y\) must have shape \(2,\), got shape \(3,\)$"
    ):
        Circle((0, 0, 0), 1.0)
    with pytest.raises(ValueError, match="Rect needs upper > lower"):
        Rect((1, 1), (0, 2))
    with pytest.raises(ValueError, match="at least 3 vertices"):
        Polygon([(0, 0), (1, 1)])
    with pytest.raises(TypeError, match="Rect, Circle or Polygon"):
        World2D((0, 0), (1, 1), ["wall"])


# ------------------------------------------------------------- two-link arm
def test_two_link_joints_are_the_forward_kinematics():
    arm = TwoLinkArm((1.0, 0.8))
    np.testing.assert_allclose(arm.joints([0.0, 0.0])[0], [[0, 0], [1, 0], [1.8, 0]], atol=1e-12)
    joints = arm.joints([[np.pi / 2, -np.pi / 2], [np.pi, np.pi / 2]])
    np.testing.assert_allclose(joints[0], [[0, 0], [0, 1], [0.8, 1]], atol=1e-12)
    np.testing.assert_allclose(joints[1], [[0, 0], [-1, 0], [-1, -0.8]], atol=1e-12)
    points = arm.points([0.3, 0.4], samples=5)
    assert points.shape == (1, 10, 2)
    np.testing.assert_allclose(points[0, [0, 4, 9]], arm.joints([0.3, 0.4])[0], atol=1e-12)
    # evenly spaced along each link: 4 gaps of l1/4 on the first, l2/4 on the second
    gaps = np.linalg.norm(np.diff(points[0], axis=0), axis=1)
    np.testing.assert_allclose(gaps[[0, 1, 2, 3]], 0.25)
    np.testing.assert_allclose(gaps[[5, 6, 7, 8]], 0.2)


def test_two_link_configuration_space_marks_the_colliding_angles():
    workspace = World2D((-2, -2), (2, 2), [Circle((1.1, 1.0), 0.35, "disc")], "workspace")
    arm = TwoLinkArm((1.0, 0.8))
    cspace = arm.configuration_space(workspace, cells=120)
    assert isinstance(cspace, OccupancyGrid) and cspace.shape == (120, 120)
    assert cspace.extent == pytest.approx((-np.pi, np.pi, -np.pi, np.pi))
    towards = np.arctan2(1.0, 1.1)  # link 2 reaches 1.8 m, the disc spans 1.14–1.84 m
    cell = tuple(cspace.cell_of([towards, 0.0]))
    assert cspace.occupied[cell]
    assert not cspace.occupied[tuple(cspace.cell_of([towards - np.pi, 0.0]))]
    # (0, towards) keeps the hand 0.66 m from the disc's centre: a transposed grid fails here
    assert not cspace.occupied[tuple(cspace.cell_of([0.0, towards]))]
    # every cell agrees with the arm's own collision test at its centre
    centres = cspace.cell_center(np.argwhere(np.ones(cspace.shape, bool)))
    np.testing.assert_array_equal(
        arm.in_collision_batch(workspace, centres), cspace.occupied.ravel()
    )
    assert 0.02 < cspace.occupied.mean() < 0.1  # measured 0.046: a band of angles, not a dot


def test_two_link_arm_checks_its_input():
    with pytest.raises(ValueError, match="two positive numbers"):
        TwoLinkArm((1.0, -0.5))
    with pytest.raises(ValueError, match=r"shape \(2,\) or \(N, 2\)"):
        TwoLinkArm().joints([0.1, 0.2, 0.3])
    with pytest.raises(
        ValueError, match=r"^cells \(per axis\) must be a whole number >= 2, got 1$"
    ):
        TwoLinkArm().configuration_space(make_world("empty"), cells=1)
