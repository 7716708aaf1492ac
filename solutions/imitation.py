"""Imitation learning: motions learned from demonstrations as dynamical systems.

The demonstrations are the LASA handwriting dataset's (:func:`labkit.imitation.load_lasa`:
positions in mm, velocities in mm/s, every motion ending at the origin). You learn them four
ways:

- ``dmp_fit`` and ``dmp_rollout``: a discrete dynamic movement primitive
  (:class:`labkit.imitation.Dmp`) learned from one demonstration and replayed to a new goal,
  from a new start or at a new speed; ``obstacle_coupling`` adds the coupling term of Park,
  Hoffmann, Pastor and Schaal (2008) that steers it around a point obstacle;
- ``gmm_e_step``, ``gmm_m_step`` and ``gmm_em``: a Gaussian mixture of positions and
  velocities fitted by expectation–maximisation (:class:`labkit.imitation.Gmm`);
- ``gmr``: Gaussian mixture regression, the velocity field ``E[ẋ | x]`` read off the mixture;
- ``lyapunov_correction``: the field made globally asymptotically stable at the target by a
  quadratic Lyapunov function;
- ``modulate``: the modulation matrix of Khansari-Zadeh and Billard (2012) that bends a field
  around an obstacle (:class:`labkit.imitation.Ellipse`) and keeps its target;
- ``closest_configuration``: the correspondence problem for one hand position — the Franka
  configuration closest to it under a weighted metric, within the joint limits;
- ``fit_policy`` and ``dagger``: a Franka reaching policy learned from an expert
  (:class:`labkit.imitation.reaching.ReachingTask`) by behaviour cloning — ridge regression
  on random Fourier features (:class:`labkit.imitation.policies.FeaturePolicy`) — and by
  DAgger, which labels the learner's own states with the expert's actions.

Arrays have one row per sample: positions (n, d), velocities (n, d).

No function changes the arrays it is given (graded: the grader compares every array argument
with its own copy after the call); work on copies and return new arrays.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.special import logsumexp

from labkit.imitation import Dmp, Ellipse, Gmm, GmmFit, log_gaussian
from labkit.imitation.dagger import DaggerRun
from labkit.imitation.policies import FeaturePolicy, FourierFeatures
from labkit.imitation.reaching import ReachingTask, rollout
from labkit.robots import FrankaArm
from labkit.validation import as_configuration

__all__ = [
    "dmp_fit",
    "dmp_rollout",
    "obstacle_coupling",
    "gmm_e_step",
    "gmm_m_step",
    "gmm_em",
    "gmr",
    "lyapunov_correction",
    "modulate",
    "closest_configuration",
    "fit_policy",
    "dagger",
]


def _samples(value, name: str, dim: int | None = None) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim != 2 or (dim is not None and array.shape[1] != dim):
        shape = f"(n, {dim})" if dim is not None else "(n, d)"
        raise ValueError(f"{name} must have shape {shape}, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} holds NaN or inf")
    return array


# ------------------------------------------------------------ dynamic movement primitives
def dmp_fit(t, x, n_basis: int = 30, stiffness: float = 100.0, alpha: float = 4.0) -> Dmp:
    """Learn a DMP's forcing term from one demonstration: times ``t`` (T,) from 0 and
    positions ``x`` (T, d).

    With ``τ = t[-1]``, ``x₀ = x[0]``, ``g = x[-1]``, ``D = 2√K`` and the phase
    ``s = exp(−α t/τ)``, the transformation system ``τ v̇ = K(g − x) − Dv − K(g − x₀)s + K f(s)``
    with ``v = τẋ`` (so ``τ v̇ = τ² ẍ``) gives the forcing term the demonstration needs at
    every sample::

        f_target = (τ² ẍ − K(g − x) + D τ ẋ) / K + (g − x₀) s.

    The model is ``f(s) = Σᵢ ψᵢ(s) wᵢ / Σᵢ ψᵢ(s) · s``; locally weighted regression fits each
    basis function's weight on its own, by the least squares of ``f_target ≈ s·wᵢ`` weighted by
    ``ψᵢ``::

        wᵢ = Σ_k s_k ψᵢ(s_k) f_target,k / Σ_k s_k² ψᵢ(s_k)      (per dimension).

    Take ẋ and ẍ by finite differences of ``x`` over ``t`` (``np.gradient``). The basis
    (centres, widths, ``Dmp.activations``) is the library's: build a ``Dmp`` with zero weights
    to read it, then return the ``Dmp`` with your weights.

    Graded: the grader rolls your primitive out with its own integrator; it must retrace the
    demonstration (several LASA shapes).
    """
    # BEGIN SOLUTION hint: the demonstration's velocity and acceleration by differentiating it twice in time (np.gradient along the samples); one weight per basis and dimension, weighted by ψᵢ(s) over all samples
    t = np.asarray(t, dtype=float).ravel()
    x = _samples(x, "x")
    if len(t) != len(x) or len(t) < 3 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be increasing with one time per row of x (at least 3)")
    t = t - t[0]
    tau = float(t[-1])
    start, goal = x[0], x[-1]
    empty = Dmp(np.zeros((n_basis, x.shape[1])), start, goal, tau, stiffness, alpha)
    v = np.gradient(x, t, axis=0)
    a = np.gradient(v, t, axis=0)
    s = empty.phase(t)
    k, d = empty.stiffness, empty.damping
    target = (tau**2 * a - k * (goal - x) + d * tau * v) / k + (goal - start) * s[:, None]
    psi = empty.activations(s)  # (T, n)
    numerator = (psi * s[:, None]).T @ target  # (n, d)
    denominator = (psi * s[:, None] ** 2).sum(axis=0)  # (n,)
    weights = numerator / denominator[:, None]
    return Dmp(weights, start, goal, tau, stiffness, alpha)
    # END SOLUTION


def obstacle_coupling(x, v, obstacle, gain: float = 1000.0, beta: float = 2.0) -> np.ndarray:
    """Park et al.'s coupling term ``−∇ₓU`` (d,) at position ``x`` and velocity ``v`` (d,) for a
    point ``obstacle`` (d,).

    With ``r = x − o``, ``p = ‖r‖`` and ``cos θ = vᵀr / (‖v‖ p)`` (θ is the angle between the
    velocity and the direction from the obstacle to the point), the dynamic potential is

        U(x, v) = λ (−cos θ)^β ‖v‖ / p      for π/2 < θ ≤ π (cos θ < 0), 0 otherwise:

    it exists only while the motion heads towards the obstacle, grows as it gets closer and
    faster, and its negative gradient pushes the point away. Its gradient in ``x``::

        ∇ₓU = λ‖v‖ [ β (−cos θ)^(β−1) (−∇ₓcos θ) / p − (−cos θ)^β r / p³ ],
        ∇ₓcos θ = v / (‖v‖ p) − (vᵀr) r / (‖v‖ p³).

    Return zero where ``cos θ ≥ 0`` or ``v = 0``.

    Graded: equal to the grader's finite differences of ``U`` at random points; zero when
    moving away; a DMP rolled out with it keeps clear of an obstacle on the demonstration.
    """
    # BEGIN SOLUTION hint: compute cos θ first and return zeros when it is ≥ 0; then the two terms of ∇U above, and return minus it
    x, v, o = (np.asarray(a, dtype=float).ravel() for a in (x, v, obstacle))
    r = x - o
    p = np.linalg.norm(r)
    speed = np.linalg.norm(v)
    if speed == 0.0 or p == 0.0:
        return np.zeros_like(x)
    cosine = float(v @ r) / (speed * p)
    if cosine >= 0.0:
        return np.zeros_like(x)
    grad_cos = v / (speed * p) - float(v @ r) * r / (speed * p**3)
    gradient = (
        gain
        * speed
        * (beta * (-cosine) ** (beta - 1) * (-grad_cos) / p - (-cosine) ** beta * r / p**3)
    )
    return -gradient
    # END SOLUTION


def dmp_rollout(
    dmp: Dmp,
    dt: float,
    steps: int | None = None,
    obstacles=None,
    gain: float = 1000.0,
    beta: float = 2.0,
) -> np.ndarray:
    """Integrate the DMP from ``dmp.start`` with Euler steps of ``dt``: positions
    (steps + 1, d), the first row the start. ``steps`` defaults to ``round(dmp.tau / dt)``.

    Per step, with ``x``, ``v``, the phase ``s`` and the forcing term ``dmp.forcing(s)`` at the
    step's start::

        v̇ = (K(g − x) − Dv − K(g − x₀)s + K f(s) + Σ_o p_o(x, v)) / τ,
        ẋ = v / τ,       ṡ = −α s / τ,

    update ``v`` first and then ``x`` with the new ``v`` (semi-implicit Euler, stable at the
    stiff spring's step sizes; explicit Euler, ``x`` with the old ``v``, is another scheme),
    and ``s`` by its own Euler step. ``obstacles`` (m, d) are point
    obstacles, each adding ``obstacle_coupling(x, v, o, gain, beta)``. A new goal, start or
    duration is a new ``Dmp`` (``dmp.moved(goal=...)``).

    Graded: equal to the grader's own semi-implicit Euler steps (1e-6 of the shape's size),
    for the demonstration's goal, a new goal, a new start and twice the duration; with
    obstacles, the path keeps clear of them.
    """
    # BEGIN SOLUTION hint: keep x, v and s; each step computes v̇ from the formula, then v += v̇ dt, x += v/τ dt, s += −α s/τ dt
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    steps = int(round(dmp.tau / dt)) if steps is None else int(steps)
    points = np.zeros((0, dmp.dim)) if obstacles is None else _samples(obstacles, "obstacles")
    k, d, tau = dmp.stiffness, dmp.damping, dmp.tau
    x, v, s = dmp.start.copy(), np.zeros(dmp.dim), 1.0
    out = np.empty((steps + 1, dmp.dim))
    out[0] = x
    for i in range(steps):
        acceleration = (
            k * (dmp.goal - x) - d * v - k * (dmp.goal - dmp.start) * s + k * dmp.forcing(s)[0]
        )
        for o in points:
            acceleration = acceleration + obstacle_coupling(x, v, o, gain, beta)
        v = v + acceleration / tau * dt
        x = x + v / tau * dt
        s = s - dmp.alpha * s / tau * dt
        out[i + 1] = x
    return out
    # END SOLUTION


# ------------------------------------------------------------ Gaussian mixtures
def gmm_e_step(data, gmm: Gmm) -> tuple[np.ndarray, float]:
    """The E-step: responsibilities ``γ`` (n, K) and the data's log-likelihood under ``gmm``.

    ``γ_nk = π_k 𝒩(z_n; μ_k, Σ_k) / Σ_j π_j 𝒩(z_n; μ_j, Σ_j)``, each row summing to 1, and
    ``log L = Σ_n log Σ_k π_k 𝒩(z_n; μ_k, Σ_k)``. Work with logarithms
    (``labkit.imitation.log_gaussian``, ``scipy.special.logsumexp``): in 4-D the densities of
    far points underflow to 0 and the ratio becomes 0/0.

    Graded: equal to the grader's (1e-8) on data with far outliers.
    """
    # BEGIN SOLUTION hint: a (n, K) array of log π_k + log 𝒩; logsumexp over k gives each point's log-likelihood; subtract it and exponentiate
    z = _samples(data, "data", gmm.dim)
    log_joint = np.column_stack(
        [
            np.log(w) + log_gaussian(z, m, c)
            for w, m, c in zip(gmm.weights, gmm.means, gmm.covariances, strict=True)
        ]
    )
    log_point = logsumexp(log_joint, axis=1)
    return np.exp(log_joint - log_point[:, None]), float(log_point.sum())
    # END SOLUTION


def gmm_m_step(data, responsibilities, regularisation: float = 1e-6) -> Gmm:
    """The M-step: the mixture that maximises the expected log-likelihood under ``γ`` (n, K).

    With ``N_k = Σ_n γ_nk``::

        π_k = N_k / n,     μ_k = Σ_n γ_nk z_n / N_k,
        Σ_k = Σ_n γ_nk (z_n − μ_k)(z_n − μ_k)ᵀ / N_k + ε I,

    where ``ε = regularisation`` keeps every covariance positive definite when a component
    collapses onto few points.

    Graded: equal to the grader's weighted means and covariances (1e-8).
    """
    # BEGIN SOLUTION hint: N_k are the column sums of γ; the means are γᵀz / N_k; each covariance uses the centred data weighted by its column of γ
    z = _samples(data, "data")
    gamma = _samples(responsibilities, "responsibilities")
    if len(gamma) != len(z):
        raise ValueError("responsibilities must have one row per data point")
    counts = gamma.sum(axis=0)
    means = gamma.T @ z / counts[:, None]
    covariances = np.empty((len(counts), z.shape[1], z.shape[1]))
    for k in range(len(counts)):
        centred = z - means[k]
        covariances[k] = (gamma[:, k, None] * centred).T @ centred / counts[k]
        covariances[k] += regularisation * np.eye(z.shape[1])
    return Gmm(counts / len(z), means, covariances)
    # END SOLUTION


def gmm_em(
    data,
    components: int,
    rng: np.random.Generator,
    iterations: int = 100,
    tolerance: float = 1e-6,
    regularisation: float = 1e-6,
) -> GmmFit:
    """Fit a mixture of ``components`` Gaussians to ``data`` (n, d) by EM.

    Initial guess: ``components`` distinct data points drawn with ``rng`` as the means, the
    data's covariance (plus ``regularisation`` I) for every component, equal weights. Then
    alternate ``gmm_e_step`` and ``gmm_m_step`` for at most ``iterations`` rounds; stop early
    when the log-likelihood gained less than ``tolerance`` times its magnitude. Return the last
    mixture and every E-step's log-likelihood (``GmmFit``): EM never lowers it.

    Graded: the log-likelihood never falls (the grader recomputes the last one); the mixture
    finds the components of data drawn from a known mixture; the same ``rng`` seed gives the
    same fit, and the fit uses ``rng`` (not NumPy's global generator).
    """
    # BEGIN SOLUTION hint: the initial means are distinct data points drawn with rng (none twice); loop E-step, record the log-likelihood, M-step, and test the gain
    z = _samples(data, "data")
    n, d = z.shape
    if not 1 <= components <= n:
        raise ValueError(f"components must be between 1 and the {n} data points")
    means = z[rng.choice(n, components, replace=False)]
    spread = np.cov(z.T).reshape(d, d) + regularisation * np.eye(d)
    gmm = Gmm(np.full(components, 1.0 / components), means, np.repeat(spread[None], components, 0))
    history: list[float] = []
    for _ in range(iterations):
        gamma, log_likelihood = gmm_e_step(z, gmm)
        history.append(log_likelihood)
        if len(history) > 1 and history[-1] - history[-2] < tolerance * abs(history[-1]):
            break
        gmm = gmm_m_step(z, gamma, regularisation)
    return GmmFit(gmm, np.array(history))
    # END SOLUTION


def gmr(gmm: Gmm, x, inputs: int) -> np.ndarray:
    """Gaussian mixture regression: ``E[y | x]`` (n, d − inputs) of a mixture over ``z = (x, y)``
    whose first ``inputs`` dimensions are the inputs ``x`` (n, inputs).

    Split every component into its input and output blocks (``μ_x, μ_y``, ``Σ_xx``, ``Σ_yx``).
    Each component's conditional mean is the linear regression
    ``μ_y + Σ_yx Σ_xx⁻¹ (x − μ_x)``, and the components mix with the weights
    ``h_k(x) = π_k 𝒩(x; μ_x,k, Σ_xx,k) / Σ_j π_j 𝒩(x; μ_x,j, Σ_xx,j)`` — how much each
    explains the input::

        E[y | x] = Σ_k h_k(x) (μ_y,k + Σ_yx,k Σ_xx,k⁻¹ (x − μ_x,k)).

    Compute ``h`` with logarithms, as in the E-step: far from the data every density
    underflows. Fitted to ``(x, ẋ)``, ``gmr`` is a velocity field.

    Graded: equal (1e-8) to the conditional mean the grader computes for a known mixture, near
    and far from its components.
    """
    # BEGIN SOLUTION hint: log h_k from the input block only (normalise with logsumexp); Σ_yx Σ_xx⁻¹ with np.linalg.solve; sum the K regressions weighted by h
    x = _samples(x, "x", inputs)
    if not 1 <= inputs < gmm.dim:
        raise ValueError(f"inputs must be between 1 and {gmm.dim - 1}, got {inputs!r}")
    i, o = slice(0, inputs), slice(inputs, gmm.dim)
    log_h = np.column_stack(
        [
            np.log(w) + log_gaussian(x, m[i], c[i, i])
            for w, m, c in zip(gmm.weights, gmm.means, gmm.covariances, strict=True)
        ]
    )
    h = np.exp(log_h - logsumexp(log_h, axis=1, keepdims=True))
    out = np.zeros((len(x), gmm.dim - inputs))
    for k, (m, c) in enumerate(zip(gmm.means, gmm.covariances, strict=True)):
        gain = np.linalg.solve(c[i, i], c[i, o]).T  # Σ_yx Σ_xx⁻¹
        out += h[:, k, None] * (m[o] + (x - m[i]) @ gain.T)
    return out
    # END SOLUTION


# ------------------------------------------------------------ stability and obstacles
def lyapunov_correction(
    x, velocity, P, target, rho0: float = 100.0, kappa0: float = 0.05
) -> np.ndarray:
    """Velocities (n, d) corrected so that ``V(x) = (x − x*)ᵀP(x − x*)`` decreases along them.

    A learned field ``f`` gives ``velocity`` at ``x`` (both (n, d)); ``P`` (d, d) is symmetric
    positive definite and ``target`` is ``x*``. Ask ``V̇ = ∇Vᵀu ≤ −ρ(x)`` with
    ``ρ(x) = ρ₀ (1 − exp(−κ₀ ‖x − x*‖²))`` (zero at the target, ``ρ₀`` far from it) and change
    ``f`` as little as possible: where ``c = ∇Vᵀf + ρ(x) > 0``,

        u = f − c ∇V / ‖∇V‖²        (the least change along ∇V that makes V̇ = −ρ),

    elsewhere ``u = f``; at the target itself ``u = 0``. Then ``V`` falls along every motion,
    so every motion reaches ``x*``: the field is globally asymptotically stable, whatever the
    regression learned.

    Graded: ``V̇ ≤ −ρ`` at every point the grader draws; the velocities are unchanged where
    they already descend fast enough; rollouts from 100 random starts all reach the target.
    """
    # BEGIN SOLUTION hint: ∇V = 2P(x − x*) per row; c per row; subtract c ∇V/‖∇V‖² only on rows with c > 0
    x = _samples(x, "x")
    f = _samples(velocity, "velocity", x.shape[1])
    if len(f) != len(x):
        raise ValueError("velocity must have one row per position")
    e = x - np.asarray(target, dtype=float)
    gradient = 2.0 * e @ np.asarray(P, dtype=float).T
    rho = rho0 * (1.0 - np.exp(-kappa0 * np.sum(e * e, axis=1)))
    c = np.sum(gradient * f, axis=1) + rho
    norm2 = np.sum(gradient * gradient, axis=1)
    at_target = norm2 == 0.0
    scale = np.where((c > 0) & ~at_target, c / np.where(at_target, 1.0, norm2), 0.0)
    out = f - scale[:, None] * gradient
    out[at_target] = 0.0
    return out
    # END SOLUTION


def modulate(x, velocity, obstacle: Ellipse, reactivity: float = 1.0) -> np.ndarray:
    """Velocities (n, 2) bent around ``obstacle`` by the modulation matrix ``M(x)``.

    With Γ and its gradient from the obstacle (``obstacle.gamma(x)``, ``obstacle.normal(x)``),
    the unit normal ``n = ∇Γ/‖∇Γ‖``, the tangent ``e = (−n₂, n₁)`` and the basis
    ``E = [n e]``::

        M(x) = E D E⁻¹,    D = diag(1 − 1/Γ^(1/ρ), 1 + 1/Γ^(1/ρ)),    u = M(x) f(x),

    (ρ = ``reactivity``). On the boundary (Γ = 1) the normal part of the velocity vanishes and
    the tangential part doubles, so no motion enters; far away (Γ → ∞) ``M → I`` and the field
    is unchanged. ``M`` is full rank outside the obstacle, so the target (outside it) stays the
    only equilibrium but for saddles behind the obstacle.

    Graded: the normal part of a velocity is scaled by ``1 − 1/Γ^(1/ρ)`` and the tangential
    part by ``1 + 1/Γ^(1/ρ)``; rollouts of a modulated stable field never enter the obstacle
    and still reach the target.
    """
    # BEGIN SOLUTION hint: per point build E from the unit normal and its perpendicular, D from Γ, and apply E D E⁻¹ (np.linalg.solve or the inverse of a 2x2)
    x = _samples(x, "x", 2)
    f = _samples(velocity, "velocity", 2)
    gamma = obstacle.gamma(x)
    normal = obstacle.normal(x)
    normal = normal / np.linalg.norm(normal, axis=1, keepdims=True)
    tangent = np.column_stack([-normal[:, 1], normal[:, 0]])
    basis = np.stack([normal, tangent], axis=2)  # (n, 2, 2): columns n and e
    inverse = 1.0 / gamma ** (1.0 / reactivity)
    eigen = np.stack([1.0 - inverse, 1.0 + inverse], axis=1)  # (n, 2)
    coordinates = np.linalg.solve(basis, f[:, :, None])[:, :, 0]  # E⁻¹ f
    return np.einsum("nij,nj->ni", basis, eigen * coordinates)
    # END SOLUTION


# ------------------------------------------------------------ the correspondence problem
def closest_configuration(
    arm: FrankaArm, target, posture=None, posture_weight: float = 1e-5, q0=None
) -> np.ndarray:
    """The Franka configuration closest to the hand position ``target`` (3,), in metres, under
    the metric

        c(q) = ‖x(q) − x*‖² + w ‖q − θ*‖²,     q_min ≤ q ≤ q_max,

    with ``x(q)`` the hand (``arm.fk(q)[0]``), ``θ*`` the ``posture`` reference (7,) (default
    ``arm.home``) and ``w`` = ``posture_weight`` (m²/rad²: small, so that the posture only
    settles the arm's redundancy). Written as least squares, ``c = ‖r(q)‖²`` with the residual
    ``r(q) = [x(q) − x*, √w (q − θ*)]`` (10,) and its Jacobian ``[J_p(q); √w I]`` (10, 7),
    ``J_p = arm.jacobian(q)[:3]``: minimise it within the joint limits (``arm.lower``,
    ``arm.upper``) from ``q0`` (default ``arm.home``) with ``scipy.optimize.least_squares``.

    Where the target is out of reach, the answer is the closest compromise and its residual
    ``‖x(q) − x*‖`` is what the Franka cannot do: that is the correspondence problem.

    Graded: the configuration is within the limits; no configuration near it has a lower
    cost (the grader minimises again from it); a target in reach is reached within 1 mm, one
    behind the robot too (a joint at its limit), and one out of reach as closely as the arm
    can.
    """
    # BEGIN SOLUTION hint: two small functions of q (the residual and its Jacobian), then least_squares(residual, q0, jac=..., bounds=(arm.lower, arm.upper))
    hand_target = as_configuration(target, 3, "target")
    posture = arm.home if posture is None else arm.check_q(posture, "posture")
    start = np.clip(arm.home if q0 is None else arm.check_q(q0, "q0"), arm.lower, arm.upper)
    root = np.sqrt(posture_weight)

    def residual(q):
        return np.concatenate([arm.fk(q)[0] - hand_target, root * (q - posture)])

    def jacobian(q):
        return np.vstack([arm.jacobian(q)[:3], root * np.eye(7)])

    found = least_squares(residual, start, jac=jacobian, bounds=(arm.lower, arm.upper))
    return found.x
    # END SOLUTION


def fit_policy(
    observations,
    actions,
    ridge: float = 1e-3,
    features: int = 300,
    bandwidth: float = 3.0,
    seed: int = 0,
) -> FeaturePolicy:
    """Behaviour cloning's learner: ridge regression of ``actions`` (n, m) on random Fourier
    features of ``observations`` (n, d).

    With the features ``φ = FourierFeatures.fit(observations, features, bandwidth, seed)`` and
    ``Φ = φ(observations)`` (n, F), the weights minimise

        ‖Φ W − A‖² + λ n ‖W‖²,     W = (ΦᵀΦ + λ n I)⁻¹ Φᵀ A,

    (λ = ``ridge``; the ``n`` keeps λ's meaning as the data grow). Return
    ``FeaturePolicy(φ, W)``, the policy ``π(o) = φ(o) W``.

    Graded: the weights are the ridge solution of the data (checked on data the grader makes
    up and on the reaching task's expert data); the policy is the same for the same data.
    """
    # BEGIN SOLUTION hint: build the features from the observations, then one np.linalg.solve of the regularised normal equations
    x = _samples(observations, "observations")
    y = _samples(actions, "actions")
    if len(y) != len(x):
        raise ValueError(f"actions must have one row per observation ({len(x)}), got {len(y)} rows")
    phi_map = FourierFeatures.fit(x, features, bandwidth, seed)
    phi = phi_map(x)
    gram = phi.T @ phi + ridge * len(x) * np.eye(phi.shape[1])
    return FeaturePolicy(phi_map, np.linalg.solve(gram, phi.T @ y))
    # END SOLUTION


def dagger(
    task: ReachingTask,
    observations,
    actions,
    rounds: int = 5,
    episodes: int = 5,
    rng: np.random.Generator | None = None,
) -> DaggerRun:
    """DAgger (Ross, Gordon and Bagnell 2011) on the reaching ``task``, from the expert's data
    ``observations`` (N₀, 13) and ``actions`` (N₀, 7).

    ``π₀ = fit_policy(D₀)`` on the expert's data ``D₀``; then for each of ``rounds`` rounds:

    1. roll the current policy out on ``episodes`` episodes, each from
       ``q0, goal = task.sample(rng)`` with ``rollout(task, policy, q0, goal)``;
    2. label every state it visited with the expert's action there
       (``Rollout.observations`` and ``Rollout.expert_actions``);
    3. aggregate: ``D ← D ∪`` those pairs, and fit the next policy to all of ``D``.

    (The learner alone acts from the first round on: DAgger's mixing β = 0 after ``π₀``.)
    Return ``DaggerRun(policies, observations, actions, sizes)``: the ``rounds + 1``
    policies, the aggregated data (expert rows first, then the rounds' in order) and the
    size of the data each policy was fitted to.

    Graded: the data keep the expert's rows and add ``episodes · horizon`` rows per round,
    each round's rows are states its policy visited, every label is the expert's action at
    its state, each policy is the ridge fit of the data so far, the same ``rng`` seed gives
    the same run, and the last policy reaches the goal far more often than ``π₀``.
    """
    # BEGIN SOLUTION hint: keep lists of observation and label arrays; each round, rollout() the current policy, append run.observations and run.expert_actions, refit on np.vstack of everything
    x = [_samples(observations, "observations", 13)]
    y = [_samples(actions, "actions", 7)]
    if len(y[0]) != len(x[0]):
        raise ValueError("actions must have one row per observation")
    policies = [fit_policy(x[0], y[0])]
    sizes = [len(x[0])]
    for _ in range(rounds):
        episodes_of_round = [task.sample(rng) for _ in range(episodes)]
        for start, goal in episodes_of_round:
            run = rollout(task, policies[-1], start, goal)
            x.append(run.observations)
            y.append(run.expert_actions)
        data_x, data_y = np.vstack(x), np.vstack(y)
        policies.append(fit_policy(data_x, data_y))
        sizes.append(len(data_x))
    return DaggerRun(tuple(policies), np.vstack(x), np.vstack(y), tuple(sizes))
    # END SOLUTION
