"""Reinforcement learning: a policy gradient, the cross-entropy method and random search.

The environments are :func:`labkit.rl.make`'s (dm_control's conventions): ``"cartpole/swingup"``,
``"franka/reach"``, ``"quadruped/walk"``. Episodes are :class:`labkit.rl.Episode` s: flat
observations (T + 1, n), actions (T, m), rewards (T,). You write:

- ``reward_to_go``: the discounted return from every step on;
- ``reinforce_gradient``: the score-function (REINFORCE) estimate of the gradient of the
  expected return of a linear-Gaussian policy, with a baseline;
- ``cem_update``: one update of the cross-entropy method's sampling distribution;
- ``normaliser_update``: running observation statistics, one batch at a time;
- ``ars_step``: one update of Augmented Random Search (Mania, Guy and Recht 2018);
- ``ars``: the whole ARS loop on an environment, through :class:`labkit.rl.ParallelRollouts`.

No function changes the arrays it is given (graded: the grader compares every array argument
with its own copy after the call); work on copies and return new arrays.
"""

from __future__ import annotations

import numpy as np

from labkit.rl import Episode, ParallelRollouts
from labkit.rl.training import Normaliser, Training

__all__ = [
    "reward_to_go",
    "reinforce_gradient",
    "cem_update",
    "normaliser_update",
    "ars_step",
    "ars",
]


def _matrix(value, name: str, columns: int | None = None) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim != 2 or (columns is not None and array.shape[1] != columns):
        want = f"(k, {columns})" if columns is not None else "(k, d)"
        raise ValueError(f"{name} must have shape {want}, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} holds NaN or inf")
    return array


# ------------------------------------------------------------------ policy gradient
def reward_to_go(rewards, discount: float = 1.0) -> np.ndarray:
    """``G_t = Σ_{k ≥ t} γ^{k−t} r_k`` for every step of every episode: rewards (E, T) →
    (E, T), γ = ``discount`` in [0, 1].

    Graded: equal to the grader's sums on episodes of several lengths and discounts.
    """
    # BEGIN SOLUTION hint: walk backwards in time: G_T−1 = r_T−1, then G_t = r_t + γ G_t+1
    r = _matrix(rewards, "rewards")
    out = np.empty_like(r)
    running = np.zeros(len(r))
    for t in range(r.shape[1] - 1, -1, -1):
        running = r[:, t] + discount * running
        out[:, t] = running
    return out
    # END SOLUTION


def reinforce_gradient(
    weights, sigma: float, episodes: list[Episode], discount: float = 1.0, baseline: bool = True
) -> np.ndarray:
    """The REINFORCE estimate of ``∇_W J`` for the linear-Gaussian policy
    ``a ~ 𝒩(W x, σ² I)`` from ``episodes`` it generated (all of one length T):

        ĝ = (1/E) Σ_e Σ_t ∇_W log π(a_t | x_t) (G_t − b_t),
        ∇_W log π(a | x) = (a − W x) xᵀ / σ²,

    ``G_t`` the reward-to-go of step t (``reward_to_go``), and with ``baseline`` the
    time-dependent baseline ``b_t`` = the mean of ``G_t`` over the episodes (without it,
    ``b_t = 0``). ``weights`` W is (m, n); x_t the episode's observations[t] (the last
    observation has no action and is not used), a_t its actions[t]. Returns ĝ (m, n).

    A baseline does not change the expectation (E[∇ log π] = 0) but removes most of the
    variance: the gradient is estimated from how much better than usual an action did.

    Graded: equal to the formula on episodes the grader makes; on a linear-Gaussian bandit
    whose expected return is known, within a tolerance of the analytic gradient.
    """
    # BEGIN SOLUTION hint: stack the episodes' x (E, T, n), a (E, T, m), G (E, T); the score is (a − W x)/σ² times xᵀ; weight by G − b and average over episodes
    w = _matrix(weights, "weights")
    x = np.stack([e.observations[:-1] for e in episodes])
    a = np.stack([e.actions for e in episodes])
    g = reward_to_go(np.stack([e.rewards for e in episodes]), discount)
    if baseline:
        g = g - g.mean(axis=0, keepdims=True)
    noise = (a - x @ w.T) / sigma**2  # (E, T, m)
    return np.einsum("etm,etn,et->mn", noise, x, g) / len(episodes)
    # END SOLUTION


# ------------------------------------------------------------- cross-entropy method
def cem_update(
    samples, returns, elite_fraction: float = 0.2, extra_std: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The cross-entropy method's new sampling distribution from ``samples`` (K, d) of policy
    parameters and their ``returns`` (K,).

    The elites are the ``⌈ρK⌉`` samples with the highest returns (ρ = ``elite_fraction``);
    the new distribution is the diagonal Gaussian fitted to them: ``mean`` their mean,
    ``std`` their standard deviation (``np.std``, per coordinate) plus ``extra_std``, which
    keeps the search from collapsing too early. Returns ``(mean, std)``, each (d,).

    Graded: the formula on small populations, ties and all; the elites are the best, not the
    worst.
    """
    # BEGIN SOLUTION hint: np.argsort the returns, keep the last ⌈ρK⌉ indices (math.ceil), then mean and std along axis 0
    x = _matrix(samples, "samples")
    r = np.asarray(returns, dtype=float)
    if r.shape != (len(x),):
        raise ValueError(f"returns must have one entry per sample ({len(x)}), got {r.shape}")
    count = int(np.ceil(elite_fraction * len(x)))
    elite = x[np.argsort(r, kind="stable")[-count:]]
    return elite.mean(axis=0), elite.std(axis=0) + extra_std
    # END SOLUTION


# ------------------------------------------------------------------- random search
def normaliser_update(normaliser: Normaliser, batch) -> Normaliser:
    """``normaliser`` with the observations ``batch`` (k, n) added: the running count, mean
    and sum of squared deviations ``m2`` of everything seen, merged exactly (Chan et al.'s
    parallel form of Welford's update): with ``n_a, μ_a, M_a`` so far and ``n_b, μ_b, M_b``
    of the batch, ``δ = μ_b − μ_a``, ``n = n_a + n_b``,

        μ = μ_a + δ n_b / n,     M = M_a + M_b + δ² n_a n_b / n.

    Return a new ``Normaliser(count, mean, m2)``. An empty batch changes nothing.

    Graded: after any sequence of batches, the mean and variance of all the data so far.
    """
    # BEGIN SOLUTION hint: the batch's own count, mean and m2 first (np.mean, squared deviations summed), then the two formulas
    x = _matrix(batch, "batch", normaliser.size)
    if len(x) == 0:
        return normaliser
    count_b = len(x)
    mean_b = x.mean(axis=0)
    m2_b = ((x - mean_b) ** 2).sum(axis=0)
    count = normaliser.count + count_b
    delta = mean_b - normaliser.mean
    mean = normaliser.mean + delta * count_b / count
    m2 = normaliser.m2 + m2_b + delta**2 * normaliser.count * count_b / count
    return Normaliser(count, mean, m2)
    # END SOLUTION


def ars_step(theta, deltas, returns_plus, returns_minus, top: int, step_size: float) -> np.ndarray:
    """One update of Augmented Random Search (V1-t/V2-t of Mania, Guy and Recht 2018).

    ``theta`` (m, k) the policy's parameters; ``deltas`` (N, m, k) the N directions that were
    tried, each at ``θ + ν δ_i`` with return ``returns_plus[i]`` and at ``θ − ν δ_i`` with
    ``returns_minus[i]``. Keep the ``top`` = b directions with the largest
    ``max(r⁺_i, r⁻_i)``; with ``σ_R`` the standard deviation of their 2b returns (``np.std``),

        θ ← θ + α / (b σ_R) Σ_{i in top} (r⁺_i − r⁻_i) δ_i,

    α = ``step_size``. (When ``σ_R`` is 0, all returns alike, return ``theta`` unchanged.)
    Returns the new θ (m, k).

    Graded: the formula on small problems; the top directions are those of the larger of each
    pair's returns; the step is scaled by the returns' spread.
    """
    # BEGIN SOLUTION hint: order the directions by np.maximum(r⁺, r⁻), keep the last b; σ_R from np.concatenate of their r⁺ and r⁻
    theta = np.asarray(theta, dtype=float)
    deltas = np.asarray(deltas, dtype=float)
    plus = np.asarray(returns_plus, dtype=float)
    minus = np.asarray(returns_minus, dtype=float)
    if deltas.shape[1:] != theta.shape or plus.shape != (len(deltas),) or minus.shape != plus.shape:
        raise ValueError("deltas must be (N, *theta.shape) and the returns (N,) each")
    best = np.argsort(np.maximum(plus, minus), kind="stable")[-top:]
    spread = np.concatenate([plus[best], minus[best]]).std()
    if spread == 0:
        return theta.copy()
    step = np.tensordot(plus[best] - minus[best], deltas[best], axes=1)
    return theta + step_size / (top * spread) * step
    # END SOLUTION


def ars(
    environment: str,
    iterations: int,
    rng: np.random.Generator,
    *,
    directions: int = 8,
    top: int = 4,
    step_size: float = 0.02,
    noise: float = 0.03,
    policy: str = "linear",
    policy_options: dict | None = None,
    env_options: dict | None = None,
    workers: int = 2,
) -> Training:
    """Augmented Random Search (V2-t) on ``environment`` for ``iterations`` iterations.

    Start from θ = 0 (shape ``ParallelRollouts.parameter_shape``) and an empty
    :class:`~labkit.rl.training.Normaliser`. Each iteration:

    1. draw ``directions`` directions δ_i of θ's shape from ``rng`` (standard normal) and one
       episode seed ``rng.integers(2**31)`` shared by all of this iteration's episodes;
    2. evaluate θ + ν δ_i and θ − ν δ_i (ν = ``noise``) with one
       ``ParallelRollouts.evaluate`` call, the normaliser's mean and std as it stands;
    3. add every observation of those episodes to the normaliser (``normaliser_update``);
    4. ``ars_step`` with the returns, ``top`` and ``step_size``;
    5. record the mean of the 2N returns on the learning curve.

    Episodes come from ``ParallelRollouts(environment, workers, policy=policy,
    policy_options=policy_options, env_options=env_options)`` (``workers=0``: in this
    process). Return ``Training(environment, policy, θ, normaliser, curve, steps,
    policy_options)``, ``steps`` the environment steps of all the episodes.

    Graded: a short fixed-seed run raises the return the grader measures itself by a stated
    margin; the same seed gives the same policy.
    """
    # BEGIN SOLUTION hint: open ParallelRollouts in a with block; stack [θ + νδ, θ − νδ] as 2N candidates; one evaluate per iteration; the first N returns are r⁺
    options = dict(policy_options or {})
    curve, steps = [], 0
    with ParallelRollouts(
        environment, workers, policy=policy, policy_options=options, env_options=env_options
    ) as pool:
        theta = np.zeros(pool.parameter_shape)
        normaliser = Normaliser.empty(pool.observation_size)
        for _ in range(iterations):
            deltas = rng.standard_normal((directions, *theta.shape))
            seed = int(rng.integers(2**31))
            candidates = np.concatenate([theta + noise * deltas, theta - noise * deltas])
            episodes = pool.evaluate(
                candidates,
                [seed] * len(candidates),
                mean=normaliser.mean,
                std=normaliser.std,
            )
            returns = np.array([e.total_return for e in episodes])
            for episode in episodes:
                normaliser = normaliser_update(normaliser, episode.observations)
            steps += sum(e.length for e in episodes)
            theta = ars_step(
                theta, deltas, returns[:directions], returns[directions:], top, step_size
            )
            curve.append(float(returns.mean()))
    return Training(environment, policy, theta, normaliser, np.array(curve), steps, options)
    # END SOLUTION
