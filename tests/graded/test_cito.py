"""Graded tests of the CITO topic, part 1: the single-rigid-body dynamics and its time step.

The grader has its own dynamics (explicit sums and an inverse inertia, written apart from the
exercise), MuJoCo's free body with the same mass and inertia (labkit.cito.free_body_acceleration:
its acceleration under the same forces at the same instant), and CasADi to evaluate the
student's function on symbols. A test that needs another exercise checks that one first.
"""

from __future__ import annotations

import functools

import casadi
import numpy as np
import pytest

import labkit
from labkit.cito import SrbModel, algebra, euler_rates, free_body_acceleration, rotation
from labkit.grading.checks import fmt, prerequisite, returned_array

# Time limits are about 10x what the reference needs in the student worker on 2 shared cores,
# at least 10 s.


@pytest.fixture
def cito():
    """The implementation being graded (``LABKIT_SUBMISSION``)."""
    return labkit.exercise("cito")


@functools.cache
def _model() -> SrbModel:
    return SrbModel.from_quadruped()


def _random_state(rng: np.random.Generator, model: SrbModel) -> tuple[np.ndarray, np.ndarray]:
    """A state near a stand (tilted, moving, feet near their stand places) and an input."""
    c = np.array([0.0, 0.0, 0.5]) + rng.normal(scale=0.05, size=3)
    theta = rng.normal(scale=0.3, size=3)
    feet = c + model.feet @ rotation(theta).T + rng.normal(scale=0.03, size=(4, 3))
    x = np.concatenate(
        [
            c,
            theta,
            rng.normal(scale=0.5, size=3),
            rng.normal(scale=1.0, size=3),
            feet.ravel(),
            rng.normal(scale=0.3, size=12),
        ]
    )
    forces = rng.uniform([-40, -40, 0], [40, 40, 250], size=(4, 3))
    return x, np.concatenate([forces.ravel(), rng.normal(scale=2.0, size=12)])


def _grader_rates(model: SrbModel, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    c, theta, c_dot, omega, feet, feet_dot = np.split(x, [3, 6, 9, 12, 24])
    feet, forces = feet.reshape(4, 3), u[0:12].reshape(4, 3)
    r = rotation(theta)
    inertia = r @ model.inertia @ r.T
    torque = sum(np.cross(feet[i] - c, forces[i]) for i in range(4))
    omega_dot = np.linalg.inv(inertia) @ (torque - np.cross(omega, inertia @ omega))
    c_ddot = forces.sum(axis=0) / model.mass + model.gravity
    return np.concatenate(
        [c_dot, euler_rates(theta) @ omega, c_ddot, omega_dot, x[24:36], u[12:24]]
    )


_BLOCKS = (
    ("ċ (the CoM velocity)", slice(0, 3)),
    ("θ̇ = T(θ) ω", slice(3, 6)),
    ("c̈ = Σ f_i / m + g", slice(6, 9)),
    ("ω̇ = I_W⁻¹(Σ (r_i − c) × f_i − ω × I_W ω)", slice(9, 12)),
    ("ṙ (the feet's velocities)", slice(12, 24)),
    ("r̈ (the feet's accelerations, the input)", slice(24, 36)),
)


def _diagnose(model, x, u, got, want) -> str:
    """Which term is wrong, and the typical reason."""
    for name, block in _BLOCKS:
        if np.allclose(got[block], want[block], rtol=1e-7, atol=1e-9):
            continue
        hint = ""
        if block == slice(9, 12):
            c, feet = x[0:3], x[12:24].reshape(4, 3)
            forces = u[0:12].reshape(4, 3)
            r = rotation(x[3:6])
            inertia = r @ model.inertia @ r.T
            moment = sum(np.cross(feet[i] - c, forces[i]) for i in range(4))
            gyroscopic = np.cross(x[9:12], inertia @ x[9:12])
            slipped = np.linalg.solve(inertia, -moment - gyroscopic)
            no_gyro = np.linalg.solve(inertia, moment)
            body = np.linalg.solve(model.inertia, moment - gyroscopic)
            if np.allclose(got[block], slipped, rtol=1e-6, atol=1e-9):
                hint = (
                    ": that is the torque f_i × (r_i − c), the lecture slide's sign slip; the "
                    "moment of a force f at the arm r − c is (r − c) × f"
                )
            elif np.allclose(got[block], no_gyro, rtol=1e-6, atol=1e-9):
                hint = ": the gyroscopic term −ω × I_W ω is missing"
            elif np.allclose(got[block], body, rtol=1e-6, atol=1e-9):
                hint = ": the inertia must be turned into world axes, I_W = R I_B Rᵀ"
        elif block == slice(6, 9):
            if np.allclose(got[block], want[block] - model.gravity, rtol=1e-7, atol=1e-9):
                hint = ": gravity g is missing"
        elif block == slice(3, 6):
            if np.allclose(got[block], x[9:12], rtol=1e-7, atol=1e-9):
                hint = ": θ̇ is not ω — the Euler angles change as T(θ) ω (labkit.cito.euler_rates)"
        return f"the term {name} is {fmt(got[block])}, the grader's is {fmt(want[block])}{hint}"
    return "the rates differ"


def _check_dynamics(cito, seed: int, count: int = 4) -> None:
    model = _model()
    rng = np.random.default_rng(seed)
    for k in range(count):
        x, u = _random_state(rng, model)
        got = returned_array(cito.srb_dynamics(model, x, u), "srb_dynamics", (36,))
        want = _grader_rates(model, x, u)
        if not np.allclose(got, want, rtol=1e-7, atol=1e-9):
            raise AssertionError(
                f"srb_dynamics at the grader's state {k} (seed {seed}): "
                + _diagnose(model, x, u, got, want)
            )


@pytest.mark.points(3)
@pytest.mark.time_limit(10)
def test_srb_dynamics(cito):
    """srb_dynamics is the single rigid body's ẋ = f(x, u)"""
    _check_dynamics(cito, 0)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_srb_dynamics_other_states(cito):
    """srb_dynamics at other states, tilted further"""
    _check_dynamics(cito, 1, count=6)


@pytest.mark.points(2)
@pytest.mark.time_limit(20)
def test_srb_dynamics_matches_mujocos_free_body(cito):
    """the accelerations are those MuJoCo's free body gets from the same forces"""
    model = _model()
    rng = np.random.default_rng(2)
    x, u = _random_state(rng, model)
    x[24:36] = 0.0
    u[12:24] = 0.0
    state = x[:12]
    forces, feet = u[:12].reshape(4, 3), x[12:24].reshape(4, 3)
    # one RK4 step of 1 µs: the difference quotient is MuJoCo's acceleration to ~1e-5 relative
    engine = free_body_acceleration(model, state, forces, feet)
    got = returned_array(cito.srb_dynamics(model, x, u), "srb_dynamics", (36,))
    for name, block in (("c̈", slice(6, 9)), ("ω̇", slice(9, 12))):
        assert np.allclose(got[block], engine[block], rtol=1e-3, atol=1e-3), (
            f"srb_dynamics: MuJoCo's free body with the same mass and inertia, pushed by the "
            f"same four forces at the same feet, has {name} = {fmt(engine[block])}; yours is "
            f"{fmt(got[block])}"
        )


@pytest.mark.points(2)
@pytest.mark.time_limit(30)
def test_srb_dynamics_on_casadi_symbols(cito):
    """srb_dynamics builds a CasADi expression with the same values"""
    with prerequisite("srb_dynamics", "test_srb_dynamics"):
        _check_dynamics(cito, 0, count=1)
    model = _model()
    xs, us = casadi.SX.sym("x", 36), casadi.SX.sym("u", 24)
    try:
        expression = cito.srb_dynamics(model, xs, us)
    except Exception as error:  # noqa: BLE001 (any failure on symbols is the feedback)
        raise AssertionError(
            f"srb_dynamics on CasADi symbols raised {type(error).__name__}: {error}. Build it "
            "from slices of x and u and labkit.cito.algebra (cross, solve, dot, concat): "
            "np.cross, np.linalg.solve and np.concatenate do not take symbols"
        ) from None
    assert isinstance(expression, casadi.SX) and expression.shape == (36, 1), (
        f"srb_dynamics on CasADi symbols must give a (36, 1) SX expression, got "
        f"{type(expression).__name__} {getattr(expression, 'shape', '')}"
    )
    x, u = _random_state(np.random.default_rng(3), model)
    got = algebra.evaluate(expression, {"x": x, "u": u})
    assert np.allclose(got, _grader_rates(model, x, u), rtol=1e-7, atol=1e-9), (
        "srb_dynamics: on CasADi symbols the expression evaluates to other numbers than the "
        "grader's dynamics"
    )


def _grader_step(model, x, u, dt):
    """Velocities (entries 6-11 and 24-35) first, then the positions with them."""
    rates = _grader_rates(model, x, u)
    velocities = np.r_[6:12, 24:36]
    new = x.copy()
    new[velocities] += dt * rates[velocities]
    new[0:3] += dt * new[6:9]
    new[3:6] += dt * euler_rates(x[3:6]) @ new[9:12]
    new[12:24] += dt * new[24:36]
    return new


def _check_step(cito, seed: int, dt: float) -> None:
    with prerequisite("srb_dynamics", "test_srb_dynamics"):
        _check_dynamics(cito, 0, count=1)
    model = _model()
    x, u = _random_state(np.random.default_rng(seed), model)
    got = returned_array(cito.srb_step(model, x, u, dt), "srb_step", (36,))
    want = _grader_step(model, x, u, dt)
    if np.allclose(got, want, rtol=1e-9, atol=1e-12):
        return
    rates = _grader_rates(model, x, u)
    explicit = x + dt * rates
    hint = (
        "that is explicit Euler (positions from the old velocities); semi-implicit Euler moves "
        "the positions with the new velocities"
        if np.allclose(got, explicit, rtol=1e-9, atol=1e-12)
        else "v⁺ = v + dt v̇ first, then c⁺ = c + dt ċ⁺, θ⁺ = θ + dt T(θ) ω⁺, r⁺ = r + dt ṙ⁺"
    )
    worst = int(np.argmax(np.abs(got - want)))
    raise AssertionError(
        f"srb_step (dt = {dt}): entry {worst} of the next state is {got[worst]:.6g}, expected "
        f"{want[worst]:.6g}: {hint}"
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_srb_step(cito):
    """srb_step is one semi-implicit Euler step"""
    _check_step(cito, 4, 0.05)


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_srb_step_other_step(cito):
    """srb_step with another dt and state"""
    _check_step(cito, 5, 0.02)
