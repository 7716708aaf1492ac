"""Warm-up: forward kinematics, Jacobians and gravity compensation of the Franka Panda.

Three functions, each checked against MuJoCo by ``labkit check warmup``:

1. :func:`panda_fk` — the pose of the tool centre point from the published
   modified Denavit–Hartenberg parameters;
2. :func:`numerical_jacobian` — the Jacobian of any function by central
   differences;
3. :func:`gravity_compensation` — the joint torques that hold the arm still.

Conventions: ``q`` is the 7-vector of joint angles in radians, lengths are in
metres, a homogeneous transform is a (4, 4) array ``[[R, p], [0, 0, 0, 1]]``.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

import mujoco
import numpy as np

__all__ = [
    "DH_PARAMETERS",
    "FLANGE_OFFSET",
    "HAND_ANGLE",
    "TCP_OFFSET",
    "gravity_compensation",
    "numerical_jacobian",
    "panda_fk",
    "scratch_data",
]

#: modified DH rows ``(a_{i-1}, d_i, alpha_{i-1})`` of joints 1…7, in metres and radians
DH_PARAMETERS = np.array(
    [
        [0.0, 0.333, 0.0],
        [0.0, 0.0, -np.pi / 2],
        [0.0, 0.316, np.pi / 2],
        [0.0825, 0.0, np.pi / 2],
        [-0.0825, 0.384, -np.pi / 2],
        [0.0, 0.0, np.pi / 2],
        [0.088, 0.0, np.pi / 2],
    ]
)
#: distance from the frame of joint 7 to the flange, along its z axis
FLANGE_OFFSET = 0.107
#: rotation of the hand about the flange z axis
HAND_ANGLE = -np.pi / 4
#: distance from the hand frame to the tool centre point (between the fingertips), along its z axis
TCP_OFFSET = 0.1034


_SCRATCH: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def scratch_data(arm) -> mujoco.MjData:
    """A private ``MjData`` of ``arm.model`` holding the state of ``arm.data``.

    Queries on it never disturb the simulation in ``arm.data``. It is made once
    per arm (allocating an ``MjData`` takes about a millisecond) and refreshed
    with the positions of ``arm.data`` (finger openings included) on every call.
    """
    data = _SCRATCH.get(arm)
    if data is None:
        data = _SCRATCH[arm] = mujoco.MjData(arm.model)
    data.qpos[:] = arm.data.qpos
    data.qvel[:] = 0.0
    data.mocap_pos[:] = arm.data.mocap_pos
    data.mocap_quat[:] = arm.data.mocap_quat
    return data


def panda_fk(q) -> np.ndarray:
    r"""Pose of the tool centre point (TCP) in the base frame, as a (4, 4) transform.

    With the modified (Craig) convention, joint ``i`` contributes

    .. math:: {}^{i-1}T_i = R_x(\alpha_{i-1})\, T_x(a_{i-1})\, R_z(\theta_i)\, T_z(d_i),

    where :math:`\theta_i = q_i` and ``(a_{i-1}, d_i, alpha_{i-1})`` is row ``i``
    of :data:`DH_PARAMETERS`. In matrix form

    .. math::

        {}^{i-1}T_i = \begin{bmatrix}
            \cos\theta & -\sin\theta & 0 & a \\
            \sin\theta\cos\alpha & \cos\theta\cos\alpha & -\sin\alpha & -d\sin\alpha \\
            \sin\theta\sin\alpha & \cos\theta\sin\alpha & \cos\alpha & d\cos\alpha \\
            0 & 0 & 0 & 1 \end{bmatrix}.

    After joint 7 come three fixed transforms: the flange, :math:`T_z(0.107)`;
    the hand, rotated :math:`R_z(-\pi/4)`; and the TCP, :math:`T_z(0.1034)`:

    .. math:: {}^0T_{TCP} = {}^0T_1\,{}^1T_2 \cdots {}^6T_7\; T_z(0.107)\; R_z(-\pi/4)\; T_z(0.1034).

    Args:
        q: the 7 joint angles (rad).

    Returns:
        The (4, 4) homogeneous transform of the TCP (MuJoCo's ``ee`` site).

    Graded: the (4, 4) result is a homogeneous transform and matches MuJoCo's ``ee`` pose
    (position and rotation to 1e-6) at 22 configurations, and near the joint limits.
    """
    q = np.asarray(q, dtype=float)

    # BEGIN SOLUTION hint: one transform per row of the table, chained from the base outwards, then the three fixed transforms after joint 7
    def rot_x(angle: float) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def rot_z(angle: float) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def translate(x: float = 0.0, z: float = 0.0) -> np.ndarray:
        shift = np.eye(4)
        shift[0, 3], shift[2, 3] = x, z
        return shift

    pose = np.eye(4)
    for (a, d, alpha), theta in zip(DH_PARAMETERS, q, strict=True):
        pose = pose @ rot_x(alpha) @ translate(x=a) @ rot_z(theta) @ translate(z=d)
    return pose @ translate(z=FLANGE_OFFSET) @ rot_z(HAND_ANGLE) @ translate(z=TCP_OFFSET)
    # END SOLUTION


def numerical_jacobian(f: Callable[[np.ndarray], np.ndarray], q, eps: float = 1e-6) -> np.ndarray:
    r"""The Jacobian of ``f`` at ``q`` by central differences.

    ``f`` maps an (n,) array to an (m,) array. Column ``j`` of the Jacobian is

    .. math:: J_{:,j} \approx \frac{f(q + \varepsilon e_j) - f(q - \varepsilon e_j)}{2\varepsilon},

    where :math:`e_j` is the j-th unit vector. The error is
    :math:`O(\varepsilon^2)` (a forward difference would be :math:`O(\varepsilon)`).

    Args:
        f: the function to differentiate; call it with (n,) float arrays.
        q: the point, n numbers (``q`` itself must not be modified).
        eps: the step :math:`\varepsilon`.

    Returns:
        The (m, n) Jacobian.

    Graded: the (m, n) result matches exact Jacobians to 1e-8 (a small function, MuJoCo's
    TCP Jacobian), is a central difference with the step ``eps`` you are given, and every
    call of ``f`` moves one coordinate of ``q`` only, leaving ``q`` itself unchanged.
    """
    q = np.array(q, dtype=float)
    # BEGIN SOLUTION
    columns = []
    for j in range(q.size):
        step = np.zeros_like(q)
        step[j] = eps
        ahead = np.asarray(f(q + step), dtype=float)
        behind = np.asarray(f(q - step), dtype=float)
        columns.append((ahead - behind) / (2 * eps))
    return np.stack(columns, axis=1)
    # END SOLUTION


def gravity_compensation(arm, q) -> np.ndarray:
    r"""Joint torques (7,) that hold the arm still at ``q`` against gravity.

    Gravity pulls on the centre of mass :math:`c_i` of every body :math:`i`
    with the force :math:`m_i g` (:math:`g` = ``arm.model.opt.gravity``). By
    virtual work, the joint torques that balance it are

    .. math:: \tau(q) = -\sum_i J_{c,i}(q)^\top m_i\, g,

    where :math:`J_{c,i}(q)` is the (3, 7) Jacobian of :math:`c_i` with respect
    to the arm joints. Sum over *all* bodies that move with the arm (links,
    hand and fingers): MuJoCo's ``mj_jacBodyCom`` gives :math:`J_{c,i}`, and
    ``arm.model.body_mass`` the masses.

    Work on :func:`scratch_data` (never on ``arm.data``, the simulation state):
    put ``q`` into its ``qpos`` at ``arm.qpos_adr`` and run ``mj_kinematics``
    and ``mj_comPos`` before asking for Jacobians. A Jacobian has one column
    per degree of freedom of the model (``nv``); the arm's are ``arm.dof_adr``.

    Args:
        arm: a :class:`labkit.FrankaArm` (``arm.model``, ``arm.data``,
            ``arm.qpos_adr``, ``arm.dof_adr``).
        q: the 7 joint angles (rad).

    Returns:
        The 7 joint torques (N m).

    Graded: the torques match MuJoCo's gravity torques to 1e-6 N m at 20 configurations,
    ``arm.data`` is left as it was, and a torque-controlled arm driven by them stays within
    1e-3 rad of where it starts for 1 s.
    """
    q = np.asarray(q, dtype=float)
    # BEGIN SOLUTION hint: virtual work: the weight of every moving body acts at its centre of mass, and mujoco.mj_jacBodyCom says how that point moves with the joints
    model = arm.model
    data = scratch_data(arm)
    data.qpos[arm.qpos_adr] = q
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    jacp = np.zeros((3, model.nv))
    torque = np.zeros(len(arm.dof_adr))
    for body in range(1, model.nbody):
        mujoco.mj_jacBodyCom(model, data, jacp, None, body)
        torque -= model.body_mass[body] * jacp[:, arm.dof_adr].T @ model.opt.gravity
    return torque
    # END SOLUTION
