"""Graded tests of the imitation topic: DMPs, Gaussian mixtures by EM, GMR, a stabilised field,
modulation around an obstacle — on the LASA handwriting data.

The grader integrates every primitive and every field itself (its own Euler steps for the DMP,
the library's RK4 for fields), computes Gaussian densities with scipy, differentiates the
coupling potential by finite differences, and draws its own random starts. A test that needs
another exercise (the obstacle test needs ``dmp_rollout``) checks that one first, so a wrong
helper is named as the cause.

The grader keeps a copy of every array it passes and compares the argument with it after
the call (``_untouched``): a function that writes into its input is told "changed its
argument … in place", and the expectations come from the grader's own data.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares
from scipy.special import logsumexp, softmax
from scipy.stats import multivariate_normal

import labkit
from labkit.grading.checks import fmt, graded_with, prerequisite, returned_array, untouched
from labkit.grading.loops import Command, Input, closed_loop
from labkit.imitation import (
    Dmp,
    Ellipse,
    FeaturePolicy,
    FourierFeatures,
    Gmm,
    GmmFit,
    RadialBasisField,
    convergence,
    fit_quadratic_lyapunov,
    integrate,
    load_lasa,
    swept_error_area,
)
from labkit.imitation.dagger import DaggerRun
from labkit.imitation.reaching import ReachingTask, evaluate, expert_dataset

# Time limits are about 10x what the reference needs in the student worker on 2 shared cores,
# at least 10 s.


@pytest.fixture
def imitation():
    """The implementation being graded (``LABKIT_SUBMISSION``)."""
    return labkit.exercise("imitation")


def _untouched(module, name: str, *args, **kwargs):
    """``module.<name>(*args, **kwargs)``, failing when it writes into an array argument."""
    return untouched(module, "imitation", name, *args, **kwargs)


# ------------------------------------------------------------ the grader's own DMP
def _grader_dmp(t, x, n_basis: int = 30) -> Dmp:
    """A primitive for the rollout tests, its weights by one global least-squares fit of the
    demonstration's accelerations (not the exercise's locally weighted regression): any
    weights make a valid primitive to integrate."""
    empty = Dmp(np.zeros((n_basis, 2)), x[0], x[-1], float(t[-1]))
    tau, k = empty.tau, empty.stiffness
    s = empty.phase(t)
    basis = empty.activations(s)
    basis = basis / basis.sum(axis=1, keepdims=True) * s[:, None]  # f(s) = basis @ w
    velocity = np.gradient(x, t, axis=0)
    spring = k * (x[-1] - x) - empty.damping * tau * velocity - k * np.outer(s, x[-1] - x[0])
    wanted = (tau**2 * np.gradient(velocity, t, axis=0) - spring) / k
    weights = np.linalg.lstsq(basis, wanted, rcond=None)[0]
    return Dmp(weights, x[0], x[-1], tau)


def _ode_rollout(dmp: Dmp, dt: float, steps: int) -> np.ndarray:
    """The transformation system integrated by scipy's RK45 to 1e-9, sampled every ``dt``: the
    exact motion that Euler steps approach."""
    stiffness, tau = dmp.stiffness, dmp.tau

    def rates(_, state):
        x, v, s = state[:2], state[2:4], state[4]
        acc = stiffness * (dmp.goal - x + dmp.forcing(s)[0] - (dmp.goal - dmp.start) * s)
        acc = acc - dmp.damping * v
        return np.r_[v / tau, acc / tau, -dmp.alpha * s / tau]

    times = dt * np.arange(steps + 1)
    state0 = np.r_[dmp.start, 0.0, 0.0, 1.0]
    solution = solve_ivp(rates, (0, times[-1]), state0, t_eval=times, rtol=1e-9, atol=1e-9)
    return solution.y[:2].T


def _demo(name: str, index: int = 0):
    d = load_lasa(name).demos[index]
    return d.t, d.x, float(d.t[1] - d.t[0])


def _returned_dmp(value, function: str) -> Dmp:
    assert isinstance(value, Dmp), (
        f"{function} must return a labkit.imitation.Dmp, got {type(value).__name__}"
    )
    return value


# Reproduction bound: 3 % of the shape's size. The reference's worst error on the first
# demonstration of the graded shapes is 0.4–1.4 % (Angle 0.9 %, Sine 0.9 %, WShape 1.4 %,
# Khamesh 0.8 %, GShape 1.2 %); a fit without the (g − x₀)s term ends 25–60 % off, one
# without the s factor in the regression 10–40 %.
_REPRODUCTION = 0.03


def _check_fit(imitation, name: str) -> None:
    t, x, dt = _demo(name)
    dmp = _returned_dmp(_untouched(imitation, "dmp_fit", t.copy(), x.copy()), "dmp_fit")
    assert dmp.weights.shape == (30, 2), (
        f"dmp_fit on {name}: the default primitive has 30 basis functions and 2 dimensions, "
        f"so weights of shape (30, 2); got {dmp.weights.shape}"
    )
    for label, got, want in (("start", dmp.start, x[0]), ("goal", dmp.goal, x[-1])):
        assert np.allclose(got, want, atol=1e-9), (
            f"dmp_fit on {name}: the primitive's {label} is {fmt(got)}, the demonstration's "
            f"is {fmt(want)}"
        )
    assert abs(dmp.tau - t[-1]) <= 1e-9, (
        f"dmp_fit on {name}: tau is {dmp.tau:.4g} s, the demonstration lasts {t[-1]:.4g} s"
    )
    path = _ode_rollout(dmp, dt, len(t) - 1)
    error = np.linalg.norm(path - x, axis=1)
    size = float(np.ptp(x, axis=0).max())
    worst = int(np.argmax(error))
    assert error[worst] <= _REPRODUCTION * size, (
        f"dmp_fit on {name}: replayed by the grader, your primitive is {error[worst]:.1f} mm "
        f"from the demonstration at sample {worst} of {len(t)} (t = {t[worst]:.2f} s), more "
        f"than {100 * _REPRODUCTION:.0f} % of the shape's {size:.0f} mm. Check the forcing "
        "target (τ²ẍ − K(g − x) + Dτẋ)/K + (g − x₀)s and the regression weights "
        "Σ s ψ f / Σ s² ψ"
    )


@pytest.mark.points(3)
@pytest.mark.time_limit(20)
def test_dmp_fit_reproduces_the_demonstration(imitation):
    """dmp_fit learns a forcing term that retraces the demonstration"""
    _check_fit(imitation, "Angle")
    _check_fit(imitation, "Sine")


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(20)
def test_dmp_fit_other_shapes(imitation):
    """dmp_fit on shapes the notebook does not show"""
    for name in ("WShape", "Khamesh", "GShape"):
        _check_fit(imitation, name)


def _grader_euler(
    dmp: Dmp, dt: float, steps: int, explicit: bool = False, start_moves: bool = False
) -> np.ndarray:
    """The grader's own Euler steps of the transformation system: every rate from the values
    at the start of the step, then v, then x with the new v (semi-implicit Euler, as the
    docstring asks). Two slips the feedback names: ``explicit``, x moved with the old v, and
    ``start_moves``, x₀ in K(g − x₀)s moving with x (x stepped in place in dmp.start)."""
    spring, tau = dmp.stiffness, dmp.tau
    position, velocity, phase = np.array(dmp.start, dtype=float), np.zeros(dmp.dim), 1.0
    path = np.empty((steps + 1, dmp.dim))
    path[0] = position
    for i in range(1, steps + 1):
        travel = dmp.goal - (position if start_moves else dmp.start)
        push = spring * (dmp.goal - position + dmp.forcing(phase)[0] - travel * phase)
        faster = velocity + dt * (push - dmp.damping * velocity) / tau
        position = position + dt / tau * (velocity if explicit else faster)
        velocity, phase = faster, phase * (1.0 - dt * dmp.alpha / tau)
        path[i] = position
    return path


def _check_rollout(imitation, dmp: Dmp, dt: float, steps: int, label: str) -> np.ndarray:
    want = _grader_euler(dmp, dt, steps)
    # the student gets a copy of the primitive (Dmp copies its arrays): one that steps x in
    # place in dmp.start must not change the grader's
    got = _untouched(imitation, "dmp_rollout", dmp.moved(), dt, steps)
    got = returned_array(got, "dmp_rollout", (steps + 1, dmp.dim))
    error = np.linalg.norm(got - want, axis=1)
    worst = int(np.argmax(error))
    scale = float(np.ptp(want, axis=0).max())
    if worst == 0:
        hint = "row 0 must be the start"
    elif np.abs(got - _grader_euler(dmp, dt, steps, explicit=True)).max() <= 1e-6 * scale:
        hint = (
            "that is explicit Euler, x moved with the velocity of the step's start; the "
            "docstring's scheme is semi-implicit Euler: update v first, then move x with the "
            "new v (stable at the stiff spring's step sizes)"
        )
    elif np.abs(got - _grader_euler(dmp, dt, steps, start_moves=True)).max() <= 1e-6 * scale:
        hint = (
            "the start x₀ in K(g − x₀)s moves with x — x is stepped in place in the "
            "primitive's own start array, so dmp.start changes as the motion runs: keep the "
            "position in an array of its own"
        )
    else:
        hint = (
            "each step: v̇ from the transformation system at the step's start, then v and x "
            "(both rates divided by τ; x with the new v), then s"
        )
    # Graded at the docstring's promise, 1e-6 of the shape's size, against the grader's own
    # semi-implicit Euler steps. Measured on the graded motions (Angle's 2.5 ms steps and
    # Sine's 5.2 ms; the demonstration's goal, a new goal, a new start, twice τ, 200 steps):
    # the reference matches them to 3.4e-14 of the size, explicit Euler is 1.4e-3–8.3e-3 of
    # it away (both lie within 0.5 % of the exact motion, so the old 1 % bound passed both),
    # and forgetting τ, a sign or the phase term puts the motion 10–40 % off.
    assert error[worst] <= 1e-6 * scale, (
        f"dmp_rollout ({label}): step {worst} is {fmt(got[worst])}, the grader's Euler steps "
        f"are at {fmt(want[worst])} ({error[worst]:.3g} mm apart): {hint}"
    )
    return got


@pytest.mark.points(3)
@pytest.mark.time_limit(30)
def test_dmp_rollout_integrates_the_system(imitation):
    """dmp_rollout integrates the transformation system: same, new goal, new start, 2x slower"""
    t, x, dt = _demo("Angle")
    dmp = _grader_dmp(t, x)
    steps = len(t) - 1
    _check_rollout(imitation, dmp, dt, steps, "the demonstration's goal")
    goal = np.array([8.0, -6.0])
    moved = _check_rollout(imitation, dmp.moved(goal=goal), dt, 3 * steps, "a new goal")
    assert np.linalg.norm(moved[-1] - goal) <= 0.5, (
        f"dmp_rollout: with the goal moved to {fmt(goal)} the motion ends at {fmt(moved[-1])}"
    )
    _check_rollout(imitation, dmp.moved(start=x[0] + [5.0, 10.0]), dt, steps, "a new start")
    slow = _check_rollout(imitation, dmp.moved(tau=2 * dmp.tau), dt, 2 * steps, "twice tau")
    original = _ode_rollout(dmp, dt, steps)
    # The same path at half the speed: sample 2k of the slow motion against sample k of the
    # exact motion.
    gap = np.linalg.norm(slow[::2] - original, axis=1).max()
    assert gap <= 1.0, (
        f"dmp_rollout: with tau doubled the motion should retrace the same path at half the "
        f"speed, but it is {gap:.1f} mm away from it"
    )


# ------------------------------------------------------------ coupling term
def _potential(x, v, o, gain, beta) -> float:
    r = x - o
    p = np.linalg.norm(r)
    cosine = v @ r / (np.linalg.norm(v) * p)
    return gain * (-cosine) ** beta * np.linalg.norm(v) / p if cosine < 0 else 0.0


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_obstacle_coupling_is_minus_the_gradient(imitation):
    """obstacle_coupling equals −∇U of Park's potential, and vanishes when moving away"""
    rng = np.random.default_rng(3)
    o = np.array([1.0, -2.0])
    checked = 0
    while checked < 8:
        x = o + rng.uniform(-10, 10, 2)
        v = rng.uniform(-50, 50, 2)
        gain, beta = (1000.0, 2.0) if checked % 2 == 0 else (300.0, 3.0)
        got = _untouched(imitation, "obstacle_coupling", x.copy(), v.copy(), o.copy(), gain, beta)
        got = returned_array(got, "obstacle_coupling", (2,))
        moving_towards = v @ (x - o) < 0
        if not moving_towards:
            assert np.allclose(got, 0.0), (
                f"obstacle_coupling: at x = {fmt(x)} moving with v = {fmt(v)} away from the "
                f"obstacle at {fmt(o)} the potential is zero, so the term must be zero; got "
                f"{fmt(got)}"
            )
            continue
        eps = 1e-6
        want = -np.array(
            [
                (_potential(x + e, v, o, gain, beta) - _potential(x - e, v, o, gain, beta))
                / (2 * eps)
                for e in np.eye(2) * eps
            ]
        )
        assert np.allclose(got, want, rtol=1e-4, atol=1e-6 * np.abs(want).max()), (
            f"obstacle_coupling at x = {fmt(x)}, v = {fmt(v)}, obstacle {fmt(o)}, λ = "
            f"{gain:g}, β = {beta:g}: got {fmt(got)}, but −∇U by finite differences is "
            f"{fmt(want)}"
            + (
                " (the sign is flipped: the term is minus the gradient)"
                if np.allclose(got, -want, rtol=1e-4)
                else ": check both terms of ∇U and ∇cos θ"
            )
        )
        checked += 1


@pytest.mark.points(2)
@pytest.mark.time_limit(60)
def test_dmp_keeps_clear_of_an_obstacle(imitation):
    """a DMP rolled out with the coupling term keeps clear of an obstacle on its path"""
    t, x, dt = _demo("Sine")
    dmp = _grader_dmp(t, x)
    with prerequisite("dmp_rollout", "test_dmp_rollout_integrates_the_system"):
        _check_rollout(imitation, dmp, dt, 200, "the first 200 steps")
    obstacle = x[len(x) // 2] + np.array([0.5, 0.5])
    steps = 3 * (len(t) - 1)  # 3τ: the forcing term has faded
    path = _untouched(
        imitation, "dmp_rollout", dmp.moved(), dt, steps, np.array([obstacle]), 1000.0, 2.0
    )
    path = returned_array(path, "dmp_rollout with obstacles", (steps + 1, 2))
    distance = np.linalg.norm(path - obstacle, axis=1)
    # Measured: without the coupling the motion passes 0.71 mm from the point; with it
    # (λ = 1000, β = 2) 3.1 mm; with the sign flipped under 0.8 mm. Required: 2 mm.
    assert distance.min() >= 2.0, (
        f"dmp_rollout with an obstacle at {fmt(obstacle)}: the motion comes within "
        f"{distance.min():.2f} mm of it (step {int(np.argmin(distance))}); the coupling term "
        "must be added to the acceleration at every step, with the current x and v, and be "
        "minus the gradient of U (test_obstacle_coupling_is_minus_the_gradient)"
    )
    assert np.linalg.norm(path[-1] - dmp.goal) <= 2.0, (  # measured 0.04 mm at 3τ
        f"dmp_rollout with an obstacle: the motion ends at {fmt(path[-1])}, far from the goal "
        f"{fmt(dmp.goal)}"
    )


# ------------------------------------------------------------ Gaussian mixtures
def _mixture(seed: int, k: int = 3, d: int = 4) -> Gmm:
    rng = np.random.default_rng(seed)
    means = rng.uniform(-10, 10, (k, d))
    covariances = []
    for _ in range(k):
        a = rng.normal(size=(d, d))
        covariances.append(a @ a.T + 0.5 * np.eye(d))
    weights = rng.dirichlet(np.full(k, 3.0))
    return Gmm(weights, means, np.array(covariances))


def _grader_e_step(z, gmm: Gmm):
    """Responsibilities as a softmax of the library's log π_k 𝒩 (scipy's densities)."""
    log_joint = gmm.component_log_densities(z)
    return softmax(log_joint, axis=1), gmm.log_likelihood(z)


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_gmm_e_step(imitation):
    """gmm_e_step: responsibilities and log-likelihood, far outliers included"""
    gmm = _mixture(0)
    rng = np.random.default_rng(1)
    z = np.vstack([gmm.sample(200, rng), rng.uniform(-300, 300, (5, 4))])
    result = _untouched(imitation, "gmm_e_step", z.copy(), gmm)
    assert isinstance(result, tuple) and len(result) == 2, (
        "gmm_e_step must return (responsibilities, log_likelihood)"
    )
    gamma = returned_array(result[0], "gmm_e_step's responsibilities", (len(z), 3), finite=False)
    want_gamma, want_ll = _grader_e_step(z, gmm)
    assert np.isfinite(gamma).all(), (
        "gmm_e_step: some responsibilities are NaN or inf — the densities of the far points "
        "underflow to 0; work with log-densities and logsumexp"
    )
    row = int(np.argmax(np.abs(gamma - want_gamma).max(axis=1)))
    assert np.allclose(gamma, want_gamma, atol=1e-8), (
        f"gmm_e_step: the responsibilities of point {row} are {fmt(gamma[row])}, the "
        f"grader's {fmt(want_gamma[row])}; γ_nk = π_k 𝒩(z_n; μ_k, Σ_k) / Σ_j π_j 𝒩(z_n; μ_j, Σ_j)"
    )
    ll = float(result[1])
    assert abs(ll - want_ll) <= 1e-8 * abs(want_ll), (
        f"gmm_e_step: the log-likelihood is {ll:.6f}, the grader's {want_ll:.6f}: it is "
        "Σ_n log Σ_k π_k 𝒩(z_n; μ_k, Σ_k), summed over all points"
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_gmm_m_step(imitation):
    """gmm_m_step: weights, weighted means and covariances from responsibilities"""
    rng = np.random.default_rng(2)
    z = rng.normal(size=(150, 3)) * [1.0, 3.0, 0.5]
    gamma = rng.dirichlet(np.ones(4), size=150)
    reg = 1e-3
    got = _untouched(imitation, "gmm_m_step", z.copy(), gamma.copy(), reg)
    assert isinstance(got, Gmm), (
        f"gmm_m_step must return a labkit.imitation.Gmm, got {type(got).__name__}"
    )
    weights = gamma.mean(axis=0)
    means = np.array([np.average(z, axis=0, weights=g) for g in gamma.T])
    assert np.allclose(got.weights, weights, atol=1e-10), (
        f"gmm_m_step: weights {fmt(got.weights)}, expected {fmt(weights)} (N_k / n)"
    )
    assert np.allclose(got.means, means, atol=1e-8), (
        f"gmm_m_step: means {fmt(got.means[0])}… expected {fmt(means[0])}… (Σ_n γ_nk z_n / N_k)"
    )
    for k in range(4):
        want = np.cov(z.T, aweights=gamma[:, k], bias=True) + reg * np.eye(3)
        if np.allclose(got.covariances[k], want, atol=1e-8):
            continue
        # the second moment about the origin, Σ_n γ_nk z_n z_nᵀ / N_k: the uncentred slip
        moment = np.einsum("n,ni,nj->ij", gamma[:, k], z, z) / gamma[:, k].sum()
        if np.allclose(got.covariances[k], moment + reg * np.eye(3), atol=1e-8):
            hint = (
                ": it is Σ_n γ_nk z_n z_nᵀ / N_k, the spread about the origin — a covariance is "
                "centred: subtract the component's mean μ_k from every point before the outer "
                "products (the two differ by μ_k μ_kᵀ)"
            )
        elif np.allclose(got.covariances[k], want - reg * np.eye(3), atol=1e-8):
            hint = ": the regularisation εI is missing"
        else:
            hint = ""
        raise AssertionError(
            f"gmm_m_step: covariance {k} differs from Σ_n γ_nk (z_n − μ_k)(z_n − μ_k)ᵀ / N_k "
            f"+ εI; its diagonal is {fmt(np.diag(got.covariances[k]))}, expected "
            f"{fmt(np.diag(want))}" + hint
        )


def _returned_fit(value) -> GmmFit:
    assert isinstance(value, GmmFit), (
        f"gmm_em must return a labkit.imitation.GmmFit, got {type(value).__name__}"
    )
    return value


@functools.cache
def _lasa_data(name: str, stride: int = 10) -> np.ndarray:
    shape = load_lasa(name).every(stride)
    return np.column_stack([shape.positions, shape.velocities])


@pytest.mark.points(3)
@pytest.mark.time_limit(30)
def test_gmm_em_never_lowers_the_likelihood(imitation):
    """gmm_em: the log-likelihood never falls, and the grader agrees with its last value"""
    for name, k in (("Angle", 6), ("Sine", 5)):
        z = _lasa_data(name)
        fit = _returned_fit(_untouched(imitation, "gmm_em", z.copy(), k, np.random.default_rng(0)))
        history = returned_array(fit.log_likelihood, "GmmFit.log_likelihood", (None,))
        assert len(history) >= 2, "gmm_em must record the log-likelihood of every iteration"
        drops = np.flatnonzero(np.diff(history) < -1e-6 * np.abs(history[1:]))
        assert drops.size == 0, (
            f"gmm_em on {name}: the log-likelihood fell at iteration {drops[0] + 1}, from "
            f"{history[drops[0]]:.3f} to {history[drops[0] + 1]:.3f}. EM never lowers it: "
            "check gmm_m_step (test_gmm_m_step) and that each M-step uses the responsibilities "
            "of the E-step just before it"
        )
        final = fit.gmm.log_likelihood(z)
        assert final >= history[-1] - 1e-6 * abs(history[-1]), (
            f"gmm_em on {name}: the returned mixture's log-likelihood is {final:.3f}, below "
            f"the last recorded {history[-1]:.3f}"
        )
        assert fit.gmm.components == k, (
            f"gmm_em on {name}: asked for {k} components, got {fit.gmm.components}"
        )


@pytest.mark.points(2)
@pytest.mark.time_limit(30)
def test_gmm_em_finds_a_known_mixture(imitation):
    """gmm_em recovers the components of data drawn from a known mixture"""
    truth = _mixture(5, k=3, d=2)
    z = truth.sample(1500, np.random.default_rng(6))
    fit = _returned_fit(_untouched(imitation, "gmm_em", z.copy(), 3, np.random.default_rng(7)))
    best = max(
        (_returned_fit(imitation.gmm_em(z, 3, np.random.default_rng(seed))).gmm for seed in (8, 9)),
        key=lambda g: g.log_likelihood(z),
    )
    if best.log_likelihood(z) > fit.gmm.log_likelihood(z):
        fit = GmmFit(best, fit.log_likelihood)
    # Each true mean is matched to the nearest fitted one. Measured with the reference: within
    # 0.12 of the truth on means 8–14 apart; a fit that stops after one iteration is 2–6 away.
    for m in truth.means:
        gap = np.linalg.norm(fit.gmm.means - m, axis=1).min()
        assert gap <= 0.5, (
            f"gmm_em: data drawn from a mixture with a component at {fmt(m)}, but the "
            f"nearest fitted mean is {gap:.2f} away (fitted means {fmt(fit.gmm.means)}): "
            "check gmm_m_step (test_gmm_m_step), that each M-step uses the responsibilities of "
            "the E-step just before it, and that the loop stops only when the gain falls below "
            "the tolerance"
        )
    assert fit.gmm.log_likelihood(z) >= truth.log_likelihood(z) - 5.0, (
        "gmm_em: the fitted mixture explains the data worse than the mixture that drew it"
    )


@pytest.mark.points(1)
@pytest.mark.time_limit(20)
def test_gmm_em_draws_from_its_generator(imitation):
    """gmm_em draws its initial guess from the generator it is given"""
    z = _lasa_data("Angle")
    a = _returned_fit(imitation.gmm_em(z, 4, np.random.default_rng(11), iterations=3))
    np.random.seed(0)  # noqa: NPY002 (the global generator must not matter)
    b = _returned_fit(imitation.gmm_em(z, 4, np.random.default_rng(11), iterations=3))
    assert np.allclose(a.gmm.means, b.gmm.means), (
        "gmm_em: the same rng seed gave two different fits — draw the initial means from "
        "the rng argument, not from np.random"
    )
    c = _returned_fit(imitation.gmm_em(z, 4, np.random.default_rng(12), iterations=3))
    assert not np.allclose(a.gmm.means, c.gmm.means), (
        "gmm_em: two different generators gave the same fit — the initial means must be "
        "drawn with rng"
    )


# ------------------------------------------------------------ regression
def _grader_gmr(gmm: Gmm, x: np.ndarray, inputs: int) -> np.ndarray:
    """The grader's GMR, component by component: responsibilities in the log domain with
    the joint's marginal over the inputs, each expert the conditional mean of its Gaussian."""
    i, o = slice(None, inputs), slice(inputs, None)
    log_h = np.empty((len(x), len(gmm.weights)))
    experts = np.empty((len(gmm.weights), len(x), gmm.dim - inputs))
    for k in range(len(gmm.weights)):
        mean, cov = gmm.means[k], gmm.covariances[k]
        marginal = multivariate_normal(mean=mean[i], cov=cov[i, i])
        log_h[:, k] = np.log(gmm.weights[k]) + np.atleast_1d(marginal.logpdf(x))
        experts[k] = mean[o] + np.linalg.solve(cov[i, i], (x - mean[i]).T).T @ cov[i, o]
    h = np.exp(log_h - logsumexp(log_h, axis=1)[:, None])
    return np.einsum("nk,knd->nd", h, experts)


def _check_gmr(imitation, gmm: Gmm, inputs: int, x: np.ndarray) -> None:
    got = returned_array(
        _untouched(imitation, "gmr", gmm, x.copy(), inputs),
        "gmr",
        (len(x), gmm.dim - inputs),
        finite=False,
    )
    want = _grader_gmr(gmm, x, inputs)
    error = np.abs(got - want).max(axis=1)
    worst = int(np.argmax(error))
    assert np.isfinite(got).all() and error[worst] <= 1e-8 * (1 + np.abs(want).max()), (
        f"gmr with {inputs} input dimensions: at x = {fmt(x[worst])} got {fmt(got[worst])}, "
        f"the conditional mean is {fmt(want[worst])}. Weigh each component's regression "
        "μ_y + Σ_yx Σ_xx⁻¹ (x − μ_x) by h_k(x) from the input block only, normalised to sum "
        "to 1 over k, with logarithms"
    )


def _component_regression(m: np.ndarray, c: np.ndarray, x: np.ndarray, inputs: int):
    """One Gaussian's conditional mean μ_y + Σ_yx Σ_xx⁻¹ (x − μ_x)."""
    i, o = slice(0, inputs), slice(inputs, len(m))
    return m[o] + (x - m[i]) @ np.linalg.solve(c[i, i], c[i, o])


def _two_far_components() -> Gmm:
    base = _mixture(3, k=1)
    mirrored = np.array([[-1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1, 0], [0, 0, 0, 1]])
    c = base.covariances[0]
    return Gmm(
        np.array([0.5, 0.5]),
        np.array([[-60.0, 0.0, 1.0, 2.0], [60.0, 0.0, -1.0, 2.0]]),
        np.array([c, mirrored @ c @ mirrored]),
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_gmr_regresses_each_component(imitation):
    """gmr: one component's regression, the nearest component's, and an even mix between two"""
    rng = np.random.default_rng(4)
    single = _mixture(1, k=1)
    x = np.vstack([single.sample(20, rng)[:, :2], rng.uniform(-200, 200, (5, 2))])
    got = returned_array(
        _untouched(imitation, "gmr", single, x.copy(), 2), "gmr", (len(x), 2), finite=False
    )
    want = _component_regression(single.means[0], single.covariances[0], x, 2)
    worst = int(np.argmax(np.abs(got - want).max(axis=1)))
    assert np.allclose(got, want, atol=1e-8, rtol=1e-10), (
        f"gmr with one component must be its linear regression μ_y + Σ_yx Σ_xx⁻¹ (x − μ_x): at "
        f"x = {fmt(x[worst])} got {fmt(got[worst])}, expected {fmt(want[worst])}"
    )
    pair = _two_far_components()
    near = np.array([[-58.0, 1.0], [61.0, -2.0]])
    got = returned_array(imitation.gmr(pair, near, 2), "gmr", (2, 2), finite=False)
    for row, k in ((0, 0), (1, 1)):
        want = _component_regression(pair.means[k], pair.covariances[k], near[row : row + 1], 2)
        assert np.isfinite(got[row]).all() and np.allclose(got[row], want[0], atol=1e-8), (
            f"gmr: at x = {fmt(near[row])}, next to component {k} and 120 away from the other, "
            f"the result must be component {k}'s regression {fmt(want[0])}; got {fmt(got[row])}. "
            "The weights h_k come from the input block only and are normalised to sum to 1 "
            "over k — with logarithms, or they underflow to 0/0 far from a component"
        )
    middle = np.array([[0.0, 0.5]])
    got = returned_array(imitation.gmr(pair, middle, 2), "gmr", (1, 2), finite=False)
    both = [
        _component_regression(m, c, middle, 2)[0]
        for m, c in zip(pair.means, pair.covariances, strict=True)
    ]
    want = 0.5 * (both[0] + both[1])
    assert np.allclose(got[0], want, atol=1e-8), (
        f"gmr: halfway between two mirrored components of equal weight each explains the input "
        f"equally (h = ½), so the result is the mean of their regressions, {fmt(want)}; got "
        f"{fmt(got[0])}"
    )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_gmr_is_the_conditional_mean(imitation):
    """gmr equals the conditional mean E[y | x] of a known mixture, near and far"""
    gmm = _mixture(1)
    rng = np.random.default_rng(4)
    near = gmm.sample(50, rng)[:, :2]
    far = rng.uniform(-200, 200, (10, 2))
    _check_gmr(imitation, gmm, 2, np.vstack([near, far]))


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_gmr_other_splits(imitation):
    """gmr with one input and with three"""
    gmm = _mixture(2)
    rng = np.random.default_rng(5)
    z = gmm.sample(40, rng)
    _check_gmr(imitation, gmm, 1, z[:, :1])
    _check_gmr(imitation, gmm, 3, z[:, :3])


# ------------------------------------------------------------ stability
def _rho(e: np.ndarray, rho0: float, kappa0: float) -> np.ndarray:
    return rho0 * (1 - np.exp(-kappa0 * np.sum(e * e, axis=1)))


@pytest.mark.points(3)
@pytest.mark.time_limit(10)
def test_lyapunov_correction_makes_v_descend(imitation):
    """lyapunov_correction: V̇ ≤ −ρ everywhere, and no change where V already falls"""
    rng = np.random.default_rng(8)
    P = np.array([[0.7, 0.2], [0.2, 0.3]])
    target = np.array([2.0, -1.0])
    x = target + rng.uniform(-60, 60, (300, 2))
    f = rng.uniform(-80, 80, (300, 2))
    u = _untouched(
        imitation, "lyapunov_correction", x.copy(), f.copy(), P.copy(), target.copy(), 100.0, 0.05
    )
    u = returned_array(u, "lyapunov_correction", (300, 2))
    e = x - target
    gradient = 2 * e @ P
    vdot = np.sum(gradient * u, axis=1)
    rho = _rho(e, 100.0, 0.05)
    worst = int(np.argmax(vdot + rho))
    assert vdot[worst] <= -rho[worst] + 1e-6 * (1 + rho[worst]), (
        f"lyapunov_correction: at x = {fmt(x[worst])} the corrected velocity {fmt(u[worst])} "
        f"gives V̇ = {vdot[worst]:.4g}, which must be ≤ −ρ(x) = {-rho[worst]:.4g}"
    )
    fine = np.sum(gradient * f, axis=1) + rho <= 0
    changed = np.flatnonzero(fine & (np.abs(u - f).max(axis=1) > 1e-9))
    assert changed.size == 0, (
        f"lyapunov_correction: at x = {fmt(x[changed[0]])} the velocity {fmt(f[changed[0]])} "
        f"already descends V fast enough, but it was changed to {fmt(u[changed[0]])}: correct "
        "only where ∇Vᵀf + ρ > 0"
    )
    bent = ~fine
    along = u[bent] - f[bent]
    cross = along[:, 0] * gradient[bent, 1] - along[:, 1] * gradient[bent, 0]
    assert np.allclose(cross, 0, atol=1e-6 * np.abs(along).max() * np.abs(gradient).max()), (
        "lyapunov_correction: the change must be along ∇V (the least change that makes V̇ = −ρ)"
    )
    assert np.allclose(vdot[bent], -rho[bent], rtol=1e-6, atol=1e-6), (
        "lyapunov_correction: where it corrects, the least change makes V̇ exactly −ρ"
    )
    at = imitation.lyapunov_correction(target[None], np.array([[3.0, 4.0]]), P, target)
    assert np.allclose(returned_array(at, "lyapunov_correction", (1, 2)), 0.0), (
        "lyapunov_correction: at the target itself the velocity must be zero"
    )


@functools.cache
def _grader_field(name: str):
    """A learned field that is not an exercise: ridge regression of the demonstrated velocities
    on 10 × 10 Gaussian radial basis functions over the shape's box, like GMR smooth near the
    data and wrong (spurious equilibria) away from it; and the fitted quadratic Lyapunov P."""
    shape = load_lasa(name).every(10)
    low, high = shape.bounds(0.2)
    grid = np.stack(
        np.meshgrid(*(np.linspace(a, b, 10) for a, b in zip(low, high, strict=True))), -1
    )
    width = float((high - low).max() / 9)
    learned = RadialBasisField.fit(shape.positions, shape.velocities, grid.reshape(-1, 2), width)
    P = fit_quadratic_lyapunov(shape.positions, shape.velocities, np.zeros(2))
    return learned, P


def _check_stable(imitation, name: str, starts: int, seed: int) -> None:
    learned, P = _grader_field(name)
    target = np.zeros(2)

    def field(starts: int) -> Command:
        """The stabilised field, run in the loop of a rollout (labkit.grading.loops)."""
        arguments = (Input(0), Input(0, learned), P, target, 100.0, 0.05)
        return Command(
            imitation.lyapunov_correction,
            "lyapunov_correction",
            (starts, 2),
            arguments,
            finite=False,
        )

    shape = load_lasa(name)
    low, high = shape.bounds(0.2)
    x0 = np.random.default_rng(seed).uniform(low, high, (starts, 2))
    # 500 RK4 steps of 50 ms: 25 s, longer than V(x₀)/ρ₀ from the farthest start (V falls by
    # about ρ₀ = 100 mm²/s there), so a correct correction reaches 1 mm from every start.
    # Measured: the reference from all 100 starts on Angle, CShape, Sine, Khamesh, Trapezoid,
    # Worm; a correction applied everywhere misses 3–6 % of them on Angle, Khamesh and Worm.
    result = closed_loop(convergence, field(starts), x0, target, dt=0.05, steps=500, radius=1.0)
    failed = np.flatnonzero(~result.converged)
    assert failed.size == 0, (
        f"your stabilised field on {name} (the grader's learned field corrected by your "
        f"lyapunov_correction) does not reach the target from {failed.size} of {starts} starts, "
        f"e.g. from {fmt(x0[failed[0]])}: {result.failure(int(failed[0]))}. The corrected "
        "velocity must make V̇ ≤ −ρ(x) and leave unchanged those that already do "
        "(test_lyapunov_correction_makes_v_descend)"
    )
    # Reproduction of the demonstrations from their own starts: mean swept error area per
    # demonstration, at most 400 mm². Measured on the grader's field: the reference 148 (Angle),
    # 102 (Sine), 80 (Trapezoid); a correction applied everywhere 1064, 841, 1023.
    areas = []
    for demo in shape.every(10).demos:
        dt = float(demo.t[1] - demo.t[0])
        path = closed_loop(integrate, field(1), demo.x[:1], dt, len(demo.t) - 1)[0]
        areas.append(swept_error_area(demo.x, path))
    assert np.mean(areas) <= 400.0, (
        f"your stabilised field on {name} converges but departs from the demonstrations: mean "
        f"swept error area {np.mean(areas):.0f} mm² (at most 400): correct the velocity only "
        "where ∇Vᵀf + ρ > 0, and only along ∇V"
    )


def _lyapunov_prerequisite(imitation) -> None:
    with prerequisite("lyapunov_correction", "test_lyapunov_correction_makes_v_descend"):
        P = np.eye(2) / 2
        out = imitation.lyapunov_correction(
            np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]]), P, np.zeros(2), 100.0, 0.05
        )
        out = returned_array(out, "lyapunov_correction", (1, 2))
        assert out[0] @ np.array([1.0, 0.0]) < 0, "it does not make V descend"


@pytest.mark.points(3)
@pytest.mark.time_limit(120)
def test_stable_field_converges_from_every_start(imitation):
    """the stabilised LASA field reaches the target from 100 random starts and follows the demos"""
    _lyapunov_prerequisite(imitation)
    _check_stable(imitation, "Angle", 100, 20)


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(120)
def test_stable_field_other_shapes(imitation):
    """the stabilised field on shapes the notebook does not show"""
    _lyapunov_prerequisite(imitation)
    _check_stable(imitation, "Sine", 100, 21)
    _check_stable(imitation, "Trapezoid", 100, 22)


# ------------------------------------------------------------ modulation
def _check_modulation(imitation, obstacle: Ellipse, reactivity: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    centre = np.asarray(obstacle.centre)
    angles = rng.uniform(0, 2 * np.pi, 40)
    radii = rng.uniform(1.05, 4.0, 40)
    local = np.column_stack([np.cos(angles), np.sin(angles)]) * obstacle.semi_axes * radii[:, None]
    x = local @ obstacle.rotation.T + centre
    f = rng.uniform(-30, 30, (40, 2))
    args = (x.copy(), f.copy(), obstacle) + (() if reactivity == 1.0 else (reactivity,))
    u = returned_array(_untouched(imitation, "modulate", *args), "modulate", (40, 2))
    n = obstacle.normal(x)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    e = np.column_stack([-n[:, 1], n[:, 0]])
    inverse = 1 / obstacle.gamma(x) ** (1 / reactivity)
    for label, basis, factor in (("normal", n, 1 - inverse), ("tangential", e, 1 + inverse)):
        # the coordinates in the (non-orthogonal in general, here orthonormal) basis [n e]
        got = np.sum(u * basis, axis=1)
        want = factor * np.sum(f * basis, axis=1)
        worst = int(np.argmax(np.abs(got - want)))
        assert abs(got[worst] - want[worst]) <= 1e-8 * (1 + abs(want[worst])), (
            f"modulate: at x = {fmt(x[worst])} (Γ = {obstacle.gamma(x)[worst]:.3f}) the "
            f"{label} part of the velocity is {got[worst]:.4g}, expected "
            f"{want[worst]:.4g} = {factor[worst]:.4f} × the original's; D = diag(1 − 1/Γ^(1/ρ), "
            "1 + 1/Γ^(1/ρ)) in the basis [n e]"
        )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_modulation_scales_normal_and_tangent(imitation):
    """modulate scales the normal part by 1 − 1/Γ and the tangential part by 1 + 1/Γ"""
    _check_modulation(imitation, Ellipse((10.0, 5.0), (6.0, 3.0)), 1.0, 0)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_modulation_rotated_and_reactive(imitation):
    """modulate around a rotated ellipse with a margin, reactivity 2"""
    _check_modulation(imitation, Ellipse((-4.0, 8.0), (5.0, 2.0), angle=0.7, margin=1.0), 2.0, 1)


@pytest.mark.points(3)
@pytest.mark.time_limit(60)
def test_modulated_field_avoids_and_converges(imitation):
    """a modulated stable field never enters the obstacle and still reaches the target"""
    obstacle = Ellipse((-20.0, 2.0), (6.0, 4.0), angle=0.3)
    with prerequisite("modulate", "test_modulation_scales_normal_and_tangent"):
        _check_modulation(imitation, obstacle, 1.0, 2)

    # ẋ = −x modulated, run in the loop of the rollouts (labkit.grading.loops)
    arguments = (Input(0), Input(0, np.negative), obstacle)
    field = Command(imitation.modulate, "modulate", (30, 2), arguments, finite=False)
    rng = np.random.default_rng(9)
    x0 = rng.uniform([-50.0, -15.0], [-32.0, 15.0], (30, 2))
    # RK4 steps of 20 ms on ẋ = −x (time constant 1 s); measured with the reference: the
    # closest approach is Γ = 1.0004, and all 30 starts end within 0.1 mm of the target.
    result = closed_loop(convergence, field, x0, np.zeros(2), dt=0.02, steps=600, radius=0.5)
    gamma = np.array([obstacle.gamma(p) for p in result.paths])
    inside = np.argwhere(gamma < 1.0 - 1e-3)
    assert inside.size == 0, (
        f"modulate: the rollout from {fmt(x0[inside[0, 0]])} enters the obstacle after "
        f"{inside[0, 1]} steps (Γ = {gamma[tuple(inside[0])]:.3f} < 1)"
    )
    failed = np.flatnonzero(~result.converged)
    assert failed.size == 0, (
        f"modulate: the modulated field does not reach the target from {fmt(x0[failed[0]])}: "
        f"{result.failure(int(failed[0]))}"
    )


# ------------------------------------------------------- behaviour cloning and DAgger
@functools.cache
def _reaching_task() -> ReachingTask:
    return ReachingTask()


@functools.cache
def _expert_data(episodes: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    return expert_dataset(_reaching_task(), episodes, np.random.default_rng(seed))


def _ridge(phi: np.ndarray, y: np.ndarray, ridge: float) -> np.ndarray:
    """The grader's ridge weights, by least squares on the augmented system
    [Φ; √(λn) I] W ≈ [Y; 0] (not the normal equations the exercise writes)."""
    n, size = phi.shape
    a = np.vstack([phi, np.sqrt(ridge * n) * np.eye(size)])
    b = np.vstack([y, np.zeros((size, y.shape[1]))])
    return np.linalg.lstsq(a, b, rcond=None)[0]


def _returned_policy(value, function: str) -> FeaturePolicy:
    assert isinstance(value, FeaturePolicy), (
        f"{function} must return a labkit.imitation.FeaturePolicy(features, weights), "
        f"got {type(value).__name__}"
    )
    return value


def _check_fit_policy(imitation, x, y, where: str, **options) -> FeaturePolicy:
    ridge = options.get("ridge", 1e-3)
    count, bandwidth = options.get("features", 300), options.get("bandwidth", 3.0)
    seed = options.get("seed", 0)
    policy = _returned_policy(
        _untouched(imitation, "fit_policy", x.copy(), y.copy(), **options), "fit_policy"
    )
    features = FourierFeatures.fit(x, count, bandwidth, seed)
    same = (
        policy.features.frequencies.shape == features.frequencies.shape
        and np.allclose(policy.features.frequencies, features.frequencies)
        and np.allclose(policy.features.mean, features.mean)
        and np.allclose(policy.features.scale, features.scale)
    )
    assert same, (
        f"fit_policy {where}: the policy's features are not FourierFeatures.fit(observations, "
        f"{count}, {bandwidth}, {seed}) — fit the features to the observations with the "
        "arguments given (the count, bandwidth and seed), so that the grader can rebuild them"
    )
    phi = features(x)
    want = _ridge(phi, y, ridge)
    got = np.asarray(policy.weights)
    assert got.shape == want.shape, (
        f"fit_policy {where}: the weights have shape {got.shape}; one row per feature and one "
        f"column per action is {want.shape}"
    )
    scale = np.abs(want).max()
    if not np.allclose(got, want, rtol=1e-5, atol=1e-7 * scale):
        hints = []
        # compared by their fitted values ΦW: without a ridge the weights are not unique when
        # Φ is rank-deficient (the expert data), but the fitted values are
        fitted = phi @ got

        def fits_like(weights) -> bool:
            other = phi @ weights
            return np.allclose(fitted, other, atol=1e-4 * (np.abs(other).max() + 1e-12))

        if fits_like(np.linalg.lstsq(phi, y, rcond=None)[0]):
            hints.append("they are the least-squares weights without the ridge term")
        elif fits_like(_ridge(phi, y, ridge / len(x))):
            hints.append(
                "they are the ridge weights for λ I; the penalty here is λ n ‖W‖², so the "
                "normal equations carry λ n I, n the number of samples"
            )
        raise AssertionError(
            f"fit_policy {where}: the weights are not the ridge solution "
            f"argmin ‖ΦW − A‖² + λn‖W‖² (largest difference "
            f"{np.abs(got - want).max():.3g}, weights up to {scale:.3g})"
            + (f": {hints[0]}" if hints else "; revisit the regularised normal equations")
        )
    return policy


@pytest.mark.points(3)
@pytest.mark.time_limit(20)
def test_fit_policy_is_ridge_regression_on_the_features(imitation):
    """fit_policy returns the ridge regression of the actions on the Fourier features"""
    rng = np.random.default_rng(21)
    x = rng.normal(size=(200, 5)) * [1.0, 2.0, 0.5, 3.0, 1.0] + [0.0, 1.0, -2.0, 0.0, 5.0]
    y = np.column_stack([np.sin(x[:, 0] + x[:, 1]), x[:, 2] * x[:, 3], np.cos(x[:, 4])])
    _check_fit_policy(imitation, x, y, "on made-up data (200 × 5 → 3)")
    _check_fit_policy(
        imitation,
        x,
        y,
        "with ridge=0.1, features=40, bandwidth=1.5, seed=3",
        ridge=0.1,
        features=40,
        bandwidth=1.5,
        seed=3,
    )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(30)
def test_fit_policy_clones_the_expert(imitation):
    """fit_policy on the expert's reaching data fits the expert's actions"""
    x, y = _expert_data(10, 0)
    policy = _check_fit_policy(imitation, x, y, "on 10 expert episodes of the reaching task")
    # the reference fits the training actions to 0.038 rad/s RMS (measured), against a
    # 0.45 rad/s spread of the actions about their mean
    error = float(np.sqrt(np.mean(np.sum((policy(x) - y) ** 2, axis=1))))
    assert error < 0.2, (
        f"fit_policy: on its own training data the policy misses the expert's actions by "
        f"{error:.3f} rad/s RMS"
    )


def _call_dagger(imitation, rounds: int, episodes: int, seed: int, demos: int = 10) -> DaggerRun:
    x, y = _expert_data(demos, seed)
    run = _untouched(
        imitation,
        "dagger",
        _reaching_task(),
        x.copy(),
        y.copy(),
        rounds,
        episodes,
        np.random.default_rng(seed + 100),
    )
    assert isinstance(run, DaggerRun), (
        f"dagger must return a labkit.imitation.dagger.DaggerRun, got {type(run).__name__}"
    )
    return run


def _round_of(row: int, sizes: tuple[int, ...]) -> int:
    return int(np.searchsorted(np.asarray(sizes), row, side="right"))


def _grader_fit_policy(observations, actions, ridge=1e-3, features=300, bandwidth=3.0, seed=0):
    """The grader's behaviour cloning: the features fitted as the docstring says, the ridge
    weights by least squares on the augmented system (:func:`_ridge`)."""
    x, y = np.asarray(observations, dtype=float), np.asarray(actions, dtype=float)
    feature_map = FourierFeatures.fit(x, features, bandwidth, seed)
    return FeaturePolicy(feature_map, _ridge(feature_map(x), y, ridge))


def _graded_fit_policy(imitation):
    """DAgger graded with the grader's fit_policy where the submission's fails its check."""
    checks = {
        "fit_policy": lambda m: _check_fit_policy(m, *_expert_data(2, 5), "on 2 expert episodes")
    }
    return graded_with(imitation, checks, fit_policy=_grader_fit_policy)


def _check_dagger_data(imitation, rounds: int, episodes: int, seed: int) -> None:
    with _graded_fit_policy(imitation):
        task = _reaching_task()
        horizon = task.horizon
        x0, y0 = _expert_data(10, seed)
        run = _call_dagger(imitation, rounds, episodes, seed)
        where = f"dagger (rounds={rounds}, episodes={episodes})"
        n0 = len(x0)
        want = tuple(n0 + i * episodes * horizon for i in range(rounds + 1))
        assert len(run.policies) == rounds + 1, (
            f"{where}: {len(run.policies)} policies; one fitted to the expert's data and one per "
            f"round makes {rounds + 1}"
        )
        assert run.sizes == want, (
            f"{where}: data set sizes {list(run.sizes)}; starting from the expert's {n0} rows and "
            f"adding every state of {episodes} episodes of {horizon} steps per round gives "
            f"{list(want)}"
        )
        assert np.array_equal(run.observations[:n0], x0) and np.array_equal(run.actions[:n0], y0), (
            f"{where}: the first {n0} rows are not the expert's data it was given: DAgger "
            "aggregates, the expert's demonstrations stay in the data set"
        )
        # every label is the expert's action at its state
        for row in range(n0, len(run.observations)):
            q, goal = task.decode(run.observations[row])
            label = task.expert(q, goal)
            if not np.allclose(run.actions[row], label, atol=1e-9):
                r = _round_of(row, run.sizes)
                step = (row - n0) % horizon
                raise AssertionError(
                    f"{where}: the label of round {r}'s row {row} (step {step} of its episode) is "
                    f"{fmt(run.actions[row])}, the expert's action at that state is {fmt(label)}. "
                    "DAgger labels every state the learner visited with what the expert would have "
                    "done there (Rollout.expert_actions), not with what the learner did"
                )
        # every round's states were visited by the policy before it
        lower, upper, limit = task.lower, task.upper, task.velocity_limits
        for start in range(n0, len(run.observations), horizon):
            r = _round_of(start, run.sizes)
            policy = run.policies[r - 1]
            chunk = run.observations[start : start + horizon]
            for t in range(horizon - 1):
                q = chunk[t, :7]
                moved = np.clip(
                    q + np.clip(policy(chunk[t]), -limit, limit) * task.dt, lower, upper
                )
                if np.allclose(chunk[t + 1, :7], moved, atol=1e-9):
                    continue
                expert = np.clip(q + run.actions[start + t] * task.dt, lower, upper)
                why = (
                    "they follow the expert's actions: rolling the expert out is behaviour "
                    "cloning with more demonstrations, DAgger rolls out the learner"
                    if np.allclose(chunk[t + 1, :7], expert, atol=1e-9)
                    else "DAgger rolls out the latest policy (policies[-1] before the round's "
                    "fit), one rollout() per episode, and keeps each episode's states in order"
                )
                raise AssertionError(
                    f"{where}: the states of round {r} (rows {start}–{start + horizon - 1}) were not "
                    f"visited by the policy fitted before that round (step {t} to {t + 1}): {why}"
                )
        # every policy is the ridge fit of the data so far
        for i, (policy, size) in enumerate(zip(run.policies, run.sizes, strict=True)):
            x, y = run.observations[:size], run.actions[:size]
            features = FourierFeatures.fit(x)
            fitted = _ridge(features(x), y, 1e-3)
            ok = policy.weights.shape == fitted.shape and np.allclose(
                policy(x[:: max(1, size // 200)]),
                features(x[:: max(1, size // 200)]) @ fitted,
                atol=1e-6,
            )
            assert ok, f"{where}: policies[{i}] is not fit_policy of the first {size} rows" + (
                " (the expert's data alone: behaviour cloning)"
                if i == 0
                else f" (the expert's data and rounds 1–{i}): each round fits the next policy "
                "to all the data aggregated so far, not to the round's new states alone"
            )


@pytest.mark.points(3)
@pytest.mark.time_limit(60)
def test_dagger_labels_the_learners_states(imitation):
    """dagger aggregates the learner's own states, labelled by the expert, and refits"""
    _check_dagger_data(imitation, rounds=2, episodes=3, seed=0)
    _check_dagger_repeatable(imitation)


def _check_dagger_repeatable(imitation) -> None:
    first = _call_dagger(imitation, 1, 2, 3)
    again = _call_dagger(imitation, 1, 2, 3)
    assert np.array_equal(first.observations, again.observations), (
        "dagger: two runs with the same rng seed visited different states — draw every "
        "random number (the episodes' starts and goals) from the rng given, not from "
        "np.random or a new default_rng()"
    )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(60)
def test_dagger_data_other_sizes(imitation):
    """dagger with 3 rounds of 1 episode"""
    _check_dagger_data(imitation, rounds=3, episodes=1, seed=6)


# DAgger after 5 rounds of 5 episodes from 10 expert episodes (as the tests call it), success
# over 40 test episodes, seeds 0-9, the reference: 0.83 1.00 0.95 0.90 0.93 0.80 0.95 0.78 0.98
# 0.95 (min 0.775, seed 7; seed 0 0.825); its π₀, behaviour cloning: 0.15-0.68, never closer
# than 0.28 below DAgger (seed 2: 0.68 against 0.95). Wrong answers:
# labels with the learner's own actions 0.13-0.43; each policy fitted to its round's states
# alone 0.00 (rolling out π₀ every round, 0.58-0.95, or the expert, 0.78-1.00, fail the data
# test instead). A correct dagger draws the same episodes from the same seed, so these
# numbers are what any correct submission gets, up to rounding in the ridge solve.
_DAGGER_SUCCESS = 0.7


def _check_dagger_succeeds(imitation, seed: int) -> None:
    with _graded_fit_policy(imitation):
        with prerequisite("dagger", "test_dagger_labels_the_learners_states"):
            _check_dagger_data(
                imitation, rounds=2, episodes=1, seed=seed
            )  # 2: a stale policy shows
            _check_dagger_repeatable(imitation)  # else its success would change from run to run
        task = _reaching_task()
        run = _call_dagger(imitation, 5, 5, seed)
        bc = evaluate(task, run.policies[0], 40, np.random.default_rng(1000 + seed))
        result = evaluate(task, run.policy, 40, np.random.default_rng(1000 + seed))
        assert result.success_rate >= _DAGGER_SUCCESS, (
            f"dagger (5 rounds of 5 episodes, seed {seed}): the last policy reaches the goal in "
            f"{result.success_rate:.0%} of 40 test episodes ({result}), behaviour cloning in "
            f"{bc.success_rate:.0%}; DAgger should reach at least {_DAGGER_SUCCESS:.0%}. Check "
            "that every round rolls out the newest policy and labels its states with the expert"
        )
        # DAgger's margin over its own π₀, seeds 0-9 (the reference): at least 0.28 (seed 2)
        assert result.success_rate > bc.success_rate, (
            f"dagger (5 rounds of 5 episodes, seed {seed}): the last policy reaches the goal in "
            f"{result.success_rate:.0%} of 40 test episodes, no more often than behaviour cloning "
            f"(policies[0], {bc.success_rate:.0%}): the rounds should add the states where the "
            "clone goes wrong, labelled by the expert"
        )


@pytest.mark.points(3)
@pytest.mark.time_limit(90)
def test_dagger_beats_behaviour_cloning(imitation):
    """after 5 rounds DAgger's policy reaches the goal in most test episodes"""
    _check_dagger_succeeds(imitation, 0)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(90)
def test_dagger_other_seed(imitation):
    """DAgger from other expert data"""
    _check_dagger_succeeds(imitation, 7)


# ------------------------------------------------------------ the correspondence problem
@functools.cache
def _arm():
    return labkit.load_arm("table")


def _grader_minimum(arm, target, posture, weight, q0) -> tuple[np.ndarray, float]:
    """The grader's own minimum of c(q) = ‖x(q) − x*‖² + w‖q − θ*‖² within the joint limits,
    from ``q0``, to tight tolerances: scipy's dogbox method (a box trust region, not the
    reflective one the exercise's least_squares uses by default)."""
    root = np.sqrt(weight)

    def stacked(q):
        return np.r_[arm.fk(q)[0] - target, root * (q - posture)]

    def derivative(q):
        return np.r_[arm.jacobian(q)[:3], root * np.eye(7)]

    start = np.clip(q0, arm.lower, arm.upper)
    found = least_squares(
        stacked,
        start,
        jac=derivative,
        bounds=(arm.lower, arm.upper),
        method="dogbox",
        ftol=1e-15,
        xtol=1e-15,
        gtol=1e-15,
        max_nfev=500,
    )
    return found.x, float(2.0 * found.cost)


def _check_closest(imitation, target, where: str, posture=None, weight=None) -> np.ndarray:
    arm = _arm()
    target = np.asarray(target, dtype=float)
    options = {}
    if posture is not None:
        options["posture"] = np.array(posture, dtype=float)
    if weight is not None:
        options["posture_weight"] = weight
    reference = arm.home if posture is None else np.asarray(posture, dtype=float)
    w = 1e-5 if weight is None else weight
    q = returned_array(
        _untouched(imitation, "closest_configuration", arm, target.copy(), **options),
        "closest_configuration",
        (7,),
    )
    outside = np.flatnonzero((q < arm.lower - 1e-9) | (q > arm.upper + 1e-9))
    assert outside.size == 0, (
        f"closest_configuration {where}: joint {outside[0] + 1} is {q[outside[0]]:.4f} rad, "
        f"outside its limits [{arm.lower[outside[0]]:.4f}, {arm.upper[outside[0]]:.4f}]"
    )

    def cost(q):
        x = arm.fk(q)[0] - target
        return float(x @ x + w * np.sum((q - reference) ** 2))

    mine = cost(q)
    better, best = _grader_minimum(arm, target, reference, w, q)
    error = float(np.linalg.norm(arm.fk(q)[0] - target))
    # relative gap to the grader's minimum from the answer: the reference's at most 1.4e-8 on
    # the five graded targets; without the posture term 5.8e-3 to 0.69 where the target is in
    # reach, solved without the limits and clipped 1.0 where a limit is active (measured)
    assert mine - best <= 1e-4 * mine + 1e-12, (
        f"closest_configuration {where}: the grader, minimising the same metric from your "
        f"configuration, found a lower cost within the limits ({best:.4g} against your "
        f"{mine:.4g}; your hand is {1000 * error:.1f} mm from the target, the grader's "
        f"{1000 * np.linalg.norm(arm.fk(better)[0] - target):.1f} mm). Check that the posture "
        "term (with √w in the residual) is in what you minimise and that the joint limits are "
        "bounds of the solver, not a clip of its answer"
    )
    return q


@pytest.mark.points(2)
@pytest.mark.time_limit(30)
def test_closest_configuration_reaches_what_it_can(imitation):
    """closest_configuration reaches a target in front and one behind the robot"""
    arm = _arm()
    for target, where in (((0.5, 0.1, 0.4), "in front"), ((-0.6, 0.0, 0.4), "behind the robot")):
        q = _check_closest(imitation, target, f"for a target {where} {list(target)}")
        error = float(np.linalg.norm(arm.fk(q)[0] - np.array(target)))
        # the reference reaches both within 0.03 mm. Solved without the limits, the one behind
        # bends joints 2 and 6 past their limits (backwards over the base), and that answer
        # clipped to the limits ends 238 mm away (measured)
        assert error < 1e-3, (
            f"closest_configuration: the target {where} {list(target)} is within reach, and "
            f"your hand ends {1000 * error:.1f} mm from it"
        )


@pytest.mark.points(2)
@pytest.mark.time_limit(30)
def test_closest_configuration_out_of_reach(imitation):
    """out of reach, closest_configuration is the closest compromise"""
    arm = _arm()
    target = np.array([1.5, 0.0, 0.5])
    q = _check_closest(imitation, target, "for a target out of reach (1.5, 0, 0.5)")
    error = float(np.linalg.norm(arm.fk(q)[0] - target))
    _, best = _grader_minimum(arm, target, arm.home, 1e-5, arm.home)
    # the reference ends 561.9 mm away, as the grader's own minimum from home
    assert error <= np.sqrt(best) + 1e-3, (
        f"closest_configuration: out of reach, your hand ends {1000 * error:.1f} mm from the "
        f"target; the arm stretched towards it comes within {1000 * np.sqrt(best):.1f} mm"
    )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(30)
def test_closest_configuration_with_a_posture(imitation):
    """closest_configuration with a posture reference and another weight"""
    arm = _arm()
    posture = np.clip(
        arm.home + np.array([0.5, -0.3, 0.4, 0.3, -0.5, 0.2, 0.6]), arm.lower, arm.upper
    )
    for target in ((0.3, -0.5, 0.2), (-0.3, -0.1, 0.1)):
        _check_closest(
            imitation,
            target,
            f"for {list(target)} with a posture reference",
            posture=posture,
            weight=1e-4,
        )
