"""The robot base: one convention for both robots, and dynamics checked against MuJoCo itself."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import labkit
from labkit.robots.base import Robot


@pytest.fixture(scope="module", params=["arm", "quadruped"])
def robot(request) -> Robot:
    if request.param == "arm":
        return labkit.load_arm("empty", actuation="torque")
    return labkit.load_quadruped("flat", actuation="torque")


def _state(robot: Robot, seed: int):
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    return q, rng.normal(0, 1.0, robot.ndof), rng.normal(0, 3.0, robot.ndof)


def test_both_robots_share_the_convention(robot):
    assert isinstance(robot, Robot) and len(robot.joint_names) == robot.ndof
    assert robot.q.shape == robot.qd.shape == (robot.ndof,)
    np.testing.assert_array_equal(robot.q, robot.data.qpos[robot.qpos_adr])
    with pytest.raises(ValueError, match=rf"shape \({robot.ndof},\)"):
        robot.mass_matrix(np.zeros(3))


def test_mass_matrix_is_symmetric_positive_definite(robot):
    q, _, _ = _state(robot, 0)
    mass = robot.mass_matrix(q)
    assert mass.shape == (robot.ndof, robot.ndof)
    np.testing.assert_allclose(mass, mass.T, atol=1e-12)
    assert np.linalg.eigvalsh(mass).min() > 0
    full = robot.mass_matrix(q, full=True)
    np.testing.assert_allclose(full[np.ix_(robot.dof_adr, robot.dof_adr)], mass)


def test_inverse_dynamics_is_m_qdd_plus_bias_and_inverts_forward_dynamics(robot):
    before = robot.data.qpos.copy()
    for seed in range(3):
        q, qd, qdd = _state(robot, seed)
        tau = robot.inverse_dynamics(q, qd, qdd)
        dyn = robot._at(q, qd)
        mujoco.mj_passive(robot.model, dyn)
        passive = dyn.qfrc_passive[robot.dof_adr]
        expected = robot.mass_matrix(q) @ qdd + robot.bias_forces(q, qd) - passive
        np.testing.assert_allclose(tau, expected, atol=1e-8)
        # forward, in free motion: the full inverse force (tau on the joints, what holds the
        # other degrees of freedom still) gives back qdd on the joints and 0 elsewhere
        full = robot._dynamics.qfrc_inverse.copy()
        np.testing.assert_allclose(full[robot.dof_adr], tau)
        model = robot.model
        flags = model.opt.disableflags
        off = mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_ACTUATION
        model.opt.disableflags = flags | int(off)  # the gripper's servo pushes the fingers
        try:
            data = mujoco.MjData(model)
            data.qpos[:] = robot.data.qpos
            data.qpos[robot.qpos_adr] = q
            data.qvel[robot.dof_adr] = qd
            data.qfrc_applied[:] = full
            mujoco.mj_forward(model, data)
        finally:
            model.opt.disableflags = flags
        expected_qacc = np.zeros(model.nv)
        expected_qacc[robot.dof_adr] = qdd
        np.testing.assert_allclose(data.qacc, expected_qacc, atol=1e-6)
    np.testing.assert_array_equal(robot.data.qpos, before)  # the simulation is untouched


def test_gravity_torques_are_the_bias_at_rest(robot):
    q, _, _ = _state(robot, 4)
    np.testing.assert_allclose(robot.gravity_torques(q), robot.bias_forces(q, np.zeros(robot.ndof)))
    np.testing.assert_allclose(
        robot.inverse_dynamics(q, np.zeros(robot.ndof), np.zeros(robot.ndof)),
        robot.gravity_torques(q),
        atol=1e-9,
    )


def test_batch_inverse_dynamics_and_torque_limits(robot):
    rows = [_state(robot, seed) for seed in range(4)]
    qs, qds, qdds = (np.array(column) for column in zip(*rows, strict=True))
    batch = robot.inverse_dynamics_batch(qs, qds, qdds)
    np.testing.assert_allclose(batch[2], robot.inverse_dynamics(*rows[2]))
    with pytest.raises(ValueError, match="same shape"):
        robot.inverse_dynamics_batch(qs, qds[:2], qdds)
    assert robot.torques_within_limits(np.zeros(robot.ndof))
    assert not robot.torques_within_limits(robot.torque_limits * 1.01)
