"""labkit.imitation.policies and labkit.imitation.dagger: the learner's feature map, the policy,
what a DAgger run returns, and how they travel from the student's worker to the grader."""

from __future__ import annotations

import numpy as np
import pytest

import labkit  # noqa: F401  (picks the rendering backend before mujoco is imported)
from labkit.grading.wire import decode_value, encode_value
from labkit.imitation.dagger import DaggerRun, DataEfficiency, data_efficiency
from labkit.imitation.policies import FeaturePolicy, FourierFeatures
from labkit.imitation.reaching import ReachingTask, rollout


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 4)) * [1.0, 10.0, 0.1, 1.0] + [0.0, 5.0, 0.0, -3.0]
    return x, np.column_stack([np.sin(x[:, 0]), x[:, 1] / 10])


def test_features_standardise_and_are_fixed_by_the_seed(data):
    x, _ = data
    f = FourierFeatures.fit(x, count=20, bandwidth=2.0, seed=4)
    assert f.inputs == 4 and f.size == 20 + 4 + 1
    phi = f(x)
    assert phi.shape == (50, 25)
    z = phi[:, 20:24]  # the standardised observation: mean 0, standard deviation 1
    assert np.allclose(z.mean(0), 0.0, atol=1e-12) and np.allclose(z.std(0), 1.0)
    assert np.allclose(phi[:, -1], 1.0) and np.all(np.abs(phi[:, :20]) <= 1.0)
    # the cosines are cos(zΩ + b) with Ω of standard deviation 1/bandwidth
    assert np.allclose(phi[:, :20], np.cos(z @ f.frequencies + f.phases))
    big = FourierFeatures.fit(x, count=4000, bandwidth=2.0, seed=0)
    assert big.frequencies.std() == pytest.approx(0.5, rel=0.03)
    same = FourierFeatures.fit(x, count=20, bandwidth=2.0, seed=4)
    other = FourierFeatures.fit(x, count=20, bandwidth=2.0, seed=5)
    assert np.array_equal(same.frequencies, f.frequencies)
    assert not np.allclose(other.frequencies, f.frequencies)
    assert np.allclose(f(x[3]), phi[3])  # one observation → one feature vector


def test_a_policy_is_features_times_weights(data):
    x, y = data
    f = FourierFeatures.fit(x, count=10)
    w = np.random.default_rng(1).normal(size=(f.size, 2))
    policy = FeaturePolicy(f, w)
    assert policy.outputs == 2
    assert np.allclose(policy(x), f(x) @ w)
    assert policy(x[0]).shape == (2,)
    with pytest.raises(ValueError):
        policy.weights[0, 0] = 1.0  # frozen


def test_errors_name_what_was_expected(data):
    x, _ = data
    f = FourierFeatures.fit(x, count=10)
    with pytest.raises(ValueError, match=r"weights must have shape \(15, m\)"):
        FeaturePolicy(f, np.zeros((14, 2)))
    with pytest.raises(TypeError, match="FourierFeatures"):
        FeaturePolicy("features", np.zeros((15, 2)))
    with pytest.raises(
        ValueError, match=r"^observations must have shape \(\.\.\., 4\), got shape \(3, 5\)$"
    ):
        f(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="bandwidth must be a positive number"):
        FourierFeatures.fit(x, bandwidth=0.0)
    with pytest.raises(ValueError, match=r"^count must be a whole number >= 1, got 0$"):
        FourierFeatures.fit(x, count=0)
    with pytest.raises(ValueError, match="finite"):
        FourierFeatures.fit(np.full((3, 2), np.nan))


def test_a_dagger_run_checks_its_parts(data):
    x = np.zeros((6, 13))
    f = FourierFeatures.fit(np.random.default_rng(0).normal(size=(6, 13)), count=5)
    policy = FeaturePolicy(f, np.zeros((f.size, 7)))
    run = DaggerRun([policy, policy], x, np.zeros((6, 7)), [3, 6])
    assert run.rounds == 1 and run.policy is policy and run.sizes == (3, 6)
    with pytest.raises(ValueError, match="one expert label per observation"):
        DaggerRun([policy], x, np.zeros((5, 7)), [6])
    with pytest.raises(ValueError, match="one data set size per policy"):
        DaggerRun([policy, policy], x, np.zeros((6, 7)), [6])
    with pytest.raises(ValueError, match="must grow to the number of rows"):
        DaggerRun([policy, policy], x, np.zeros((6, 7)), [6, 3])
    with pytest.raises(TypeError, match="list of FeaturePolicy"):
        DaggerRun([lambda o: o], x, np.zeros((6, 7)), [6])


def test_a_run_travels_as_plain_data():
    """What the student's worker sends is rebuilt as the same objects by the grader."""
    rng = np.random.default_rng(2)
    f = FourierFeatures.fit(rng.normal(size=(8, 13)), count=6, seed=3)
    policies = [FeaturePolicy(f, rng.normal(size=(f.size, 7))) for _ in range(2)]
    run = DaggerRun(policies, rng.normal(size=(8, 13)), rng.normal(size=(8, 7)), [4, 8])
    blobs: list[bytes] = []
    back = decode_value(encode_value(run, blobs), blobs)
    assert isinstance(back, DaggerRun) and back.sizes == run.sizes
    assert np.array_equal(back.observations, run.observations)
    for a, b in zip(back.policies, run.policies, strict=True):
        assert np.array_equal(a.weights, b.weights)
        assert np.array_equal(a.features.frequencies, b.features.frequencies)
        assert np.allclose(a(run.observations), b(run.observations))


def test_data_efficiency_evaluates_both_learners_on_the_same_episodes():
    task = ReachingTask(horizon=20)
    calls = []

    def fit(x, y):
        calls.append(len(x))
        return task.expert_policy  # a perfect "learner" isolates the bookkeeping

    def fake_dagger(task_, x, y, rounds, episodes, rng):
        f = FourierFeatures.fit(x, count=3)
        zero = FeaturePolicy(f, np.zeros((f.size, 7)))
        sizes = [len(x) + i * episodes * task_.horizon for i in range(rounds + 1)]
        extra = [rollout(task_, zero, *task_.sample(rng)) for _ in range(rounds * episodes)]
        xs = np.vstack([x, *(r.observations for r in extra)])
        ys = np.vstack([y, *(r.expert_actions for r in extra)])
        return DaggerRun([zero] * (rounds + 1), xs, ys, sizes)

    result = data_efficiency(task, fit, fake_dagger, demos=2, rounds=2, episodes=1, test_episodes=3)
    assert isinstance(result, DataEfficiency)
    assert list(result.episodes) == [2, 3, 4]
    assert calls == [40, 60, 80]  # behaviour cloning on 2, 3, 4 expert episodes of 20 steps
    assert np.all(result.dagger == 0.0)  # the zero policy never reaches a goal
    # the expert, as the "cloned" policy, succeeds wherever it can in 20 steps
    assert np.all(result.bc == result.bc[0])
