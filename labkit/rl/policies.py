"""The policy kinds a rollout worker rebuilds from a parameter array: ``"linear"``, ``"fourier"``,
``"mlp"``.

A worker process gets parameters (numbers), never a Python function of the caller: the
kind's name, the parameter array and the observation normaliser's mean and standard
deviation are enough to rebuild the same policy in any process. Both kinds act on the
standardised observation z = (x − μ) / σ (the normaliser is the student's: ARS keeps a
running μ, σ; without one, μ = 0 and σ = 1):

* ``"linear"`` — a = W z + b: the policy of Augmented Random Search (Mania, Guy and Recht
  2018) plus a bias b (m,);
* ``"fourier"`` — a = W φ(z) + b, W (m, D), with D random Fourier features
  φ(z) = √(2/D) cos(Ω z + c), Ω (D, n) Gaussian of standard deviation 1 / ``bandwidth`` and
  c uniform in [0, 2π) (Rahimi and Recht 2007), drawn from ``feature_seed`` so that every
  process draws the same ones. A linear policy cannot both swing the cartpole up and balance
  it (ARS levels off near 340); a linear map of 64 such features reached ~560 in a prototype;
* ``"mlp"`` — a two-layer tanh network a = W₂ tanh((Ω + W₁) z + c + b₁) + b₂ with H = ``features``
  hidden units: Ω (H, n) Gaussian of standard deviation 1 / (``bandwidth`` √n) and c uniform in
  [−1, 1) are the network's fixed random initialisation (from ``feature_seed``), W₁, b₁ what is
  learnt on top of it. Why the fixed part: random search starts from θ = 0, and a network
  whose weights are all zero answers θ ± νδ alike (its output is a product of the two
  layers' perturbations, even in ν), so ARS would never leave it; with Ω, θ = 0 is a random
  network with a zero output layer, the usual start, and the learnt first layer moves its
  features.

The parameters of the first two are one matrix θ = [W | b], (m, n + 1) linear or (m, D + 1)
fourier: the bias is its last column. Those of ``"mlp"`` are one flat row (1, P),
θ = [W₁ | b₁ | W₂ | b₂] raveled, P = H (n + 1) + m (H + 1). Why a bias, which ARS's linear policy has not: subtracting the
running mean μ moves the origin of the policy to the average state, and where the best
action is zero at an unusual state (the Franka's hand on its target, to_target = 0, while
the average to_target is ~0.17 m away) a map W z without b cannot give it. On
``"franka/reach"`` the controller a = 2 J⁺(q_home) to_target, a linear map of the
observation, ends within 2 cm of all 40 targets of seeds 0–39 (measured); on the
normalised observation, W = G diag(σ), it needs b = G μ (G the gain on x).

The action is whatever the map gives; :func:`labkit.rl.rollout` clips it to the action spec.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labkit.validation import whole

__all__ = [
    "POLICIES",
    "FourierPolicy",
    "LinearPolicy",
    "MlpPolicy",
    "PolicyBatch",
    "make_policy",
    "make_policies",
    "parameter_shape",
]

#: the policy kinds, by name
POLICIES = ("linear", "fourier", "mlp")
#: default number of random Fourier features
FEATURES = 64


def _kind(kind: str) -> str:
    if kind not in POLICIES:
        raise ValueError(f"unknown policy kind {kind!r}; valid kinds: {', '.join(POLICIES)}")
    return kind


def parameter_shape(
    kind: str, observation_size: int, action_size: int, *, features: int = FEATURES
) -> tuple[int, int]:
    """Shape of the parameters θ = [W | b] of a ``kind`` policy: (m, n + 1) linear,
    (m, D + 1) fourier (the bias b is the last column); (1, H (n + 1) + m (H + 1)) mlp."""
    m, n = whole(action_size, "action_size"), whole(observation_size, "observation_size")
    if _kind(kind) == "linear":
        return (m, n + 1)
    if kind == "mlp":
        hidden = whole(features, "features")
        return (1, hidden * (n + 1) + m * (hidden + 1))
    return (m, whole(features, "features") + 1)


def _normaliser(mean, std, n: int) -> tuple[np.ndarray, np.ndarray]:
    """μ, σ as (n,) arrays (0 and 1 when None), σ > 0, or a ValueError."""
    mean = np.zeros(n) if mean is None else np.asarray(mean, dtype=float)
    std = np.ones(n) if std is None else np.asarray(std, dtype=float)
    for name, array in (("mean", mean), ("std", std)):
        if array.shape != (n,):
            raise ValueError(
                f"the observation {name} must have shape ({n},) (one per observation number), "
                f"got shape {array.shape}"
            )
        if not np.all(np.isfinite(array)):
            raise ValueError(f"the observation {name} must be finite, got {array}")
    if np.any(std <= 0):
        raise ValueError(
            "the observation std must be positive; put 1 where an observation number has not "
            f"varied yet (std 0), got {std}"
        )
    return mean, std


def _weights(params, shape: tuple[int, int], kind: str) -> np.ndarray:
    try:
        array = np.array(params, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"the {kind} policy's parameters must be numbers, got {params!r}"
        ) from error
    if array.shape == (shape[0] * shape[1],):
        array = array.reshape(shape)
    if array.shape != shape:
        what = {
            "linear": "actions × (observations + 1 bias)",
            "fourier": "actions × (features + 1 bias)",
            "mlp": "one row [W1 | b1 | W2 | b2]",
        }[kind]
        raise ValueError(
            f"the {kind} policy's parameters must have shape {shape} ({what}) or "
            f"({shape[0] * shape[1]},) flat, got shape {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise ValueError(f"the {kind} policy's parameters must be finite")
    return array


def _observation(observation, n: int) -> np.ndarray:
    x = np.asarray(observation, dtype=float)
    if x.shape != (n,):
        raise ValueError(f"the policy takes a flat observation of shape ({n},), got {x.shape}")
    return x


@dataclass(frozen=True, eq=False)
class LinearPolicy:
    """a = W (x − μ) / σ + b: ``params`` θ = [W | b] (m, n + 1), ``mean`` μ and ``std`` σ (n,)."""

    params: np.ndarray
    mean: np.ndarray
    std: np.ndarray

    @property
    def weights(self) -> np.ndarray:
        """W (m, n)."""
        return self.params[:, :-1]

    @property
    def bias(self) -> np.ndarray:
        """b (m,)."""
        return self.params[:, -1]

    def __call__(self, observation) -> np.ndarray:
        x = _observation(observation, len(self.mean))
        return self.weights @ ((x - self.mean) / self.std) + self.bias


@dataclass(frozen=True, eq=False)
class FourierPolicy:
    """a = W √(2/D) cos(Ω z + c) + b, z = (x − μ) / σ: ``params`` θ = [W | b] (m, D + 1),
    ``frequencies`` Ω (D, n), ``phases`` c (D,), ``mean`` μ and ``std`` σ (n,)."""

    params: np.ndarray
    frequencies: np.ndarray
    phases: np.ndarray
    mean: np.ndarray
    std: np.ndarray

    @property
    def weights(self) -> np.ndarray:
        """W (m, D)."""
        return self.params[:, :-1]

    @property
    def bias(self) -> np.ndarray:
        """b (m,)."""
        return self.params[:, -1]

    def features(self, observation) -> np.ndarray:
        """φ(z) (D,) of a flat observation x (n,)."""
        x = _observation(observation, len(self.mean))
        z = (x - self.mean) / self.std
        return np.sqrt(2.0 / len(self.phases)) * np.cos(self.frequencies @ z + self.phases)

    def __call__(self, observation) -> np.ndarray:
        return self.weights @ self.features(observation) + self.bias


def _mlp_layers(flat: np.ndarray, frequencies: np.ndarray, phases: np.ndarray) -> tuple:
    """(Ω + W₁, c + b₁, W₂, b₂) of raveled parameters ``flat`` (..., P) = [W₁ | b₁ | W₂ | b₂],
    any leading axes kept (one policy, or a batch of them)."""
    hidden, n = frequencies.shape
    lead = flat.shape[:-1]
    w1 = flat[..., : hidden * n].reshape(*lead, hidden, n) + frequencies
    b1 = flat[..., hidden * n : hidden * (n + 1)] + phases
    rest = flat[..., hidden * (n + 1) :]
    m = rest.shape[-1] // (hidden + 1)
    return w1, b1, rest[..., : m * hidden].reshape(*lead, m, hidden), rest[..., m * hidden :]


@dataclass(frozen=True, eq=False)
class MlpPolicy:
    """a = W₂ tanh((Ω + W₁) z + c + b₁) + b₂, z = (x − μ) / σ: ``params`` θ (1, P) =
    [W₁ (H, n) | b₁ (H,) | W₂ (m, H) | b₂ (m,)] raveled, ``frequencies`` Ω (H, n) and
    ``phases`` c (H,) the fixed initialisation, ``mean`` μ and ``std`` σ (n,)."""

    params: np.ndarray
    frequencies: np.ndarray
    phases: np.ndarray
    mean: np.ndarray
    std: np.ndarray

    def __post_init__(self):
        # unpacked once: a policy is called every step
        object.__setattr__(self, "_layers", self._unpack())

    def layers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Ω + W₁, c + b₁, W₂, b₂): the network's weights."""
        return self._layers

    def _unpack(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return _mlp_layers(self.params.ravel(), self.frequencies, self.phases)

    def __call__(self, observation) -> np.ndarray:
        x = _observation(observation, len(self.mean))
        w1, b1, w2, b2 = self._layers
        return w2 @ np.tanh(w1 @ ((x - self.mean) / self.std) + b1) + b2


def make_policy(
    kind: str,
    params,
    observation_size: int,
    action_size: int,
    *,
    mean=None,
    std=None,
    features: int = FEATURES,
    bandwidth: float = 1.0,
    feature_seed: int = 0,
) -> LinearPolicy | FourierPolicy | MlpPolicy:
    """The ``kind`` policy with parameters ``params`` θ = [W | b] (shape
    :func:`parameter_shape`, or flat).

    ``mean``, ``std`` (n,): the observation normaliser (default 0 and 1). For ``"fourier"``:
    ``features`` D, ``bandwidth`` (the kernel width in standardised units) and
    ``feature_seed`` fix Ω and c; for ``"mlp"`` the same three give the hidden units H and
    the fixed initialisation Ω, c of the first layer.
    """
    shape = parameter_shape(kind, observation_size, action_size, features=features)
    weights = _weights(params, shape, kind)
    mean, std = _normaliser(mean, std, int(observation_size))
    if kind == "linear":
        return LinearPolicy(weights, mean, std)
    if not np.isfinite(bandwidth) or bandwidth <= 0:
        raise ValueError(f"bandwidth must be a positive number, got {bandwidth!r}")
    rng = np.random.default_rng(feature_seed)
    if kind == "mlp":
        hidden = int(features)
        scale = 1.0 / (bandwidth * np.sqrt(observation_size))
        frequencies = rng.normal(0.0, scale, (hidden, int(observation_size)))
        phases = rng.uniform(-1.0, 1.0, hidden)
        return MlpPolicy(weights, frequencies, phases, mean, std)
    frequencies = rng.normal(0.0, 1.0 / bandwidth, (shape[1] - 1, int(observation_size)))
    phases = rng.uniform(0.0, 2 * np.pi, shape[1] - 1)
    return FourierPolicy(weights, frequencies, phases, mean, std)


@dataclass(frozen=True, eq=False)
class PolicyBatch:
    """K policies of one kind evaluated together, for environments stepped in lockstep
    (:class:`labkit.rl.batched.BatchedRollouts`): ``__call__`` maps observations X (K, n) to
    actions (K, m), row k what ``make_policy(kind, params[k], ...)(X[k])`` gives (to rounding:
    the sums run in another order). Made by :func:`make_policies`."""

    kind: str
    layers: tuple  # the unpacked weights, batched along their first axis
    mean: np.ndarray
    std: np.ndarray

    def __call__(self, observations) -> np.ndarray:
        z = (np.asarray(observations, dtype=float) - self.mean) / self.std
        if self.kind == "linear":
            w, b = self.layers
            return np.einsum("kmn,kn->km", w, z) + b
        if self.kind == "fourier":
            w, b, frequencies, phases = self.layers
            scale = np.sqrt(2.0 / len(phases))
            return np.einsum("kmd,kd->km", w, scale * np.cos(z @ frequencies.T + phases)) + b
        w1, b1, w2, b2 = self.layers
        return np.einsum("kmh,kh->km", w2, np.tanh(np.einsum("khn,kn->kh", w1, z) + b1)) + b2


def make_policies(
    kind: str,
    params,
    observation_size: int,
    action_size: int,
    *,
    mean=None,
    std=None,
    **options,
) -> PolicyBatch:
    """K ``kind`` policies at once: ``params`` (K, *:func:`parameter_shape`) or (K, P) flat,
    one normaliser ``mean``, ``std`` (n,) for all, ``options`` those of :func:`make_policy`
    (the fixed features Ω, c are the same draw)."""
    shape = parameter_shape(
        kind, observation_size, action_size, **{k: v for k, v in options.items() if k == "features"}
    )
    batch = np.array(params, dtype=float)
    size = shape[0] * shape[1]
    if batch.shape[1:] not in (shape, (size,)):
        raise ValueError(
            f"params must have shape (K, {shape[0]}, {shape[1]}) or (K, {size}) for K {kind} "
            f"policies, got shape {batch.shape}"
        )
    if not np.all(np.isfinite(batch)):
        raise ValueError(f"the {kind} policies' parameters must be finite")
    batch = batch.reshape(len(batch), *shape)
    first = make_policy(
        kind, batch[0], observation_size, action_size, mean=mean, std=std, **options
    )  # checks the options and the normaliser, and draws the fixed features
    if kind == "linear":
        layers = (batch[:, :, :-1], batch[:, :, -1])
    elif kind == "fourier":
        layers = (batch[:, :, :-1], batch[:, :, -1], first.frequencies, first.phases)
    else:
        layers = _mlp_layers(batch.reshape(len(batch), -1), first.frequencies, first.phases)
    return PolicyBatch(kind, layers, first.mean, first.std)
