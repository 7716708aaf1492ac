"""The single rigid body simulated by MuJoCo: the reference the SRB dynamics must match.

A MuJoCo model of one free body with the :class:`~labkit.cito.model.SrbModel`'s mass and
inertia and nothing else (no contact, no joints), gravity on. :func:`free_body_response`
applies given forces at given world points (``mj_applyFT``, held constant over each step)
and integrates with MuJoCo's RK4 at a fine step; the states come back in the SRB's
coordinates ``[c, θ, ċ, ω]`` (θ the Z-Y-X angles, ω in world axes), so that a hand-written
``ẋ = f(x, u)`` can be compared with what a physics engine does with the same body.
"""

from __future__ import annotations

import mujoco
import numpy as np

from labkit.cito.model import SrbModel, rotation, rotation_to_euler

__all__ = ["free_body_acceleration", "free_body_model", "free_body_response"]


def free_body_model(model: SrbModel, timestep: float = 1e-3) -> mujoco.MjModel:
    """One free body with ``model``'s mass and inertia (about its CoM, body axes)."""
    if not isinstance(model, SrbModel):
        raise TypeError(f"model must be an SrbModel, got {type(model).__name__}")
    # The principal axes by our own eigendecomposition, written as MJCF. Measured: MjSpec's
    # `fullinertia` of this diagonal matrix came back with its moments permuted (I_xx 3.919
    # instead of 1.746) under an identity frame, and MjSpec dropped an `iquat` set on the
    # body; the XML <inertial quat=... diaginertia=...> keeps both. alignfree="false": else
    # MuJoCo turns a free body's frame to its principal axes, and the orientation read back
    # would not be the SRB's body frame.
    moments, axes = np.linalg.eigh(model.inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    frame = np.zeros(4)
    mujoco.mju_mat2Quat(frame, axes.ravel())

    def numbers(values) -> str:
        return " ".join(repr(float(v)) for v in values)

    xml = f"""<mujoco>
  <compiler alignfree="false"/>
  <option timestep="{float(timestep)!r}" integrator="RK4" gravity="{numbers(model.gravity)}"/>
  <worldbody>
    <body name="srb">
      <freejoint/>
      <inertial pos="0 0 0" mass="{model.mass!r}" quat="{numbers(frame)}"
                diaginertia="{numbers(moments)}"/>
      <geom type="box" size="0.3 0.15 0.1" contype="0" conaffinity="0" mass="0"/>
    </body>
  </worldbody>
</mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def _quaternion(euler) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rotation(euler), dtype=float).ravel())
    return quat


def free_body_response(
    model: SrbModel,
    state,
    forces,
    points,
    duration: float,
    timestep: float = 1e-3,
) -> np.ndarray:
    """States (steps + 1, 12) ``[c, θ, ċ, ω]`` of the free body from ``state`` (12,) under
    ``forces`` (k, 3) applied at the world ``points`` (k, 3) — points that move with the body
    (rigidly attached), forces constant in world axes — for ``duration`` s at ``timestep``."""
    state = np.asarray(state, dtype=float)
    forces = np.atleast_2d(np.asarray(forces, dtype=float))
    points = np.atleast_2d(np.asarray(points, dtype=float))
    if state.shape != (12,):
        raise ValueError(f"state must be [c, θ, ċ, ω] (12,), got shape {state.shape}")
    if forces.shape != points.shape or forces.shape[1:] != (3,):
        raise ValueError(
            f"forces and points must both be (k, 3), got {forces.shape} and {points.shape}"
        )
    mj = free_body_model(model, timestep)
    data = mujoco.MjData(mj)
    data.qpos[:3] = state[:3]
    data.qpos[3:7] = _quaternion(state[3:6])
    data.qvel[:3] = state[6:9]
    start = np.asarray(rotation(state[3:6]), dtype=float)
    data.qvel[3:6] = start.T @ state[9:12]  # MuJoCo keeps ω in body axes
    attached = (points - state[:3]) @ start  # the points in body axes
    steps = int(round(duration / timestep))
    out = np.empty((steps + 1, 12))
    for k in range(steps + 1):
        r = data.xmat[1].reshape(3, 3) if k else start
        out[k] = np.concatenate(
            [data.qpos[:3], rotation_to_euler(r), data.qvel[:3], r @ data.qvel[3:6]]
        )
        if k == steps:
            break
        data.qfrc_applied[:] = 0
        mujoco.mj_kinematics(mj, data)
        mujoco.mj_comPos(
            mj, data
        )  # mj_applyFT's Jacobian needs cdof (else the first step gets no force)
        r = data.xmat[1].reshape(3, 3)
        for force, point in zip(forces, attached, strict=True):
            world = data.xpos[1] + r @ point
            mujoco.mj_applyFT(mj, data, force, np.zeros(3), world, 1, data.qfrc_applied)
        mujoco.mj_step(mj, data)
    return out


def free_body_acceleration(
    model: SrbModel, state, forces, points, step: float = 1e-6
) -> np.ndarray:
    """MuJoCo's rates (12,) ``[ċ, θ̇, c̈, ω̇]`` of the free body at ``state`` under ``forces``
    (k, 3) at ``points`` (k, 3): the difference quotient of one RK4 step of ``step`` s (1 µs:
    MuJoCo's acceleration to ~1e-5 relative)."""
    path = free_body_response(model, state, forces, points, step, timestep=step)
    return (path[1] - path[0]) / step
