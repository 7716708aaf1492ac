"""``labkit.trajopt.verify``: the grader's re-check of a Franka trajectory, kind by kind.

The valid trajectory is a slow (6 s) quintic straight joint-space move in the "table"
scene, the hand pointing down, from y = −0.35 m to y = +0.35 m at x = 0.45 m, z = 0.42 m.
Each invalid one breaks one thing, so each message kind is seen to appear for its own
fault and nowhere else.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import labkit
from labkit.trajopt.problem import GoalRegion, TrajectoryProblem, finite_differences
from labkit.trajopt.report import trajectory_report
from labkit.trajopt.verify import sample_trajectory, verify_trajectory

#: found by IK (labkit.robots.ik) for the hand at (0.45, −0.35, 0.42), joint 7 turned by π/2
#: so the hand's narrow side leads; the end mirrors it in y
START = np.array([-0.262, -0.15, -0.34, -2.082, -0.276, 2.22, 2.356])
END = START * np.array([-1, 1, -1, 1, -1, 1, 1])
SLOW, FAST = 6.0, 0.3  # seconds

#: what each kind of message says (verify_trajectory's order)
KINDS = {
    "start": "the trajectory starts at",
    "goal": "does not reach the goal",
    "joint limits": "limit",  # refined in _kind
    "velocity": "moves at",
    "torque": "needs τ",
    "torque rate": "changes at",
    "collision": "collision",
}


def _kind(message: str) -> str:
    if "rad is above its upper" in message or "rad is below its lower" in message:
        return "joint limits"
    if "outside the joint limits" in message:
        return "joint limits"
    for kind, text in KINDS.items():
        if kind != "joint limits" and text in message:
            return kind
    if "interval velocities" in message:
        return "velocity"
    if "knot torques" in message:
        return "torque"
    if "torque rates" in message:
        return "torque rate"
    raise AssertionError(f"unknown message kind: {message}")


def _kinds(messages: list[str]) -> list[str]:
    return list(dict.fromkeys(_kind(m) for m in messages))


@pytest.fixture(scope="module")
def arm():
    return labkit.load_arm("table")


@pytest.fixture(scope="module")
def goal(arm):
    position, rotation = arm.fk(END)
    return GoalRegion(position, [0.02, 0.02, 0.02], axis=rotation[:, 2], angle=0.2)


@pytest.fixture(scope="module")
def slow(arm, goal):
    return TrajectoryProblem(arm, START, goal, SLOW)


@pytest.fixture(scope="module")
def valid(slow):
    return slow.straight_line(END)


def test_the_valid_trajectory_passes_with_room(goal, slow, valid):
    assert verify_trajectory(slow, valid) == []
    assert verify_trajectory(slow, valid, resolution=40) == []
    loaded = TrajectoryProblem.from_scene("table", START, goal, SLOW)
    assert loaded.name == "table" and loaded.dt == pytest.approx(0.12)
    assert verify_trajectory(loaded, valid) == []
    report = trajectory_report(slow, valid)
    # measured: 0.29 of the torque limits, 0.098 of the velocity limits, 0.0012 of the
    # torque rate limits, 140 mm from the table: valid by far, not by luck
    assert report.peak_torque_ratio < 0.5
    assert report.peak_velocity_ratio < 0.5
    assert report.peak_torque_rate_ratio < 0.5
    assert report.min_clearance > 0.1


def test_finite_differences_are_central_with_rest_at_both_ends():
    rng = np.random.default_rng(3)
    q, dt = rng.normal(size=(6, 7)), 0.1
    velocities, accelerations = finite_differences(q, dt)
    assert velocities.shape == accelerations.shape == (6, 7)
    np.testing.assert_allclose(velocities[0], (q[1] - q[0]) / (2 * dt))
    np.testing.assert_allclose(accelerations[0], (q[1] - q[0]) / dt**2)
    np.testing.assert_allclose(velocities[3], (q[4] - q[2]) / (2 * dt))
    np.testing.assert_allclose(accelerations[3], (q[4] - 2 * q[3] + q[2]) / dt**2)
    np.testing.assert_allclose(velocities[5], (q[5] - q[4]) / (2 * dt))
    np.testing.assert_allclose(accelerations[5], (q[4] - q[5]) / dt**2)
    for bad in (np.zeros((1, 7)), np.zeros(7), [[np.nan] * 7] * 3):
        with pytest.raises(ValueError, match="positions must"):
            finite_differences(bad, dt)
    with pytest.raises(ValueError, match="dt must be a positive"):
        finite_differences(q, 0.0)


def test_too_fast_reports_velocities_torques_and_rates_matching_mj_inverse(arm, goal, valid):
    fast = TrajectoryProblem(arm, START, goal, FAST)
    messages = verify_trajectory(fast, valid)
    # measured at 0.3 s: 1.95× the velocity limit, 1.25× the torque limit, 3.05× the
    # torque rate limit (at the valid 6 s: 0.098, 0.29, 0.0012)
    assert _kinds(messages) == ["velocity", "torque", "torque rate"]
    for kind in ("velocity", "torque", "torque rate"):
        of_kind = [m for m in messages if _kind(m) == kind]
        assert len(of_kind) == 4 and of_kind[-1].startswith("... and "), of_kind  # capped

    # the torques quoted are mj_inverse on the contract's differences, computed here anew
    dt, padded = fast.dt, np.concatenate([valid[:1], valid, valid[-1:]])
    quoted = re.findall(r"knot (\d+) .*?q\[(\d)\]\) needs τ = (-?[\d.]+) N·m", " ".join(messages))
    assert len(quoted) == 3
    for k, j, value in quoted:
        k, j = int(k), int(j)
        qd = (padded[k + 2] - padded[k]) / (2 * dt)
        qdd = (padded[k + 2] - 2 * padded[k + 1] + padded[k]) / dt**2
        tau = arm.inverse_dynamics(valid[k], qd, qdd)
        assert abs(tau[j]) > 87
        assert float(value) == pytest.approx(tau[j], abs=0.05)
    velocities, accelerations = finite_differences(valid, dt)
    expected = [
        arm.inverse_dynamics(*row) for row in zip(valid, velocities, accelerations, strict=True)
    ]
    np.testing.assert_allclose(fast.torques(valid), expected)


def test_messages_come_in_the_documented_order(goal, valid):
    block = labkit.Box(pos=(0.56, 0.0, 0.40), size=(0.05, 0.05, 0.05), name="block")
    arm = labkit.load_arm("table", obstacles=[block])
    position, rotation = arm.fk(END)
    elsewhere = GoalRegion(position + [0, 0, 0.1], [0.02] * 3)
    bad = valid.copy()
    bad[0, 6] += 0.05
    bad[:, 6] += 0.7 * np.sin(np.linspace(0, np.pi, len(valid))) ** 2
    messages = verify_trajectory(TrajectoryProblem(arm, START, elsewhere, FAST), bad)
    assert _kinds(messages) == list(KINDS)


@pytest.mark.parametrize(
    ("limit", "value", "kind"),
    [
        # measured peaks of the valid trajectory: 0.212 rad/s (joint 1), 25.5 N·m (joint 2,
        # 24.0 N·m holding the start), 1.2 N·m/s
        ("velocity_limits", 0.15, "velocity"),
        ("torque_limits", [87, 25, 87, 87, 12, 12, 12], "torque"),
        ("torque_rate_limits", 0.8, "torque rate"),
    ],
)
def test_each_limit_is_checked_on_its_own(arm, goal, valid, limit, value, kind):
    problem = TrajectoryProblem(arm, START, goal, SLOW, **{limit: value})
    assert _kinds(verify_trajectory(problem, valid)) == [kind]


def test_start_goal_and_joint_limits(slow, valid):
    elsewhere = START + [0, 0, 0, 0, 0, 0, 0.05]
    messages = verify_trajectory(slow, slow.straight_line(END, start=elsewhere))
    assert _kinds(messages) == ["start"] and "joint7 (q[6]) is off by 0.05 rad" in messages[0]

    # joint 1 0.1 rad further: the hand ends 1.7 cm and 2.3 cm beyond the ±2 cm box
    short = slow.straight_line(END + [0.1, 0, 0, 0, 0, 0, 0])
    messages = verify_trajectory(slow, short)
    assert _kinds(messages) == ["goal"]
    assert "cm beyond the goal box in −x and 2.3 cm in +y" in messages[0]
    assert not slow.goal.contains(slow.arm, short[-1]) and slow.goal.contains(slow.arm, END)

    # joint 7 swings 0.7 rad out and back, up to 0.16 rad past its 2.897 rad limit
    swing = valid.copy()
    swing[:, 6] += 0.7 * np.sin(np.linspace(0, np.pi, len(valid))) ** 2
    messages = verify_trajectory(slow, swing)
    assert _kinds(messages) == ["joint limits"]
    assert "joint7 (q[6]) = 2.929 rad is above its upper limit 2.897 rad" in messages[0]
    assert messages[-1] == "... and 12 more knots outside the joint limits"


def test_the_approach_axis_is_part_of_the_goal(arm, valid):
    position, _ = arm.fk(END)
    upward = GoalRegion(position, [0.02] * 3, axis=[0, 0, 1], angle=0.3)
    messages = verify_trajectory(TrajectoryProblem(arm, START, upward, SLOW), valid)
    # the hand points down, 160.5° from +z
    assert _kinds(messages) == ["goal"] and "160.5° from the goal axis" in messages[0]


def test_a_collision_is_named_with_its_geoms_and_depth(goal, valid):
    block = labkit.Box(pos=(0.56, 0.0, 0.40), size=(0.05, 0.05, 0.05), name="block")
    problem = TrajectoryProblem(labkit.load_arm("table", obstacles=[block]), START, goal, SLOW)
    messages = verify_trajectory(problem, valid)
    assert _kinds(messages) == ["collision"] and len(messages) == 1
    # measured: from 2.60 s to 3.40 s, hand_c1 58.4 mm into the block
    assert messages[0].startswith("collision from t = 2.60 s to 3.40 s (intervals 21–28)")
    depth = float(re.search(r"hand_c1 and block, ([\d.]+) mm deep", messages[0]).group(1))
    report = trajectory_report(problem, valid)
    assert report.closest == "hand_c1–block"
    assert 1000 * report.min_clearance == pytest.approx(-depth, abs=0.05)


def test_a_collision_between_two_free_knots_is_caught(goal):
    # a wall 2 mm thick and 15 cm high across the hand's way, between knots 5 and 6 of a
    # 10-interval trajectory: the hand moves 14 cm in that 0.6 s, over the wall
    wall = labkit.Box(pos=(0.56, 0.068, 0.375), size=(0.08, 0.001, 0.075), name="wall")
    arm = labkit.load_arm("table", obstacles=[wall])
    problem = TrajectoryProblem(arm, START, goal, SLOW, knots=10)
    knots = problem.straight_line(END)
    assert not arm.in_collision_batch(knots).any()
    assert verify_trajectory(problem, knots, resolution=1) == []  # knots alone: blind
    messages = verify_trajectory(problem, knots)
    assert len(messages) == 1
    # measured: samples 3.18 s to 3.48 s collide (6 of the interval's 10), hand_c1 24.7 mm in
    assert messages[0].startswith(
        "collision from t = 3.18 s to 3.48 s (interval 5, between the knots) between hand_c1 "
        "and wall"
    )


def test_the_report_measures_what_it_says(slow, valid):
    report = trajectory_report(slow, valid)
    torques = slow.torques(valid)
    np.testing.assert_allclose(report.peak_torques, np.abs(torques).max(axis=0))
    # a monotone move along one line: the path length is the distance of its ends
    assert report.path_length == pytest.approx(np.linalg.norm(END - START), rel=1e-12)
    padded = np.concatenate([valid[:1], valid[:1], valid, valid[-1:], valid[-1:]])
    third = padded[3:] - 3 * padded[2:-1] + 3 * padded[1:-2] - padded[:-3]  # padded twice:
    # the accelerations of the padded knots, differenced once, are the N inner ones
    assert report.jerk == pytest.approx(np.sum(third[1:-1] ** 2) / slow.dt**5, rel=1e-9)
    samples = sample_trajectory(slow, valid)
    assert len(samples.configurations) == 50 * 10 + 1
    every = [slow.arm.min_distance(q).distance for q in samples.configurations[::5]]
    # the table scene's floor is far from the moving links, so arm.min_distance (floor
    # excluded, fixed links included) sees the same nearest pair
    assert report.min_clearance <= min(every) + 1e-12
    assert report.min_clearance == pytest.approx(min(every), abs=5e-4)
    assert report.row()["closest pair"] == "hand_c1–table"


def test_a_returned_trajectory_of_the_wrong_kind_gets_a_sentence(slow, valid):
    cases = {
        "got None": None,
        "got shape (50, 7)": valid[:-1],
        "got shape (51,)": valid[:, 0],
        "contain NaN or inf": np.where(np.arange(51)[:, None] == 3, np.nan, valid),
        "converting to dtype": [["a"] * 7] * 51,
    }
    for expected, positions in cases.items():
        messages = verify_trajectory(slow, positions)
        assert len(messages) == 1 and expected in messages[0], (expected, messages)


def test_bad_problems_and_arguments_raise_value_errors(arm, goal, slow, valid):
    with pytest.raises(ValueError, match="half_extents must be positive"):
        GoalRegion([0.5, 0, 0.4], [0.02, 0.0, 0.02])
    with pytest.raises(ValueError, match="both axis and angle"):
        GoalRegion([0.5, 0, 0.4], [0.02] * 3, axis=[0, 0, -1])
    with pytest.raises(ValueError, match="non-zero"):
        GoalRegion([0.5, 0, 0.4], [0.02] * 3, axis=[0, 0, 0], angle=0.1)
    with pytest.raises(
        ValueError, match=r"^GoalRegion.centre must have shape \(3,\), got shape \(2,\)$"
    ):
        GoalRegion([0.5, 0], [0.02] * 3)
    with pytest.raises(ValueError, match=r"start must have shape \(7,\)"):
        TrajectoryProblem(arm, START[:6], goal, SLOW)
    with pytest.raises(ValueError, match=r"outside the joint limits: joint4 \(q\[3\]\)"):
        TrajectoryProblem(arm, START + [0, 0, 0, 2.1, 0, 0, 0], goal, SLOW)
    with pytest.raises(ValueError, match=r"in collision: hand_c0–table \(27.2 mm deep\)"):
        TrajectoryProblem(arm, [0, 0.094, 0, -2.286, 0, 2.266, 0.785], goal, SLOW)  # IK: z 0.2
    with pytest.raises(ValueError, match="duration must be a positive"):
        TrajectoryProblem(arm, START, goal, -1.0)
    with pytest.raises(
        ValueError,
        match=r"^knots \(intervals of the trajectory\) must be a whole number >= 2, got 1$",
    ):
        TrajectoryProblem(arm, START, goal, SLOW, knots=1)
    with pytest.raises(ValueError, match="torque_limits must be positive"):
        TrajectoryProblem(arm, START, goal, SLOW, torque_limits=[87, 87, 87, 87, 12, 12, 0])
    with pytest.raises(ValueError, match="velocity_limits must be one number or 7"):
        TrajectoryProblem(arm, START, goal, SLOW, velocity_limits=[1.0, 2.0])
    with pytest.raises(ValueError, match="cannot rest at start"):
        TrajectoryProblem(arm, START, goal, SLOW, torque_limits=10.0)
    with pytest.raises(ValueError, match="goal must be a labkit.trajopt"):
        TrajectoryProblem(arm, START, (0.5, 0, 0.4), SLOW)
    with pytest.raises(ValueError, match=r"resolution \(points per interval\) must be a whole"):
        verify_trajectory(slow, valid, resolution=0)
    with pytest.raises(ValueError, match=r"positions must have shape \(51, 7\)"):
        trajectory_report(slow, valid[:-1])
