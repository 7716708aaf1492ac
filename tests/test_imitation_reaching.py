"""labkit.imitation.reaching: the Franka reaching task, its expert, rollouts, and the
compounding error of behaviour cloning (labkit.imitation.dagger), with a ridge learner on the
library's features. DAgger itself is an exercise: tests/graded/test_imitation.py."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import labkit  # noqa: F401  (picks the rendering backend before mujoco is imported)
from labkit.imitation.dagger import CompoundingError, compounding_error
from labkit.imitation.policies import FeaturePolicy, FourierFeatures
from labkit.imitation.reaching import (
    OBSERVATION_SIZE,
    Evaluation,
    ReachingTask,
    Rollout,
    evaluate,
    expert_dataset,
    rollout,
)
from labkit.robots.scenes import Box, Sphere


@pytest.fixture(scope="module")
def task() -> ReachingTask:
    return ReachingTask()


# ------------------------------------------------- a learner (not the exercise's code)
def ridge_policy(x: np.ndarray, y: np.ndarray, ridge: float = 1e-3) -> FeaturePolicy:
    """Ridge regression on the library's Fourier features, by least squares on the augmented
    system (the exercise writes the normal equations)."""
    features = FourierFeatures.fit(x)
    phi = features(x)
    size = phi.shape[1]
    a = np.vstack([phi, np.sqrt(ridge * len(x)) * np.eye(size)])
    b = np.vstack([y, np.zeros((size, y.shape[1]))])
    return FeaturePolicy(features, np.linalg.lstsq(a, b, rcond=None)[0])


# ------------------------------------------------------------------ the expert
def test_the_expert_succeeds(task):
    result = evaluate(task, task.expert_policy, 40, np.random.default_rng(0))
    # measured 700 of 700 episodes (seeds 0-2), final error ≤ 3.3 mm, the hand within 2 cm
    # by step 49 of 60 at worst, at least 26 mm between the arm and the ball (20 measured)
    assert isinstance(result, Evaluation) and result.episodes == 40
    assert result.success_rate == 1.0 and result.collision_rate == 0.0
    assert result.mean_final_error < 0.005
    assert "success 100%" in str(result)


def test_the_expert_goes_over_the_ball_toward_the_goal(task):
    q0, goal = task.sample(np.random.default_rng(3))
    run = rollout(task, task.expert_policy, q0, goal)
    ball = np.array(task.ball.pos)
    # the start and the goal are on either side of the ball; the hand passes above it
    assert run.hand[0, 1] < ball[1] < goal[1]
    crossing = np.argmin(np.abs(run.hand[:, 1] - ball[1]))
    assert run.hand[crossing, 2] > ball[2] + task.ball.radius
    # the error shrinks to the goal, with actions within the velocity limits
    assert run.errors[-1] < 0.005 < run.errors[0]
    assert np.all(np.abs(run.expert_actions) <= task.velocity_limits + 1e-12)


def test_the_expert_policy_is_the_expert_of_the_decoded_observation(task):
    q0, goal = task.sample(np.random.default_rng(1))
    observation = task.observation(q0, goal)
    assert observation.shape == (OBSERVATION_SIZE,)
    hand = task.hand(q0)
    assert np.allclose(observation, np.concatenate([q0, hand, goal - hand]))
    q, decoded_goal = task.decode(observation)
    assert np.allclose(q, q0) and np.allclose(decoded_goal, goal)
    assert np.allclose(task.expert_policy(observation), task.expert(q0, goal))


# --------------------------------------------------------------------- rollouts
def test_rollout_shapes_and_kinematic_integration(task):
    q0, goal = task.sample(np.random.default_rng(2))
    run = rollout(task, task.expert_policy, q0, goal)
    T = task.horizon
    assert isinstance(run, Rollout)
    assert run.observations.shape == (T, OBSERVATION_SIZE)
    assert run.actions.shape == run.expert_actions.shape == (T, 7)
    assert run.q.shape == (T + 1, 7) and run.hand.shape == (T + 1, 3)
    assert np.array_equal(run.q[0], q0) and np.array_equal(run.goal, goal)
    for t in (0, 17, T - 1):
        assert np.allclose(run.q[t + 1], task.step(run.q[t], run.actions[t]))
        assert np.allclose(run.q[t + 1], run.q[t] + run.actions[t] * task.dt)  # within limits
        assert np.allclose(run.hand[t], task.hand(run.q[t]))
        assert np.allclose(run.observations[t], task.observation(run.q[t], goal))
    # the expert executes its own labels
    assert np.array_equal(run.actions, run.expert_actions)
    assert run.final_error == pytest.approx(np.linalg.norm(goal - run.hand[-1]))
    assert run.success and not run.collided


def test_rollout_labels_every_visited_state_with_the_expert(task):
    q0, goal = task.sample(np.random.default_rng(4))
    drift = np.array([0.3, 0.0, -0.2, 0.0, 0.1, 0.0, 0.0])
    run = rollout(task, lambda o: drift, q0, goal)
    assert np.allclose(run.actions, drift)  # what was executed
    for t in (0, 10, task.horizon - 1):
        assert np.allclose(run.expert_actions[t], task.expert(run.q[t], goal))
    # the labels differ from the executed actions: they pull toward the goal
    assert not np.allclose(run.expert_actions, drift)
    assert not run.success


def test_actions_are_clipped_to_the_velocity_limits_and_q_to_the_joint_limits(task):
    q0, goal = task.sample(np.random.default_rng(5))
    run = rollout(task, lambda o: np.full(7, 100.0), q0, goal)
    assert np.allclose(run.actions, task.velocity_limits)
    assert np.all(run.q >= task.lower) and np.all(run.q <= task.upper)
    assert np.allclose(run.q[-1], task.upper)


def test_a_collision_is_detected_and_fails_the_episode(task):
    q0, goal = task.sample(np.random.default_rng(6))
    # the shoulder forward: the hand goes down into the table
    run = rollout(task, lambda o: np.array([0.0, 1.0, 0, 0, 0, 0, 0]), q0, goal)
    assert run.collided and not run.success
    assert task.in_collision(run.q[-1]) and not task.in_collision(q0)


def test_injected_noise_perturbs_what_is_executed_not_the_labels(task):
    q0, goal = task.sample(np.random.default_rng(7))
    run = rollout(
        task, task.expert_policy, q0, goal, expert_noise=0.2, rng=np.random.default_rng(0)
    )
    assert not np.allclose(run.actions, run.expert_actions)
    residual = run.actions - run.expert_actions
    assert 0.1 < residual.std() < 0.3  # N(0, 0.2²) rad/s
    for t in (0, 30):
        assert np.allclose(run.expert_actions[t], task.expert(run.q[t], goal))


# ---------------------------------------------------------------- determinism
def test_a_seed_fixes_the_data_and_the_evaluation(task):
    x1, y1 = expert_dataset(task, 2, np.random.default_rng(11), noise=0.1)
    x2, y2 = expert_dataset(task, 2, np.random.default_rng(11), noise=0.1)
    x3, _ = expert_dataset(task, 2, np.random.default_rng(12), noise=0.1)
    assert x1.shape == (2 * task.horizon, OBSERVATION_SIZE) and y1.shape == (2 * task.horizon, 7)
    assert np.array_equal(x1, x2) and np.array_equal(y1, y2)
    assert not np.allclose(x1, x3)
    e1 = evaluate(task, lambda o: np.zeros(7), 3, np.random.default_rng(5))
    e2 = evaluate(task, lambda o: np.zeros(7), 3, np.random.default_rng(5))
    assert e1 == e2 and e1.success_rate == 0.0


def test_samples_lie_in_the_goal_box_and_start_near_the_nominal_pose(task):
    rng = np.random.default_rng(0)
    samples = [task.sample(rng) for _ in range(50)]
    goals = np.array([g for _, g in samples])
    starts = np.array([q for q, _ in samples])
    assert np.all(goals >= task.goal_low) and np.all(goals <= task.goal_high)
    assert np.std(starts - task.nominal) == pytest.approx(task.start_noise, rel=0.2)
    assert not any(task.in_collision(q) for q in starts)


# ------------------------------------------------------------------ bad input
def test_errors_name_what_was_expected(task):
    with pytest.raises(ValueError, match="valid scenes: empty, table"):
        ReachingTask(scene="kitchen")
    with pytest.raises(TypeError, match="labkit.Sphere"):
        ReachingTask(ball=Box(pos=(0.5, 0, 0.4), size=(0.1, 0.1, 0.1)))
    with pytest.raises(
        ValueError, match=r"^ReachingTask.horizon \(steps\) must be a whole number >= 1, got 0$"
    ):
        ReachingTask(horizon=0)
    with pytest.raises(ValueError, match="dt must be a positive number"):
        ReachingTask(dt=-0.05)
    with pytest.raises(ValueError, match="goal_low"):
        ReachingTask(goal_low=(0.6, 0.3, 0.4), goal_high=(0.4, 0.2, 0.3))
    q0, goal = task.sample(np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"q0 must have shape \(7,\)"):
        rollout(task, task.expert_policy, q0[:6], goal)
    with pytest.raises(ValueError, match=r"goal must have shape \(3,\)"):
        rollout(task, task.expert_policy, q0, [0.5, 0.2])
    with pytest.raises(ValueError, match="7 finite joint velocities"):
        rollout(task, lambda o: np.zeros(6), q0, goal)
    with pytest.raises(TypeError, match="function of the observation"):
        rollout(task, "expert", q0, goal)
    with pytest.raises(TypeError, match="needed for expert_noise"):
        rollout(task, task.expert_policy, q0, goal, expert_noise=0.1)
    with pytest.raises(ValueError, match="expert_noise must be ≥ 0"):
        rollout(task, task.expert_policy, q0, goal, expert_noise=-1.0)
    with pytest.raises(TypeError, match="numpy Generator"):
        task.sample(0)
    with pytest.raises(ValueError, match=r"^episodes must be a whole number >= 1, got 0$"):
        evaluate(task, task.expert_policy, 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"observation must have shape \(13,\)"):
        task.expert_policy(np.zeros(7))
    with pytest.raises(dataclasses.FrozenInstanceError):
        task.horizon = 10


# ------------------------------------------------------------- compounding error
def test_behaviour_cloning_errs_more_on_its_own_states_than_on_the_experts(task):
    x, y = expert_dataset(task, 10, np.random.default_rng(0))
    drift = compounding_error(task, ridge_policy(x, y), 10, np.random.default_rng(7))
    assert isinstance(drift, CompoundingError) and drift.episodes == 10
    assert drift.own.shape == drift.expert.shape == (task.horizon,)
    # same error at the start (the same first state); in the last third (steps 40-59)
    # measured 0.58 rad/s on its own states (30 episodes), 0.17 on the expert's: the drift
    # compounds
    assert drift.own[0] == pytest.approx(drift.expert[0])
    assert drift.own[40:].mean() > 2 * drift.expert[40:].mean()


def test_the_expert_has_no_compounding_error(task):
    drift = compounding_error(task, task.expert_policy, 3, np.random.default_rng(1))
    assert np.allclose(drift.own, 0.0) and np.allclose(drift.expert, 0.0)


def test_a_task_survives_pickling(task):
    """The grader sends the task to the student's worker by pickle: the copy must work."""
    copy = pickle.loads(pickle.dumps(task))
    assert copy == task
    q0, goal = task.sample(np.random.default_rng(8))
    assert np.allclose(copy.expert(q0, goal), task.expert(q0, goal))
    assert np.allclose(copy.hand(q0), task.hand(q0))
    moved = ReachingTask(ball=Sphere(pos=(0.5, 0.05, 0.38), radius=0.08, name="ball"))
    again = pickle.loads(pickle.dumps(moved))
    assert again.ball == moved.ball and again != task
