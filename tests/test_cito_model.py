"""labkit.cito: the quadruped as one rigid body, its rotations for numpy and CasADi, and the
free body in MuJoCo that hand-written SRB dynamics are checked against."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

import labkit
from labkit.cito import (
    SrbModel,
    euler_rates,
    free_body_response,
    hop,
    rotation,
    rotation_to_euler,
)


@pytest.fixture(scope="module")
def srb() -> SrbModel:
    return SrbModel.from_quadruped()


def test_the_body_is_the_quadruped(srb):
    robot = labkit.load_quadruped()
    assert srb.mass == pytest.approx(robot.total_mass) and srb.mass == pytest.approx(50.0)
    assert np.allclose(srb.inertia, robot.base_inertia())
    assert srb.weight == pytest.approx(50.0 * 9.81)
    # the stand's feet: below the CoM, left feet at +y, front feet at +x
    assert np.all(srb.feet[:, 2] < -0.4)
    assert np.all(srb.feet[[0, 2], 1] > 0) and np.all(srb.feet[[0, 1], 0] > 0)


def test_rotation_and_its_inverse():
    for euler in ([0.3, -0.2, 0.1], [-2.5, 1.2, 3.0], [0.0, 0.0, 0.0]):
        r = rotation(euler)
        assert np.allclose(r.T @ r, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
        assert np.allclose(rotation_to_euler(r), euler)
    # yaw alone turns x towards y
    assert np.allclose(rotation([np.pi / 2, 0, 0]) @ [1, 0, 0], [0, 1, 0])


def test_euler_rates_map_the_angular_velocity():
    """θ̇ = T(θ) ω with ω read off dR/dt Rᵀ = [ω]×."""
    theta, rate, h = np.array([0.4, -0.3, 0.2]), np.array([0.5, 0.2, -0.3]), 1e-6
    spin = (rotation(theta + h * rate) - rotation(theta - h * rate)) / (2 * h) @ rotation(theta).T
    omega = np.array([spin[2, 1], spin[0, 2], spin[1, 0]])
    assert np.allclose(euler_rates(theta) @ omega, rate, atol=1e-6)


def test_casadi_symbols_give_the_same_matrices():
    x = casadi.SX.sym("x", 3)
    f = casadi.Function("f", [x], [rotation(x), euler_rates(x)])
    theta = np.array([0.3, -0.2, 0.1])
    r, t = (np.array(m) for m in f(theta))
    assert np.allclose(r, rotation(theta)) and np.allclose(t, euler_rates(theta))


def test_the_free_body_falls_and_turns_as_newton_and_euler_say(srb):
    state = np.zeros(12)
    state[:3] = [0.0, 0.0, 0.5]
    fallen = free_body_response(srb, state, np.zeros((1, 3)), state[None, :3], 0.4)
    assert np.allclose(fallen[-1, :3], [0.0, 0.0, 0.5 - 0.5 * 9.81 * 0.4**2], atol=1e-9)
    # 300 N up at a point 0.2 m in front of the CoM: a torque about −y and a net lift
    force, point = np.array([0.0, 0.0, 300.0]), state[:3] + [0.2, 0.0, 0.0]
    out = free_body_response(srb, state, force[None], point[None], 0.01, timestep=1e-4)
    torque = np.cross(point - state[:3], force)
    omega_dot = np.linalg.solve(srb.inertia, torque)
    assert np.allclose(out[-1, 9:12], omega_dot * 0.01, rtol=1e-3, atol=1e-9)
    assert np.allclose(out[-1, 6:9], (force / srb.mass + srb.gravity) * 0.01, rtol=1e-6)
    with pytest.raises(ValueError, match=r"\[c, θ, ċ, ω\] \(12,\)"):
        free_body_response(srb, np.zeros(6), force[None], point[None], 0.1)


def test_errors_say_what_was_expected():
    with pytest.raises(ValueError, match="positive definite"):
        SrbModel(1.0, -np.eye(3), np.zeros(3), np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"yaw, pitch, roll"):
        rotation([0.1, 0.2])


def test_symbols_travel_and_evaluate_by_name():
    """An SX pickles (to reach the student's worker) and comes back as a return value; the
    expression evaluates at numbers by the names of its symbols."""
    import pickle

    from labkit.cito import algebra
    from labkit.grading.wire import decode_value, encode_value

    x = casadi.SX.sym("x", 3)
    again = pickle.loads(pickle.dumps(x))
    expression = algebra.concat(algebra.cross(again, [0.0, 0.0, 1.0]), casadi.sin(again[0]))
    blobs: list[bytes] = []
    back = decode_value(encode_value(expression, blobs), blobs)
    assert isinstance(back, casadi.SX) and back.shape == (4, 1)
    value = algebra.evaluate(back, {"x": [0.5, -1.0, 2.0]})
    assert np.allclose(value, [*np.cross([0.5, -1.0, 2.0], [0, 0, 1]), np.sin(0.5)])
    with pytest.raises(ValueError, match="which values lacks"):
        algebra.evaluate(back, {"u": [1.0]})
    # numpy inputs stay numpy
    assert isinstance(algebra.concat(np.ones(2), [3.0]), np.ndarray)
    assert np.allclose(algebra.solve(2 * np.eye(2), np.ones(2)), 0.5)


def test_the_stand_state_and_a_hop(srb):
    stand = srb.stand_state(0.5)
    assert stand.shape == (36,) and stand[2] == 0.5
    assert np.allclose(stand[12:24].reshape(4, 3), [0.0, 0.0, 0.5] + srb.feet)

    def euler(model, x, u, dt):  # the CoM alone, semi-implicit: no rotation in this hop
        forces = u[:12].reshape(4, 3).sum(axis=0)
        v = x[6:9] + dt * (forces / model.mass + model.gravity)
        out = x.copy()
        out[6:9], out[0:3] = v, x[0:3] + dt * v
        return out

    jump = hop(euler, srb, push=1.6, push_time=0.1, duration=0.3, dt=0.01)
    assert jump.heights.shape == (31,) and jump.times[-1] == pytest.approx(0.3)
    assert jump.heights.max() > 0.5 and jump.engine_heights.max() > 0.5
    # the apex at 10 ms steps against MuJoCo's free body: within 5 mm (measured equal to 1e-15:
    # both read the height at the same knots of the same constant-force phases)
    assert jump.heights.max() == pytest.approx(jump.engine_heights.max(), abs=5e-3)
