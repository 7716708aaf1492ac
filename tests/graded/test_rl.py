"""Graded tests of the reinforcement-learning topic: reward-to-go, the REINFORCE gradient,
the cross-entropy update, running observation statistics, the ARS update and a short ARS run.

The grader computes every formula its own way (explicit loops and sums), knows the analytic
gradient of a linear-Gaussian bandit, and measures a trained policy itself: it rebuilds the
returned policy and rolls it out with ``labkit.rl.rollout`` on seeds of its own. A test of a
function that calls another exercise runs with the grader's version of that one
(:func:`~labkit.grading.checks.graded_with`), so a wrong helper costs its own tests only.

The grader keeps a copy of every array it passes and compares the argument with it after
the call (``_untouched``): a function that writes into its input is told "changed its
argument … in place", and the expectations come from the grader's own data.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import labkit
from labkit.grading.checks import fmt, graded_with, returned_array, untouched
from labkit.rl import Episode
from labkit.rl.training import Normaliser, Training, evaluate

# Time limits are about 10x what the reference needs in the student worker on 2 shared cores,
# at least 10 s.


@pytest.fixture
def rl():
    """The implementation being graded (``LABKIT_SUBMISSION``)."""
    return labkit.exercise("rl")


def _untouched(module, name: str, *args, **kwargs):
    """``module.<name>(*args, **kwargs)``, failing when it writes into an array argument."""
    return untouched(module, "rl", name, *args, **kwargs)


# ------------------------------------------------------------------ reward-to-go
def _grader_reward_to_go(rewards, discount: float = 1.0) -> np.ndarray:
    rewards = np.asarray(rewards, dtype=float)
    steps = np.arange(rewards.shape[1])
    later = steps[None, :] >= steps[:, None]  # [t, k]: k counts towards G_t
    powers = np.where(later, float(discount) ** np.maximum(steps[None, :] - steps[:, None], 0), 0)
    return rewards @ powers.T


def _graded_reinforce(rl):
    """reinforce_gradient graded with the grader's reward_to_go where the submission's fails
    its check."""
    checks = {"reward_to_go": lambda rl: _check_reward_to_go(rl, (2, 4), 0.95, 4)}
    return graded_with(rl, checks, reward_to_go=_grader_reward_to_go)


def _check_reward_to_go(rl, shape, discount: float, seed: int) -> None:
    rewards = np.random.default_rng(seed).normal(size=shape)
    want = _grader_reward_to_go(rewards.copy(), discount)
    got = returned_array(
        _untouched(rl, "reward_to_go", rewards.copy(), discount), "reward_to_go", shape
    )
    wrong = np.argwhere(~np.isclose(got, want, atol=1e-9))
    assert wrong.size == 0, (
        f"reward_to_go with γ = {discount}: episode {wrong[0, 0]}, step {wrong[0, 1]} is "
        f"{got[tuple(wrong[0])]:.6g}, expected Σ_(k ≥ t) γ^(k−t) r_k = {want[tuple(wrong[0])]:.6g} "
        "(the rewards from step t to the end of the episode, discounted from t)"
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_reward_to_go(rl):
    """reward_to_go sums the discounted rewards from every step on"""
    _check_reward_to_go(rl, (3, 6), 1.0, 0)
    _check_reward_to_go(rl, (3, 6), 0.9, 1)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_reward_to_go_edge_cases(rl):
    """reward_to_go of one-step episodes and with γ = 0"""
    _check_reward_to_go(rl, (4, 1), 0.7, 2)
    _check_reward_to_go(rl, (2, 5), 0.0, 3)


# ------------------------------------------------------------------ REINFORCE
def _episodes(seed: int, count: int, steps: int, n: int, m: int) -> list[Episode]:
    rng = np.random.default_rng(seed)
    return [
        Episode(
            rng.normal(size=(steps + 1, n)), rng.normal(size=(steps, m)), rng.normal(size=steps)
        )
        for _ in range(count)
    ]


def _grader_gradient(w, sigma, episodes, discount, baseline) -> np.ndarray:
    """The estimate with the per-step baseline b_t (``baseline`` True), none (False), or
    ``"scalar"``: one number for all steps, the mean of every G_t (a slip, for the feedback)."""
    returns = np.array(
        [
            [
                sum(discount ** (k - t) * e.rewards[k] for k in range(t, e.length))
                for t in range(e.length)
            ]
            for e in episodes
        ]
    )
    if baseline == "scalar":
        base = np.full(returns.shape[1], returns.mean())
    else:
        base = returns.mean(axis=0) if baseline else np.zeros(returns.shape[1])
    total = np.zeros_like(w)
    for e, g in zip(episodes, returns, strict=True):
        for t in range(e.length):
            x, a = e.observations[t], e.actions[t]
            total += np.outer((a - w @ x) / sigma**2, x) * (g[t] - base[t])
    return total / len(episodes)


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_reinforce_gradient_formula(rl):
    """reinforce_gradient is the score-function estimate, with and without the baseline"""
    with _graded_reinforce(rl):
        episodes = _episodes(5, 6, 4, 3, 2)
        w = np.random.default_rng(6).normal(size=(2, 3))
        for baseline in (True, False):
            got = returned_array(
                _untouched(rl, "reinforce_gradient", w.copy(), 0.7, episodes, 0.95, baseline),
                "reinforce_gradient",
                (2, 3),
            )
            want = _grader_gradient(w, 0.7, episodes, 0.95, baseline)
            if not np.allclose(got, want, rtol=1e-7, atol=1e-9):
                other = _grader_gradient(w, 0.7, episodes, 0.95, not baseline)
                scalar = _grader_gradient(w, 0.7, episodes, 0.95, "scalar")
                if np.allclose(got, other, rtol=1e-7, atol=1e-9):
                    hint = f"it is the estimate {'without' if baseline else 'with'} the baseline"
                elif baseline and np.allclose(got, scalar, rtol=1e-7, atol=1e-9):
                    hint = (
                        "it subtracts one baseline for all steps (the mean of every G_t); the "
                        "baseline is per step: b_t is the mean over the episodes of the "
                        "reward-to-go G_t at that step t, since later steps have less reward "
                        "to go"
                    )
                elif np.allclose(got, -want, rtol=1e-7, atol=1e-9):
                    hint = "the sign is flipped: the score of the action taken is (a − W x) xᵀ / σ²"
                else:
                    hint = (
                        "check ∇ log π = (a − W x) xᵀ / σ², the reward-to-go G_t of each step, and "
                        "the average over episodes"
                    )
                raise AssertionError(
                    f"reinforce_gradient (baseline={baseline}, σ = 0.7, γ = 0.95, 6 episodes of 4 "
                    f"steps): got {fmt(got.ravel())}, expected {fmt(want.ravel())}: {hint}"
                )


def _bandit(seed: int, count: int, w, k, sigma) -> list[Episode]:
    """One-step episodes of a ~ 𝒩(W x, σ² I), x ~ 𝒩(0, I), reward −‖a − K x‖²."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((count, w.shape[1]))
    a = x @ w.T + sigma * rng.standard_normal((count, w.shape[0]))
    r = -np.sum((a - x @ k.T) ** 2, axis=1)
    end = np.zeros(w.shape[1])
    return [Episode(np.stack([x[i], end]), a[i][None], r[i : i + 1]) for i in range(count)]


def _check_bandit(rl, seed: int, sigma: float) -> None:
    with _graded_reinforce(rl):
        w = np.array([[0.5, -0.2, 0.1], [0.0, 0.3, -0.4]])
        k = np.array([[1.0, 0.0, 0.5], [-0.5, 0.8, 0.0]])
        # J(W) = E[−‖(W − K)x + σε‖²] = −‖W − K‖²_F − mσ², so ∇J = −2 (W − K)
        true = -2.0 * (w - k)
        got = returned_array(
            _untouched(
                rl,
                "reinforce_gradient",
                w.copy(),
                sigma,
                _bandit(seed, 20000, w, k, sigma),
                1.0,
                True,
            ),
            "reinforce_gradient",
            (2, 3),
        )
        error = float(np.linalg.norm(got - true) / np.linalg.norm(true))
        # relative error of the reference over 20000 episodes, seeds 0-9 (σ = 0.5): 0.023-0.079;
        # without 1/σ² it is 3.0, with a flipped sign 2.0
        assert error <= 0.2, (
            f"reinforce_gradient on a linear-Gaussian bandit (σ = {sigma}, 20000 episodes): the "
            f"estimate {fmt(got.ravel())} is {100 * error:.0f} % away from the true gradient "
            f"−2(W − K) = {fmt(true.ravel())}. The score of a Gaussian is (a − W x)/σ² times xᵀ; "
            "the estimate averages score × (G − b) over the episodes"
        )


@pytest.mark.points(3)
@pytest.mark.time_limit(30)
def test_reinforce_gradient_matches_the_analytic_gradient(rl):
    """on a bandit with a known expected return the estimate is the true gradient"""
    _check_bandit(rl, 0, 0.5)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(30)
def test_reinforce_gradient_other_noise(rl):
    """the bandit with another exploration noise"""
    _check_bandit(rl, 1, 0.3)


# ------------------------------------------------------------------ CEM
def _check_cem(rl, count: int, d: int, fraction: float, extra: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    samples = rng.normal(size=(count, d))
    returns = rng.normal(size=count)
    result = _untouched(rl, "cem_update", samples.copy(), returns.copy(), fraction, extra)
    assert isinstance(result, tuple | list) and len(result) == 2, (
        f"cem_update must return (mean, std), got {type(result).__name__}"
    )
    mean = returned_array(result[0], "cem_update's mean", (d,))
    std = returned_array(result[1], "cem_update's std", (d,))
    elites = math.ceil(fraction * count)
    order = sorted(range(count), key=lambda i: returns[i], reverse=True)[:elites]
    chosen = samples[order]
    want_mean = chosen.mean(axis=0)
    want_std = np.sqrt(((chosen - want_mean) ** 2).mean(axis=0)) + extra
    where = f"cem_update ({count} samples, elite fraction {fraction}, extra std {extra})"
    if not np.allclose(mean, want_mean, atol=1e-9):
        worst = samples[sorted(range(count), key=lambda i: returns[i])[:elites]].mean(axis=0)
        hint = (
            "that is the mean of the worst samples: the elites have the highest returns"
            if np.allclose(mean, worst, atol=1e-9)
            else f"the elites are the ⌈ρK⌉ = {elites} samples with the highest returns"
        )
        raise AssertionError(f"{where}: mean {fmt(mean)}, expected {fmt(want_mean)}: {hint}")
    assert np.allclose(std, want_std, atol=1e-9), (
        f"{where}: std {fmt(std)}, expected {fmt(want_std)} — the elites' standard deviation "
        "per coordinate (np.std, divided by their count) plus the extra std"
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_cem_update(rl):
    """cem_update fits the new distribution to the elite samples"""
    _check_cem(rl, 10, 3, 0.2, 0.0, 0)
    _check_cem(rl, 10, 3, 0.3, 0.05, 1)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_cem_update_rounds_the_elite_count_up(rl):
    """cem_update with ρK not an integer"""
    _check_cem(rl, 7, 4, 0.25, 0.01, 2)


# ------------------------------------------------------------------ running statistics
def _check_normaliser(rl, sizes, offset: float, seed: int) -> Normaliser:
    rng = np.random.default_rng(seed)
    batches = [offset + rng.normal(size=(k, 4)) * [1.0, 0.1, 3.0, 1e-3] for k in sizes]
    state = Normaliser.empty(4)
    seen = []
    for i, batch in enumerate(batches):
        state = _untouched(rl, "normaliser_update", state, batch.copy())
        assert isinstance(state, Normaliser), (
            f"normaliser_update must return a Normaliser, got {type(state).__name__}"
        )
        seen.append(batch)
        data = np.concatenate(seen)
        where = f"normaliser_update after batches of {list(sizes[: i + 1])} rows"
        assert state.count == len(data), f"{where}: count {state.count}, expected {len(data)}"
        assert np.allclose(state.mean, data.mean(axis=0), rtol=1e-10, atol=1e-9), (
            f"{where}: mean {fmt(state.mean)}, the data's is {fmt(data.mean(axis=0))}: "
            "μ = μ_a + δ n_b / n, the batch's weight is its share of all the rows seen"
        )
        variance = data.var(axis=0)
        assert np.allclose(state.variance, variance, rtol=1e-6, atol=1e-12), (
            f"{where}: variance m2/count {fmt(state.variance)}, the data's is {fmt(variance)}: "
            "M = M_a + M_b + δ² n_a n_b / n, with M_b the batch's own squared deviations from "
            "its mean"
        )
    return state


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_normaliser_update(rl):
    """normaliser_update keeps the mean and variance of everything seen"""
    _check_normaliser(rl, (1, 5, 20, 3), 0.0, 0)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_normaliser_update_far_from_zero(rl):
    """normaliser_update on data offset by 1e6 (where sums of squares lose the variance)"""
    _check_normaliser(rl, (50, 1, 200), 1e6, 1)


# ------------------------------------------------------------------ ARS
def _grader_ars_step(theta, deltas, plus, minus, top, step) -> np.ndarray:
    scores = np.maximum(plus, minus)
    best = sorted(range(len(scores)), key=lambda i: scores[i], reverse=True)[:top]
    spread = np.std(np.concatenate([plus[best], minus[best]]))
    total = sum((plus[i] - minus[i]) * deltas[i] for i in best)
    return theta + step / (top * spread) * total


def _check_ars_step(rl, shape, directions: int, top: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    theta = rng.normal(size=shape)
    deltas = rng.normal(size=(directions, *shape))
    plus, minus = rng.normal(size=directions) * 5, rng.normal(size=directions) * 5
    # direction 0 is the best by max(r⁺, r⁻) and the worst by r⁺ alone
    plus[0], minus[0] = -20.0, 20.0
    got = returned_array(
        _untouched(
            rl, "ars_step", theta.copy(), deltas.copy(), plus.copy(), minus.copy(), top, 0.02
        ),
        "ars_step",
        shape,
    )
    want = _grader_ars_step(theta, deltas, plus, minus, top, 0.02)
    if np.allclose(got, want, atol=1e-10):
        return
    order = sorted(range(directions), key=lambda i: plus[i], reverse=True)[:top]
    plus_only = theta + 0.02 / (top * np.std(np.concatenate([plus[order], minus[order]]))) * sum(
        (plus[i] - minus[i]) * deltas[i] for i in order
    )
    unscaled = theta + 0.02 / top * sum(
        (plus[i] - minus[i]) * deltas[i]
        for i in sorted(range(directions), key=lambda i: max(plus[i], minus[i]), reverse=True)[:top]
    )
    if np.allclose(got, plus_only, atol=1e-10):
        hint = "the directions are ranked by max(r⁺, r⁻) of each pair, not by r⁺ alone"
    elif np.allclose(got, unscaled, atol=1e-10):
        hint = "the step is divided by b σ_R, σ_R the standard deviation of the 2b returns used"
    elif np.allclose(got, 2 * theta - want, atol=1e-10):
        hint = (
            "the step goes the wrong way: θ should move towards the directions whose r⁺ > r⁻ "
            "(along +δ where θ + νδ did better); yours moves away from them"
        )
    else:
        hint = "θ + α/(b σ_R) Σ_top (r⁺ − r⁻) δ over the b directions with the largest max(r⁺, r⁻)"
    raise AssertionError(
        f"ars_step ({directions} directions, top {top}, α = 0.02): the new θ differs from the "
        f"update by up to {np.abs(got - want).max():.3g}: {hint}"
    )


@pytest.mark.points(3)
@pytest.mark.time_limit(10)
def test_ars_step(rl):
    """ars_step moves θ along the best directions, scaled by the returns' spread"""
    _check_ars_step(rl, (2, 3), 6, 3, 0)
    _check_ars_step(rl, (1, 4), 5, 5, 1)
    theta = np.ones((1, 2))
    same = _untouched(
        rl, "ars_step", theta.copy(), np.ones((2, 1, 2)), np.ones(2), np.ones(2), 1, 0.1
    )
    assert np.allclose(returned_array(same, "ars_step", (1, 2)), theta), (
        "ars_step: when every return is the same (σ_R = 0) θ must stay as it is"
    )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_ars_step_other_sizes(rl):
    """ars_step with more directions and a larger θ"""
    _check_ars_step(rl, (3, 5), 16, 8, 2)


def _grader_normaliser_update(state: Normaliser, batch) -> Normaliser:
    batch = np.asarray(batch, dtype=float)
    if len(batch) == 0:
        return state
    total = state.count + len(batch)
    centre = batch.mean(axis=0)
    shift = centre - state.mean
    spread = ((batch - centre) ** 2).sum(axis=0)
    return Normaliser(
        total,
        state.mean + shift * (len(batch) / total),
        state.m2 + spread + shift**2 * (state.count * len(batch) / total),
    )


def _graded_ars(rl):
    """ars graded with the grader's ars_step and normaliser_update where the submission's
    fail their checks."""
    checks = {
        "ars_step": lambda rl: _check_ars_step(rl, (2, 3), 6, 3, 0),
        "normaliser_update": lambda rl: _check_normaliser(rl, (1, 5), 0.0, 0),
    }
    return graded_with(
        rl, checks, ars_step=_grader_ars_step, normaliser_update=_grader_normaliser_update
    )


def _check_ars_run(rl, seed: int, directions: int, top: int) -> None:
    options = {"time_limit": 2.0}

    def train(iterations: int):
        return rl.ars(
            "cartpole/swingup",
            iterations,
            np.random.default_rng(seed),
            directions=directions,
            top=top,
            env_options=options,
            workers=0,
        )

    with _graded_ars(rl):
        run = train(10)
        assert isinstance(run, Training), (
            f"ars must return a labkit.rl.training.Training, got {run!r}"
        )
        assert run.curve.shape == (10,), (
            f"ars: the learning curve must hold one mean return per iteration (10), got {run.curve.shape}"
        )
        assert run.steps == 10 * 2 * directions * 200, (
            f"ars: {run.steps} environment steps recorded; 10 iterations of {2 * directions} "
            f"episodes of 200 steps are {10 * 2 * directions * 200}"
        )
        returns = [e.total_return for e in evaluate(run, range(100, 105), **options)]
        # mean return of the grader's 5 episodes (2 s each) after 10 iterations of the reference,
        # seeds 0-7: 30 48 58 54 25 51 54 45 (min 24.6); θ = 0 returns 0.0
        assert np.mean(returns) >= 10.0, (
            f"ars (10 iterations, {directions} directions, seed {seed}) on cartpole swing-up: the "
            f"grader's own episodes with your policy return {np.mean(returns):.1f} on average "
            f"(curve {fmt(run.curve)}); the untrained policy returns 0, ARS should reach at least "
            "10. Check that every iteration evaluates θ ± νδ on the same seed with the current "
            "normaliser and that ars_step gets r⁺ and r⁻ in the order of the directions"
        )
        # the same seed again, for two iterations (a fifth of the cost of ten): a run that
        # draws anything from another generator already differs in its first mean return
        again = train(2)
        assert np.array_equal(again.curve, run.curve[:2]), (
            "ars: the same rng seed gave another policy (the first two mean returns of the "
            f"curve were {fmt(run.curve[:2])}, and {fmt(again.curve)} when run again) — draw the "
            "directions and the episode seeds from the rng given"
        )


@pytest.mark.points(3)
@pytest.mark.time_limit(90)
def test_ars_learns_to_swing_the_cartpole(rl):
    """ten iterations of ARS raise the cartpole's return"""
    _check_ars_run(rl, 0, 8, 4)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(90)
def test_ars_other_settings(rl):
    """ARS with another seed and six directions"""
    _check_ars_run(rl, 5, 6, 3)


def _check_ars_reaches(rl, seed: int) -> None:
    with _graded_ars(rl):
        options = {"time_limit": 1.0}
        run = rl.ars(
            "franka/reach",
            40,
            np.random.default_rng(seed),
            directions=8,
            top=4,
            step_size=0.1,
            noise=0.05,
            env_options=options,
            workers=0,
        )
        assert isinstance(run, Training), (
            f"ars must return a labkit.rl.training.Training, got {run!r}"
        )
        untrained = Training.untrained("franka/reach", "linear")
        before = np.mean([e.total_return for e in evaluate(untrained, range(100, 105), **options)])
        after = np.mean([e.total_return for e in evaluate(run, range(100, 105), **options)])
        # the grader's 5 held-out targets (1 s episodes): θ = 0 returns -5.16; after 40
        # iterations of the reference, seeds 0-9: -3.08 -2.69 -3.73 -3.92 -3.58 -3.99 -4.06
        # -4.47 -2.99 -3.00 (worst -4.47); ars_step the wrong way round, seeds 0-2: -11.7 to -15.9
        assert after >= -4.8, (
            f"ars (40 iterations, 8 directions, seed {seed}) on Franka reach: the grader's own "
            f"episodes with your policy return {after:.2f} on average (curve {fmt(run.curve)}), "
            f"the untrained policy {before:.2f}; ARS should bring the hand closer, to at least "
            "-4.8. Check that θ moves towards the better of θ ± νδ and that the observations are "
            "normalised with the running mean and std"
        )


@pytest.mark.points(2)
@pytest.mark.time_limit(90)
def test_ars_brings_the_franka_hand_closer(rl):
    """forty short iterations of ARS on Franka reach raise the return on held-out targets"""
    _check_ars_reaches(rl, 0)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(90)
def test_ars_franka_other_seed(rl):
    """ARS on Franka reach with another seed"""
    _check_ars_reaches(rl, 3)
