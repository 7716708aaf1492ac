"""The cross-entropy method as a training loop, around the exercise's update.

The student writes one update of the sampling distribution (``cem_update``); this loop, which
holds nothing to learn, draws the population, evaluates it on the rollout workers and keeps
the curve, so that the notebook compares CEM with ARS on the same environments:

    for each iteration:  θ_k = μ + σ ⊙ ε_k, ε_k ~ 𝒩(0, I),  k = 1..K;
                         R_k = return of θ_k (one shared episode seed per iteration);
                         (μ, σ) ← cem_update(θ, R, ρ, extra_std).

No observation normaliser (the policy sees the raw observation): CEM searches the parameters
directly, and its σ adapts per coordinate.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from labkit.rl.parallel import ParallelRollouts
from labkit.rl.training import Normaliser, Training

__all__ = ["cross_entropy"]


def cross_entropy(
    environment: str,
    cem_update: Callable,
    iterations: int,
    rng: np.random.Generator,
    *,
    population: int = 16,
    elite_fraction: float = 0.25,
    initial_std: float = 0.5,
    extra_std: float = 0.01,
    policy: str = "linear",
    policy_options: dict | None = None,
    env_options: dict | None = None,
    workers: int = 2,
) -> Training:
    """CEM on ``environment`` for ``iterations`` iterations from μ = 0, σ = ``initial_std``;
    ``cem_update(samples, returns, elite_fraction, extra_std) -> (mean, std)``. The curve
    holds each iteration's mean return of the population; the policy is the final μ."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    kept = {} if policy_options is None else dict(policy_options)
    history: list[float] = []
    used = 0
    pool = ParallelRollouts(
        environment,
        workers=workers,
        policy=policy,
        env_options=env_options,
        policy_options=kept,
    )
    with pool:
        shape = pool.parameter_shape
        mean = np.zeros(int(np.prod(shape)))
        std = np.full(mean.shape, float(initial_std))
        for _ in range(int(iterations)):
            samples = mean + std * rng.standard_normal((int(population), len(mean)))
            shared = int(rng.integers(2**31))
            batch = pool.evaluate(samples.reshape(-1, *shape), [shared] * len(samples))
            scores = np.fromiter((episode.total_return for episode in batch), float)
            used += int(sum(episode.length for episode in batch))
            result = cem_update(samples, scores, elite_fraction, extra_std)
            mean, std = (np.asarray(part, dtype=float).reshape(mean.shape) for part in result)
            history.append(float(scores.mean()))
        size = pool.observation_size
    identity = Normaliser(2, np.zeros(size), np.full(size, 2.0))  # mean 0, std 1
    return Training(
        environment, policy, mean.reshape(shape), identity, np.array(history), used, kept
    )
