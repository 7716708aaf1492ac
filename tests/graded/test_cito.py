"""Graded tests of the CITO topic: the single-rigid-body dynamics and its time step (part 1),
the contact physics and the plans the optimiser finds with them (part 2).

The grader has its own dynamics (explicit sums and an inverse inertia, written apart from the
exercise), MuJoCo's free body with the same mass and inertia (labkit.cito.free_body_acceleration:
its acceleration under the same forces at the same instant), and CasADi to evaluate the
student's function on symbols. For part 2 it has its own contact terms (vectorised numpy), and
on every plan labkit.cito.discover / refine return with the student's functions it recomputes
each constraint (labkit.cito.check_plan) with its own integrator. A test that needs another
exercise checks that one first.

The grader keeps a copy of every array it passes and compares the argument with it after
the call (``_untouched``): a function that writes into its input is told "changed its
argument … in place", and the expectations come from the grader's own data.
"""

from __future__ import annotations

import functools

import casadi
import numpy as np
import pytest

import labkit
from labkit.cito import (
    BigM,
    SrbModel,
    algebra,
    check_plan,
    discover,
    euler_rates,
    free_body_acceleration,
    refine,
    rotation,
    walk,
)
from labkit.grading.checks import fmt, graded_with, prerequisite, returned_array, untouched

# Time limits are about 10x what the reference needs in the student worker on 2 shared cores,
# at least 10 s.


@pytest.fixture
def cito():
    """The implementation being graded (``LABKIT_SUBMISSION``)."""
    return labkit.exercise("cito")


def _untouched(module, name: str, *args, **kwargs):
    """``module.<name>(*args, **kwargs)``, failing when it writes into an array argument."""
    return untouched(module, "cito", name, *args, **kwargs)


def _symbol_trouble(name: str, error: Exception, otherwise: str) -> str:
    """The feedback for ``name`` raising ``error`` on CasADi symbols: a Python comparison
    (built-in max or min, an if) is named as such, anything else gets ``otherwise``."""
    text = str(error).strip().rstrip(".")
    if "truth value" in text:
        return (
            f"{name} on CasADi symbols raised {type(error).__name__}: {text}. A comparison in "
            "Python — the built-in max or min, or an if on a value — needs to know whether a "
            "symbol is larger than a number, and a symbol has no value yet: keep the term "
            "free of comparisons (the optimiser's own bounds keep the forces and gaps where "
            "they belong), or compare inside the expression with casadi.fmax / casadi.fmin"
        )
    return f"{name} on CasADi symbols raised {type(error).__name__}: {text}. {otherwise}"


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
        want = _grader_rates(model, x, u)
        got = returned_array(
            _untouched(cito, "srb_dynamics", model, x.copy(), u.copy()), "srb_dynamics", (36,)
        )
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
    got = returned_array(
        _untouched(cito, "srb_dynamics", model, x.copy(), u.copy()), "srb_dynamics", (36,)
    )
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
    _check_dynamics_on_symbols(cito)


def _check_dynamics_on_symbols(cito) -> None:
    model = _model()
    xs, us = casadi.SX.sym("x", 36), casadi.SX.sym("u", 24)
    try:
        expression = cito.srb_dynamics(model, xs, us)
    except Exception as error:  # noqa: BLE001 (any failure on symbols is the feedback)
        raise AssertionError(
            _symbol_trouble(
                "srb_dynamics",
                error,
                "Build it from slices of x and u and labkit.cito.algebra (cross, solve, dot, "
                "concat): np.cross, np.linalg.solve and np.concatenate do not take symbols",
            )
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


def _graded_step(cito):
    """srb_step graded with the grader's srb_dynamics where the submission's fails its check:
    a wrong dynamics costs its own tests, not the integrator's."""
    checks = {"srb_dynamics": lambda cito: _check_dynamics(cito, 0, count=1)}
    return graded_with(cito, checks, srb_dynamics=_grader_rates)


def _check_step(cito, seed: int, dt: float) -> None:
    with _graded_step(cito):
        model = _model()
        x, u = _random_state(np.random.default_rng(seed), model)
        got = returned_array(
            _untouched(cito, "srb_step", model, x.copy(), u.copy(), dt), "srb_step", (36,)
        )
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


# ---------------------------------------------------------------------------------------------
# Part 2: the contact physics (one knot) and the plans the optimiser finds with it

_BIG_M = BigM(force=600.0, gap=0.25, speed=3.0)


def _random_knot(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x_next (36,), u (24,) and gaps (4,): forces with both signs of the tangential parts,
    feet moving in all three directions."""
    model = _model()
    x, u = _random_state(rng, model)
    u[0:12] = rng.uniform([-150, -150, 0], [150, 150, 300], size=(4, 3)).ravel()
    gaps = rng.uniform(0.0, 0.1, size=4)
    return x, u, gaps


def _grader_invariant(x_next, u, gaps, weight=None, speed=None, gap=None) -> float:
    normal = np.asarray(u)[0:12].reshape(4, 3)[:, 2] if weight is None else weight
    velocity = np.asarray(x_next)[24:36].reshape(4, 3)[:, 0:2] if speed is None else speed
    gap = np.asarray(gaps) ** 2 if gap is None else gap
    return float(normal @ (gap + (velocity**2).sum(axis=1)))


def _invariant_hint(x_next, u, gaps, got) -> str:
    forces = np.asarray(u)[0:12].reshape(4, 3)
    velocity = np.asarray(x_next)[24:36].reshape(4, 3)
    normal = forces[:, 2]
    guesses = (
        (
            _grader_invariant(x_next, u, gaps, weight=np.linalg.norm(forces[:, 0:2], axis=1)),
            "it weights by the tangential force; the weight is the normal force f_i^N = u[3i + 2]",
        ),
        (
            _grader_invariant(x_next, u, gaps, weight=forces[:, 0]),
            "it weights by f^x = u[3i]; the weight is the normal force f_i^N = u[3i + 2]",
        ),
        (
            _grader_invariant(x_next, u, gaps, gap=np.asarray(gaps)),
            "the gap enters unsquared; the term is f^N (φ² + ‖v^T‖²)",
        ),
        (
            _grader_invariant(x_next, u, gaps, speed=velocity),
            "it counts the vertical foot speed; v^T is tangential, (ṙ_x, ṙ_y) only",
        ),
        (
            _grader_invariant(x_next, u, gaps, speed=np.zeros((4, 2))),
            "the tangential velocity term f^N ‖v^T‖² is missing",
        ),
        (
            _grader_invariant(x_next, u, gaps, gap=np.zeros(4)),
            "the gap term f^N φ² is missing",
        ),
        (
            _grader_invariant(
                x_next, u, gaps, speed=np.asarray(x_next)[12:24].reshape(4, 3)[:, 0:2]
            ),
            "it uses the feet's positions x_next[12 + 3i]; v^T is their velocity "
            "x_next[24 + 3i], x_next[25 + 3i]",
        ),
        (float(np.sum(normal)) * 0.0, "it is zero: the normal forces must weight φ² + ‖v^T‖²"),
    )
    for value, hint in guesses:
        if np.isclose(got, value, rtol=1e-7, atol=1e-9):
            return ": " + hint
    return ""


def _check_invariant(cito, seed: int, count: int = 4) -> None:
    rng = np.random.default_rng(seed)
    for k in range(count):
        x, u, gaps = _random_knot(rng)
        got = returned_array(
            _untouched(cito, "contact_invariant_cost", x.copy(), u.copy(), gaps.copy()),
            "contact_invariant_cost",
            (),
        )
        want = _grader_invariant(x, u, gaps)
        if not np.isclose(float(got), want, rtol=1e-7, atol=1e-9):
            raise AssertionError(
                f"contact_invariant_cost at the grader's knot {k} (seed {seed}) is "
                f"{float(got):.6g}, the grader's Σ_i f_i^N (φ_i² + ‖v_i^T‖²) is {want:.6g}"
                + _invariant_hint(x, u, gaps, float(got))
            )


def _on_symbols(function, name: str, arguments: dict, extra=()):
    """``function`` called with CasADi symbols named like ``arguments`` (then ``extra``): its
    values at the numbers of ``arguments``."""
    symbols = [casadi.SX.sym(key, np.size(value)) for key, value in arguments.items()]
    try:
        expression = function(*symbols, *extra)
    except Exception as error:  # noqa: BLE001 (any failure on symbols is the feedback)
        raise AssertionError(
            _symbol_trouble(
                name,
                error,
                "Build it from slices, arithmetic and labkit.cito.algebra.concat: numpy's "
                "functions do not take symbols",
            )
        ) from None
    if isinstance(expression, (int, float)):
        expression = casadi.SX(expression)
    if not isinstance(expression, casadi.SX):
        raise AssertionError(
            f"{name} on CasADi symbols must give an SX expression, got {type(expression).__name__}"
        )
    return algebra.evaluate(expression, arguments)


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_contact_invariant_cost(cito):
    """contact_invariant_cost is Σ_i f_i^N (φ_i² + ‖v_i^T‖²)"""
    _check_invariant(cito, 10)


@pytest.mark.points(1)
@pytest.mark.time_limit(20)
def test_contact_invariant_cost_on_casadi_symbols(cito):
    """contact_invariant_cost builds a CasADi expression with the same value"""
    with prerequisite("contact_invariant_cost", "test_contact_invariant_cost"):
        _check_invariant(cito, 10, count=1)
    _check_invariant_on_symbols(cito)


def _check_invariant_on_symbols(cito) -> None:
    x, u, gaps = _random_knot(np.random.default_rng(11))
    got = _on_symbols(
        cito.contact_invariant_cost, "contact_invariant_cost", {"x": x, "u": u, "g": gaps}
    )
    assert np.allclose(got, _grader_invariant(x, u, gaps), rtol=1e-7, atol=1e-9), (
        "contact_invariant_cost: on CasADi symbols the expression evaluates to another number "
        "than on numbers"
    )


_PYRAMID_ROWS = ("μ f^N − f^x", "μ f^N + f^x", "μ f^N − f^y", "μ f^N + f^y")


def _grader_pyramid(u, mu: float) -> np.ndarray:
    forces = np.asarray(u)[0:12].reshape(4, 3)
    tangential, normal = forces[:, 0:2], mu * forces[:, 2:3]
    rows = np.empty((4, 2, 2))
    rows[:, :, 0] = normal - tangential
    rows[:, :, 1] = normal + tangential
    return rows.reshape(4, 4).ravel()


def _same_rows(got, want) -> bool:
    """Whether ``got`` holds the rows of ``want`` in some order: the optimiser takes the rows
    as a set of constraints ≥ 0, so their order is the student's choice."""
    got, want = np.asarray(got, dtype=float).ravel(), np.asarray(want, dtype=float).ravel()
    return got.shape == want.shape and np.allclose(
        np.sort(got), np.sort(want), rtol=1e-7, atol=1e-9
    )


def _pyramid_hint(u, mu, got, want) -> str:
    forces = np.asarray(u)[0:12].reshape(4, 3)
    flipped = np.empty((4, 2, 2))
    flipped[:, :, 0] = forces[:, 2:3] - mu * forces[:, 0:2]
    flipped[:, :, 1] = forces[:, 2:3] + mu * forces[:, 0:2]
    if _same_rows(got, flipped):
        return (
            ": μ multiplies the tangential force there; the pyramid is |f^T| ≤ μ f^N, μ on the "
            "normal force's side"
        )
    if _same_rows(got, -want):
        return ": the rows have the wrong sign; they must be ≥ 0 where the force is inside"
    missing = [
        index
        for index in range(len(want))
        if not np.any(np.isclose(got, want[index], rtol=1e-7, atol=1e-9))
    ]
    index = missing[0] if missing else 0
    return (
        f": the grader's row foot {index // 4}'s {_PYRAMID_ROWS[index % 4]} = "
        f"{want[index]:.6g} is not among yours (in any order)"
    )


def _check_pyramid(cito, seed: int, mu: float = 0.6) -> None:
    x, u, _ = _random_knot(np.random.default_rng(seed))
    want = _grader_pyramid(u, mu)
    got = returned_array(
        _untouched(cito, "friction_pyramid", u.copy(), mu), "friction_pyramid", (16,)
    )
    # the rows in any order (a reordered pyramid is the same set of constraints; measured,
    # a pyramid with each foot's rows reversed and the feet in reverse order gets full marks)
    if not _same_rows(got, want):
        raise AssertionError(
            f"friction_pyramid(u, μ = {mu}) at the grader's forces (seed {seed}) is "
            f"{fmt(got, 3)}, the grader's rows (in any order) {fmt(want, 3)}"
            + _pyramid_hint(u, mu, got, want)
        )
    symbolic = _on_symbols(lambda us: cito.friction_pyramid(us, mu), "friction_pyramid", {"u": u})
    assert _same_rows(symbolic, want), (
        "friction_pyramid: on CasADi symbols the rows evaluate to other numbers than on numbers"
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(20)
def test_friction_pyramid(cito):
    """friction_pyramid gives the pyramid's 16 rows, ≥ 0 inside, for numbers and symbols"""
    _check_pyramid(cito, 12)


_COMPLEMENTARITY_ROWS = (
    "M_f z − f^N",
    "M_φ (1 − z) − φ",
    "M_v (1 − z) − v^x",
    "M_v (1 − z) + v^x",
    "M_v (1 − z) − v^y",
    "M_v (1 − z) + v^y",
)


def _grader_complementarity(x_next, u, z, gaps, big_m, contact=None) -> np.ndarray:
    z = np.asarray(z, dtype=float)
    contact = z if contact is None else contact
    free = 1.0 - contact
    normal = np.asarray(u)[0:12].reshape(4, 3)[:, 2]
    velocity = np.asarray(x_next)[24:36].reshape(4, 3)
    rows = np.column_stack(
        [
            big_m.force * contact - normal,
            big_m.gap * free - np.asarray(gaps),
            big_m.speed * free - velocity[:, 0],
            big_m.speed * free + velocity[:, 0],
            big_m.speed * free - velocity[:, 1],
            big_m.speed * free + velocity[:, 1],
        ]
    )
    return rows.ravel()


def _check_complementarity(cito, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, u, gaps = _random_knot(rng)
    x[24:36] = rng.normal(scale=1.0, size=12)
    z = np.array([0.0, 1.0, 0.3, 0.8])
    got = returned_array(
        _untouched(cito, "complementarity", x.copy(), u.copy(), z.copy(), gaps.copy(), _BIG_M),
        "complementarity",
        (24,),
    )
    want = _grader_complementarity(x, u, z, gaps, _BIG_M)
    if not np.allclose(got, want, rtol=1e-7, atol=1e-9):
        if np.allclose(got, _grader_complementarity(x, u, 1 - z, gaps, _BIG_M), rtol=1e-7):
            hint = (
                ": z and 1 − z are swapped. z_i = 1 is contact: the force may be up to M_f z, "
                "the gap and the speeds must shrink with M (1 − z)"
            )
        elif np.allclose(np.sort(got), np.sort(want), rtol=1e-7, atol=1e-9):
            hint = ": the rows are right but in another order than the docstring's"
        else:
            index = int(np.argmax(~np.isclose(got, want, rtol=1e-7, atol=1e-9)))
            hint = (
                f": the first wrong row is {index}, foot {index // 6}'s "
                f"{_COMPLEMENTARITY_ROWS[index % 6]} = {want[index]:.6g}, yours {got[index]:.6g}"
            )
        raise AssertionError(
            f"complementarity at the grader's knot (seed {seed}, z = {fmt(z, 2)}) differs from "
            f"the grader's big-M rows" + hint
        )
    symbolic = _on_symbols(
        lambda xs, us, zs, gs: cito.complementarity(xs, us, zs, gs, _BIG_M),
        "complementarity",
        {"x": x, "u": u, "z": z, "g": gaps},
    )
    assert np.allclose(symbolic, want, rtol=1e-7, atol=1e-9), (
        "complementarity: on CasADi symbols the rows evaluate to other numbers than on numbers"
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(20)
def test_complementarity(cito):
    """complementarity gives the 24 big-M rows, ≥ 0 where they hold, for numbers and symbols"""
    _check_complementarity(cito, 13)


# The plans. Measured (solutions, 2 shared cores): discovery of a 0.2-0.4 m walk in 1 s with
# N = 10 takes 1.2-1.7 s and 160-275 IPOPT iterations, refinement 0.2-0.5 s (3 solves).

_TOLERANCES = {
    # name: (bound, unit, what it is); measured on the solutions' plans in brackets
    "dynamics": (1e-5, "", "x(k + 1) − step(x(k), u(k)) under the grader's integrator"),  # 7e-7
    "friction": (1e-2, "N", "|f^x| or |f^y| above μ f^N (the friction pyramid)"),  # 4e-6 N
    "force_bounds": (1e-2, "N", "f^N outside 0 ≤ f^N ≤ f_max"),  # 5e-6 N
    "penetration": (1e-5, "m", "a foot below the ground (φ < 0)"),  # 7e-9 m
    "boxes": (1e-5, "m", "a foot outside its kinematic box"),  # 0
    "terminal": (1e-5, "", "the terminal constraint A x(N) = b"),  # 1e-22
}


def _prerequisites(cito, refinement: bool = False) -> None:
    with prerequisite("srb_step", "test_srb_step"):
        _check_step(cito, 4, 0.05)
    with prerequisite("srb_dynamics", "test_srb_dynamics_on_casadi_symbols"):
        _check_dynamics_on_symbols(cito)
    with prerequisite("friction_pyramid", "test_friction_pyramid"):
        _check_pyramid(cito, 12)
    # refinement starts from the student's discovery, so it needs the contact-invariant cost
    with prerequisite("contact_invariant_cost", "test_contact_invariant_cost"):
        _check_invariant(cito, 10, count=1)
    with prerequisite("contact_invariant_cost", "test_contact_invariant_cost_on_casadi_symbols"):
        _check_invariant_on_symbols(cito)
    if refinement:
        with prerequisite("complementarity", "test_complementarity"):
            _check_complementarity(cito, 13)


def _check_constraints(plan, task, stage: str) -> None:
    report = check_plan(plan, task, _model(), _grader_step)
    for name, (bound, unit, what) in _TOLERANCES.items():
        value = getattr(report, name)
        if value > bound:
            raise AssertionError(
                f"{stage} on '{task.name}': the plan breaks {what} by {value:.3g} {unit} at "
                f"{report.describe(name)} (allowed {bound:g})"
            )


def _discover(cito, task):
    solve = discover(
        task, _model(), cito.srb_step, cito.contact_invariant_cost, cito.friction_pyramid
    )
    assert solve.success, (
        f"discovery on '{task.name}' with your functions: IPOPT stopped with {solve.status} "
        f"after {solve.iterations} iterations"
    )
    return solve


def _discovery_checks(cito, task) -> None:
    solve = _discover(cito, task)
    _check_constraints(solve.plan, task, "discovery")
    # the contact-invariant term keeps loaded feet on the ground and still: on these three
    # tasks the solutions' discovered plans have max f^N φ 0.88-0.97 N·m and loaded feet
    # sliding ≤ 0.003 m/s (1.02 N·m with a reordered but equal srb_step, cost and pyramid);
    # with the term 0, 8.8-12.2 N·m and 0.12-0.55 m/s
    report = check_plan(solve.plan, task, _model(), _grader_step)
    assert report.sliding < 0.05, (
        f"discovery on '{task.name}': a loaded foot slides at {report.sliding:.3g} m/s at "
        f"{report.describe('sliding')}: the contact-invariant term should make a pushing foot "
        "stand still"
    )
    assert report.complementarity < 3.0, (
        f"discovery on '{task.name}': f^N·φ = {report.complementarity:.3g} N·m at "
        f"{report.describe('complementarity')}, a foot pushes from the air (allowed 3 N·m): "
        "the contact-invariant term should make a pushing foot touch the ground"
    )


@pytest.mark.points(3)
@pytest.mark.time_limit(60)
def test_discovery_meets_the_task(cito):
    """motion discovery from the stand finds a plan that walks 0.3 m within every constraint"""
    _prerequisites(cito)
    _discovery_checks(cito, walk(_model(), 0.3, duration=1.0, knots=10))


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(90)
def test_discovery_other_tasks(cito):
    """motion discovery on other distances and heights"""
    _prerequisites(cito)
    _discovery_checks(cito, walk(_model(), 0.2, duration=1.0, knots=10))
    _discovery_checks(cito, walk(_model(), 0.4, duration=1.0, knots=10, height=0.48))


def _refinement_checks(cito, task) -> None:
    solve = _discover(cito, task)
    refined = refine(
        task,
        _model(),
        solve.plan,
        cito.srb_step,
        cito.friction_pyramid,
        cito.complementarity,
    )
    assert refined.final.success, (
        f"refinement on '{task.name}' with your functions: IPOPT stopped with "
        f"{refined.final.status}"
    )
    _check_constraints(refined.plan, task, "refinement")
    report = check_plan(refined.plan, task, _model(), _grader_step)
    # measured on the solutions: max f^N φ 0.005-0.010 N·m, loaded feet slide ≤ 4.2e-4 m/s
    assert report.complementarity < 0.1, (
        f"refinement on '{task.name}': f^N·φ = {report.complementarity:.3g} N·m at "
        f"{report.describe('complementarity')}: a foot pushes while in the air; the big-M "
        "rows must allow force only where the gap is closed (allowed 0.1 N·m)"
    )
    assert report.sliding < 0.02, (
        f"refinement on '{task.name}': a loaded foot slides at {report.sliding:.3g} m/s at "
        f"{report.describe('sliding')}: the big-M speed rows must stop a foot that pushes "
        "(allowed 0.02 m/s)"
    )


@pytest.mark.points(3)
@pytest.mark.time_limit(60)
def test_refinement_closes_the_gaps(cito):
    """refinement of the discovered walk: complementarity f^N φ ≈ 0 within every constraint"""
    _prerequisites(cito, refinement=True)
    _refinement_checks(cito, walk(_model(), 0.3, duration=1.0, knots=10))


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(60)
def test_refinement_other_task(cito):
    """refinement on another distance and height"""
    _prerequisites(cito, refinement=True)
    _refinement_checks(cito, walk(_model(), 0.4, duration=1.0, knots=10, height=0.48))
