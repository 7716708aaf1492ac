"""labkit.imitation.kinesthetic: a hand-guided Franka recording, its timing and its noise."""

from __future__ import annotations

import numpy as np
import pytest

import labkit
from labkit.imitation.kinesthetic import KinestheticRecording, kinesthetic_recording


@pytest.fixture(scope="module")
def arm():
    return labkit.load_arm("table")


def _waypoints(arm):
    return [
        arm.home,
        arm.home + [0.4, 0.2, 0.0, 0.3, 0.0, -0.2, 0.0],
        arm.home + [0.8, 0.0, 0.1, 0.5, 0.0, 0.0, 0.2],
    ]


def test_a_quiet_recording_is_minimum_jerk_through_the_waypoints(arm):
    points = np.array(_waypoints(arm))
    run = kinesthetic_recording(arm, points, 2.0, np.random.default_rng(0), tremor=0.0, noise=0.0)
    assert isinstance(run, KinestheticRecording)
    assert run.q.shape == (201, 7) and run.hand.shape == (201, 3) and run.dt == pytest.approx(0.01)
    assert np.allclose(run.q[0], points[0]) and np.allclose(run.q[-1], points[-1])
    assert np.allclose(run.hand[50], arm.fk(run.q[50])[0])
    # each segment starts and ends at rest: the waypoint in the middle is passed at rest
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    middle = int(round(200 * lengths[0] / lengths.sum()))
    assert np.allclose(run.q[middle], points[1], atol=1e-6)
    speed = np.linalg.norm(np.diff(run.q, axis=0), axis=1) / run.dt
    assert speed[middle - 1] < 0.02 * speed.max()
    # the minimum-jerk profile peaks at 15/8 of the mean speed in the middle of a segment
    first = speed[:middle]
    assert first.max() == pytest.approx(15 / 8 * lengths[0] / (middle * run.dt), rel=0.02)


def test_the_hand_wanders_and_the_recording_starts_and_ends_at_rest(arm):
    points = _waypoints(arm)
    quiet = kinesthetic_recording(arm, points, 3.0, np.random.default_rng(1), tremor=0.0, noise=0.0)
    a = kinesthetic_recording(arm, points, 3.0, np.random.default_rng(1), noise=0.0)
    b = kinesthetic_recording(arm, points, 3.0, np.random.default_rng(2), noise=0.0)
    wander = a.q - quiet.q
    assert wander.std() == pytest.approx(0.02 * np.mean(np.sin(np.pi * a.t / 3.0) ** 2), rel=0.5)
    assert np.abs(wander[0]).max() < 1e-12 and np.abs(wander[-1]).max() < 1e-12
    assert not np.allclose(a.q, b.q)
    # smooth: the wander moves a joint by well under a milliradian between readings
    assert np.abs(np.diff(wander, axis=0)).max() < 2e-3


def test_errors_say_what_was_expected(arm):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"at least two Franka configurations, shape \(k, 7\)"):
        kinesthetic_recording(arm, [arm.home], 1.0, rng)
    with pytest.raises(ValueError, match="outside the joint limits"):
        kinesthetic_recording(arm, [arm.home, arm.upper + 0.1], 1.0, rng)
    with pytest.raises(ValueError, match="duration must be a positive number"):
        kinesthetic_recording(arm, _waypoints(arm), 0.0, rng)
    with pytest.raises(TypeError, match="numpy Generator"):
        kinesthetic_recording(arm, _waypoints(arm), 1.0, 0)
