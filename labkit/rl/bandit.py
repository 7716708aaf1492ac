"""A linear-Gaussian bandit: the one problem where the policy gradient is known exactly.

One-step episodes: an observation ``x ~ 𝒩(0, I)`` (n,), an action from the policy
``a ~ 𝒩(W x, σ² I)`` (m,), the reward ``r = −‖a − K x‖²`` for a fixed ``K`` (m, n). The
expected return is

    J(W) = E[−‖(W − K) x + σ ε‖²] = −‖W − K‖²_F − m σ²,   so   ∇_W J = −2 (W − K),

and an estimator of ∇J from sampled episodes (REINFORCE) can be checked against it: its
error shrinks as 1/√E with the number of episodes, and a baseline shrinks its constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labkit.rl.rollouts import Episode

__all__ = ["LinearGaussianBandit"]


@dataclass(frozen=True, eq=False)
class LinearGaussianBandit:
    """The bandit of the module docstring, its best gain ``K`` (m, n)."""

    gain: np.ndarray

    def __post_init__(self):
        gain = np.asarray(self.gain, dtype=float)
        if gain.ndim != 2 or not np.all(np.isfinite(gain)):
            raise ValueError(f"gain must be a finite (m, n) matrix, got shape {gain.shape}")
        object.__setattr__(self, "gain", gain)

    def gradient(self, weights) -> np.ndarray:
        """The true ∇_W J = −2 (W − K)."""
        return -2.0 * (np.asarray(weights, dtype=float) - self.gain)

    def expected_return(self, weights, sigma: float) -> float:
        """J(W) = −‖W − K‖²_F − m σ²."""
        diff = np.asarray(weights, dtype=float) - self.gain
        return float(-np.sum(diff**2) - len(self.gain) * sigma**2)

    def episodes(
        self, weights, sigma: float, count: int, rng: np.random.Generator
    ) -> list[Episode]:
        """``count`` one-step episodes of the policy 𝒩(W x, σ² I); each Episode holds x and a
        terminal observation of zeros, the action and the reward."""
        weights = np.asarray(weights, dtype=float)
        if weights.shape != self.gain.shape:
            raise ValueError(
                f"weights must have the gain's shape {self.gain.shape}, got {weights.shape}"
            )
        m, n = self.gain.shape
        x = rng.standard_normal((int(count), n))
        a = x @ weights.T + sigma * rng.standard_normal((int(count), m))
        r = -np.sum((a - x @ self.gain.T) ** 2, axis=1)
        end = np.zeros(n)
        return [Episode(np.stack([x[i], end]), a[i][None], r[i : i + 1]) for i in range(int(count))]
