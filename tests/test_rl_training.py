"""labkit.rl.training, labkit.rl.search and labkit.rl.bandit: the running statistics, the
training record and its travel as data, the CEM loop around an update, the bandit's known
gradient (the pictures: tests/test_rl_views.py)."""

from __future__ import annotations

import numpy as np
import pytest

import labkit  # noqa: F401  (picks the rendering backend before mujoco is imported)
from labkit.grading.wire import decode_value, encode_value
from labkit.rl.bandit import LinearGaussianBandit
from labkit.rl.search import cross_entropy
from labkit.rl.training import Normaliser, Training, evaluate


def test_a_normaliser_checks_itself_and_divides_by_one_before_data():
    empty = Normaliser.empty(3)
    assert empty.count == 0 and np.array_equal(empty.std, np.ones(3))
    state = Normaliser(4, np.zeros(2), np.array([4.0, 1e-8]))
    assert np.allclose(state.variance, [1.0, 2.5e-9])
    assert state.std[1] == pytest.approx(1e-2)  # the floor
    with pytest.raises(ValueError, match="cannot be negative"):
        Normaliser(2, np.zeros(2), np.array([-1.0, 0.0]))
    with pytest.raises(ValueError, match="shape of the mean"):
        Normaliser(2, np.zeros(2), np.zeros(3))


def test_a_training_travels_as_data_and_evaluates():
    run = Training.untrained("cartpole/swingup")
    assert run.params.shape == (1, 6) and run.steps == 0
    blobs: list[bytes] = []
    back = decode_value(encode_value(run, blobs), blobs)
    assert isinstance(back, Training) and np.array_equal(back.params, run.params)
    assert back.normaliser.count == 0 and back.environment == "cartpole/swingup"
    first = evaluate(run, [3, 4], time_limit=0.2)
    again = evaluate(back, [3, 4], time_limit=0.2)
    assert [e.length for e in first] == [20, 20]
    assert [e.total_return for e in first] == [e.total_return for e in again]
    with pytest.raises(ValueError, match="valid kinds: linear, fourier"):
        Training("cartpole/swingup", "tabular", np.zeros((1, 6)), Normaliser.empty(5), [], 0)


def test_cross_entropy_follows_its_update():
    """With an update that always returns the same distribution the loop samples from it; the
    loop counts steps, records one mean return per iteration and returns the final mean."""
    seen = []

    def update(samples, returns, fraction, extra):
        seen.append((samples.copy(), returns.copy(), fraction, extra))
        return np.full(samples.shape[1], 0.1), np.full(samples.shape[1], 1e-9)

    run = cross_entropy(
        "cartpole/swingup",
        update,
        3,
        np.random.default_rng(0),
        population=4,
        elite_fraction=0.5,
        env_options={"time_limit": 0.1},
        workers=0,
    )
    assert run.curve.shape == (3,) and run.steps == 3 * 4 * 10
    assert [s[0].shape for s in seen] == [(4, 6)] * 3 and seen[0][2:] == (0.5, 0.01)
    assert np.allclose(seen[2][0], 0.1, atol=1e-6)  # sampled from the updated distribution
    assert np.allclose(run.params, 0.1)


def test_the_bandit_gradient_is_the_derivative_of_its_return():
    bandit = LinearGaussianBandit(np.array([[1.0, -0.5]]))
    w = np.array([[0.2, 0.4]])
    step = 1e-6
    numeric = np.array(
        [
            (bandit.expected_return(w + step * e, 0.3) - bandit.expected_return(w - step * e, 0.3))
            / (2 * step)
            for e in np.eye(2).reshape(2, 1, 2)
        ]
    ).reshape(1, 2)
    assert np.allclose(bandit.gradient(w), numeric, atol=1e-6)
    episodes = bandit.episodes(w, 0.3, 4000, np.random.default_rng(0))
    mean = np.mean([e.total_return for e in episodes])
    assert mean == pytest.approx(bandit.expected_return(w, 0.3), rel=0.05)
