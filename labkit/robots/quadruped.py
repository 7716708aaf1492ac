"""The ANYmal-like quadruped: state, feet, hips and single-rigid-body parameters.

:class:`Quadruped` wraps a compiled scene (``model``, ``data``). State getters
(:meth:`~Quadruped.base_position`, :meth:`~Quadruped.joint_positions`, ...)
read ``data.qpos``/``data.qvel`` directly; position queries such as
:meth:`~Quadruped.foot_positions` or :meth:`~Quadruped.base_inertia` run the
kinematics of the current ``data.qpos`` on a private ``MjData``, so they are
exact even right after ``mj_step`` (which leaves ``data.xpos`` one step behind)
and never disturb the simulation.

Conventions: legs are ``LF, RF, LH, RH`` (left/right, front/hind); the 12 joint
angles ``q`` are ordered leg by leg, ``HAA, HFE, KFE`` within a leg (the
actuator order). World frame: z up; base frame: x forward, y left, z up.
Quaternions are ``w, x, y, z``. The base is a free joint: MuJoCo's ``qvel``
holds its linear velocity in the world frame and its angular velocity in the
base frame.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import mujoco
import numpy as np

from labkit.robots import snapshots
from labkit.robots.base import Robot
from labkit.robots.scenes import ENV_CONTYPE, Obstacle, scene_spec
from labkit.validation import whole

__all__ = ["Quadruped", "load_quadruped", "LEG_NAMES", "JOINT_NAMES", "STAND_POSE"]

LEG_NAMES = ("LF", "RF", "LH", "RH")
JOINT_NAMES = tuple(f"{leg}_{joint}" for leg in LEG_NAMES for joint in ("HAA", "HFE", "KFE"))
#: nominal stand pose (rad): HAA 0, HFE ±0.4, KFE ∓0.8 — ANYmal's "X" layout
#: (front knees point backwards, hind knees forwards)
STAND_POSE = np.array([0.0, 0.4, -0.8, 0.0, 0.4, -0.8, 0.0, -0.4, 0.8, 0.0, -0.4, 0.8])
#: default gains of stand_controller (the gains of the position servos)
STAND_KP = 150.0
STAND_KD = 4.0


def load_quadruped(
    scene: str = "flat",
    obstacles: Sequence[Obstacle] = (),
    actuation: str = "position",
) -> Quadruped:
    """Load the quadruped in ``scene`` (``"flat"``, ``"box"``, ``"steps"``) with extra ``obstacles``.

    ``actuation`` is ``"position"`` (joint position servos, ``ctrl`` = target
    angles) or ``"torque"`` (``ctrl`` = joint torques). The robot starts at its
    ``stand`` keyframe.
    """
    spec = scene_spec("quadruped", scene, obstacles=obstacles, actuation=actuation)
    robot = Quadruped(spec.compile())
    # a compact pickle needs how it was loaded (labkit.robots.snapshots)
    return snapshots.remember(robot, load_quadruped, scene, obstacles, actuation)


class Quadruped(Robot):
    """The quadruped in a compiled MuJoCo scene (joints, limits, state and dynamics come from
    :class:`~labkit.robots.base.Robot`; its dynamics hold the floating base as it is)."""

    ndof = 12
    leg_names = LEG_NAMES
    joint_names = JOINT_NAMES
    loader = "labkit.load_quadruped"

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None):
        self._bind(model, data)
        self.actuator_ids = np.array([model.actuator(name).id for name in JOINT_NAMES])
        servo = model.actuator_biastype[self.actuator_ids] == mujoco.mjtBias.mjBIAS_AFFINE
        self.actuation = "position" if bool(np.all(servo)) else "torque"

        self.base_id = model.body("base").id
        base_joint = model.body_jntadr[self.base_id]
        self._base_qpos = int(model.jnt_qposadr[base_joint])
        self._base_dof = int(model.jnt_dofadr[base_joint])
        self.foot_sites = np.array([model.site(f"{leg}_foot").id for leg in LEG_NAMES])
        self.foot_geoms = np.array([model.geom(f"{leg}_foot").id for leg in LEG_NAMES])
        self.hip_bodies = np.array([model.body(f"{leg}_hip").id for leg in LEG_NAMES])
        self._env_geoms = frozenset(
            g for g in range(model.ngeom) if model.geom_contype[g] & ENV_CONTYPE
        )

        self.stand_key = model.key("stand").id
        self.stand_pose = STAND_POSE.copy()
        self.stand_height = float(model.key_qpos[self.stand_key, self._base_qpos + 2])
        self._jac = np.zeros((3 * len(LEG_NAMES), model.nv))
        self._gravity = np.zeros(model.nv)
        if data is None:
            self.reset()

    # ------------------------------------------------------------ validation
    def check_q(self, q, name: str = "q") -> np.ndarray:
        """``q`` as a float array of shape (12,), or a ``ValueError`` saying what is wrong."""
        try:
            array = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{name} must be 12 numbers (one per joint), got {q!r}") from error
        if array.shape != (self.ndof,):
            raise ValueError(
                f"{name} must have shape (12,) in the order {', '.join(JOINT_NAMES)}; "
                f"got shape {array.shape}"
            )
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} must be finite, got {array}")
        return array

    def leg_index(self, leg: str) -> int:
        """Position of ``leg`` in :attr:`leg_names` (``ValueError`` for an unknown name)."""
        if leg not in LEG_NAMES:
            raise ValueError(f"unknown leg {leg!r}; valid legs: {', '.join(LEG_NAMES)}")
        return LEG_NAMES.index(leg)

    def _gain(self, value, name: str) -> np.ndarray:
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{name} must be a number or 12 numbers, got {value!r}") from error
        if array.shape not in ((), (self.ndof,)):
            raise ValueError(f"{name} must be a number or 12 numbers, got shape {array.shape}")
        if not np.all(np.isfinite(array)) or np.any(array < 0):
            raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
        return np.broadcast_to(array, (self.ndof,))

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Put the simulation back to the ``stand`` keyframe (at rest, ``time`` = 0)."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.stand_key)
        mujoco.mj_forward(self.model, self.data)

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot in kg (the subtree of ``base``)."""
        return float(self.model.body_subtreemass[self.base_id])

    def base_position(self) -> np.ndarray:
        """Position (3,) of the base frame origin (the centre of the base box) in the world."""
        return self.data.qpos[self._base_qpos : self._base_qpos + 3].copy()

    def base_quaternion(self) -> np.ndarray:
        """Orientation (4,) of the base as a unit quaternion ``w, x, y, z``."""
        quat = self.data.qpos[self._base_qpos + 3 : self._base_qpos + 7]
        return quat / np.linalg.norm(quat)

    def base_rotation(self) -> np.ndarray:
        """Rotation matrix R (3, 3) of the base: ``R @ p_base = p_world - base_position()``."""
        matrix = np.zeros(9)
        mujoco.mju_quat2Mat(matrix, self.base_quaternion())
        return matrix.reshape(3, 3)

    def base_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Linear velocity of the base origin and angular velocity ω of the base, both (3,) in world axes.

        MuJoCo's free joint stores ω in base axes, so ω_world = R ω_base.
        """
        qvel = self.data.qvel[self._base_dof : self._base_dof + 6]
        return qvel[:3].copy(), self.base_rotation() @ qvel[3:]

    def joint_positions(self) -> np.ndarray:
        """The 12 joint angles (rad) in :attr:`joint_names` order (the same as :attr:`q`)."""
        return self.q

    def joint_velocities(self) -> np.ndarray:
        """The 12 joint velocities (rad/s) in :attr:`joint_names` order (the same as :attr:`qd`)."""
        return self.qd

    def upright(self) -> float:
        """Cosine of the base tilt: the z component of the base z axis (1 = level, < 0 = upside down)."""
        return float(self.base_rotation()[2, 2])

    # ------------------------------------------------------------ kinematics
    def _kinematics(self) -> mujoco.MjData:
        """The private query data at the current ``data.qpos``, with positions and com quantities."""
        query = self._query
        query.qpos[:] = self.data.qpos
        query.mocap_pos[:] = self.data.mocap_pos
        query.mocap_quat[:] = self.data.mocap_quat
        mujoco.mj_kinematics(self.model, query)
        mujoco.mj_comPos(self.model, query)
        return query

    def foot_positions(self) -> np.ndarray:
        """World positions (4, 3) of the foot centres (sites ``<LEG>_foot``), in :attr:`leg_names` order.

        The sole is one foot radius (0.03 m) below the centre when the foot stands on flat ground.
        """
        return self._kinematics().site_xpos[self.foot_sites].copy()

    def foot_position(self, leg: str) -> np.ndarray:
        """World position (3,) of the foot centre of ``leg`` (``"LF"``, ``"RF"``, ``"LH"``, ``"RH"``)."""
        return self.foot_positions()[self.leg_index(leg)]

    def hip_positions(self) -> np.ndarray:
        """World positions (4, 3) of the hips (the HAA joints, origins of ``<LEG>_hip``), in leg order."""
        return self._kinematics().xpos[self.hip_bodies].copy()

    def com_position(self) -> np.ndarray:
        """World position (3,) of the centre of mass c of the whole robot."""
        return self._kinematics().subtree_com[self.base_id].copy()

    def base_inertia(self) -> np.ndarray:
        """Composite rotational inertia (3, 3) of the whole robot about its CoM, in base axes.

        With body masses m_i, centres of mass p_i, rotations R_i and principal
        inertias D_i, and the robot's CoM c,

            I_W = Σ_i R_i D_i R_iᵀ + m_i (‖p_i − c‖² E − (p_i − c)(p_i − c)ᵀ),
            I_B = Rᵀ I_W R   (R: base rotation).

        This is the single-rigid-body inertia at the current joint angles; it is
        read from MuJoCo's composite rigid-body inertia (``mj_crb``) of the base
        subtree, which MuJoCo expresses about ``subtree_com`` of the base.
        """
        query = self._kinematics()
        mujoco.mj_crb(self.model, query)
        xx, yy, zz, xy, xz, yz = query.crb[self.base_id, :6]
        inertia_world = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        rotation = query.xmat[self.base_id].reshape(3, 3)
        return rotation.T @ inertia_world @ rotation

    def foot_jacobians(self) -> np.ndarray:
        """Stacked translational Jacobians (12, nv) of the four foot centres, leg by leg.

        Rows 3k..3k+2 map ``qvel`` to the world velocity of foot k. Columns
        follow MuJoCo's ``qvel``: base linear (world axes), base angular (base
        axes), then the joints.
        """
        query = self._kinematics()
        for k, site in enumerate(self.foot_sites):
            mujoco.mj_jacSite(self.model, query, self._jac[3 * k : 3 * k + 3], None, int(site))
        return self._jac.copy()

    def foot_contacts(self) -> np.ndarray:
        """Whether each foot (4,) touches the environment, from the contacts of the last step."""
        touching = np.zeros(len(LEG_NAMES), dtype=bool)
        feet = {int(g): k for k, g in enumerate(self.foot_geoms)}
        for contact in self.data.contact[: self.data.ncon]:
            for foot, other in ((contact.geom1, contact.geom2), (contact.geom2, contact.geom1)):
                if foot in feet and other in self._env_geoms:
                    touching[feet[foot]] = True
        return touching

    # --------------------------------------------------------------- control
    def set_joint_targets(self, q: Sequence[float] | Mapping[str, Sequence[float]]) -> None:
        """Aim the position servos at ``q``: 12 angles, or ``{leg: (HAA, HFE, KFE)}`` for some legs.

        Targets outside a joint's range are clamped by MuJoCo (``ctrlrange``).
        Only for ``actuation="position"``; with torque actuators write
        ``data.ctrl`` (torques) or use :meth:`stand_controller`.
        """
        if self.actuation != "position":
            raise ValueError(
                "set_joint_targets needs the position actuators (load_quadruped(actuation='position')); "
                "this robot has torque actuators: write torques to data.ctrl"
            )
        if isinstance(q, Mapping):
            targets = self.data.ctrl[self.actuator_ids].copy()
            for leg, angles in q.items():
                k = self.leg_index(leg)
                try:
                    leg_q = np.asarray(angles, dtype=float)
                except (TypeError, ValueError) as error:
                    raise ValueError(
                        f"targets of {leg} must be 3 numbers, got {angles!r}"
                    ) from error
                if leg_q.shape != (3,) or not np.all(np.isfinite(leg_q)):
                    raise ValueError(
                        f"targets of {leg} must be 3 finite numbers (HAA, HFE, KFE), got {angles!r}"
                    )
                targets[3 * k : 3 * k + 3] = leg_q
        else:
            targets = self.check_q(q, "joint targets")
        self.data.ctrl[self.actuator_ids] = targets

    def stand_torques(self, kp=STAND_KP, kd=STAND_KD) -> np.ndarray:
        """Joint torques (12,) that hold the stand pose q* with all four feet on the ground.

            τ = τ_g(q) + kp (q* − q) − kd q̇,   clipped to ± the torque limits.

        τ_g is the static load of the legs. The generalised gravity force g(q)
        (``mj_rne`` at q̇ = 0) must be balanced by the joint torques and the foot
        forces f (12,) through the foot Jacobian J = [J_b J_j]:
        g = [0; τ_g] + Jᵀ f. The 6 base rows g_b = J_bᵀ f fix the foot forces
        (least-norm: f = J_b (J_bᵀ J_b)⁻¹ g_b, which carries the weight and cancels the
        moments about the CoM), and the joint rows give τ_g = g_j − J_jᵀ f. With
        τ_g the pose q* is an exact equilibrium, so the PD terms only reject
        disturbances. ``kp``, ``kd``: numbers or 12 gains, ≥ 0.
        """
        return self._stand_torques(self._gain(kp, "kp"), self._gain(kd, "kd"))

    def _stand_torques(self, kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
        jac = self.foot_jacobians()  # leaves the query at the current qpos
        query = self._query
        query.qvel[:] = 0
        mujoco.mj_comVel(self.model, query)
        mujoco.mj_rne(self.model, query, 0, self._gravity)
        base = slice(self._base_dof, self._base_dof + 6)
        jac_base = jac[:, base]  # (12, 6); least-norm f = J_b (J_bᵀ J_b)⁻¹ g_b
        forces = jac_base @ np.linalg.solve(jac_base.T @ jac_base, self._gravity[base])
        tau_g = self._gravity[self.dof_adr] - jac[:, self.dof_adr].T @ forces
        q, qd = self.data.qpos[self.qpos_adr], self.data.qvel[self.dof_adr]
        tau = tau_g + kp * (self.stand_pose - q) - kd * qd
        return np.clip(tau, -self.torque_limits, self.torque_limits)

    def stand_controller(self, kp=STAND_KP, kd=STAND_KD) -> Callable[[], np.ndarray]:
        """A controller for :meth:`step`: each call returns :meth:`stand_torques` at the current state.

        For ``actuation="torque"``; the position variant stands on its servos
        (``ctrl`` = :attr:`stand_pose`).
        """
        kp, kd = self._gain(kp, "kp"), self._gain(kd, "kd")
        if self.actuation != "torque":
            raise ValueError(
                "stand_controller returns torques: load the robot with actuation='torque' "
                "(the position variant stands with set_joint_targets(robot.stand_pose))"
            )
        return lambda: self._stand_torques(kp, kd)

    # ------------------------------------------------------------ simulation
    def step(self, n: int = 1, controller: Callable[[], Sequence[float]] | None = None) -> None:
        """Advance the simulation by ``n`` physics steps (``n * model.opt.timestep`` seconds).

        If given, ``controller()`` is called before every step and its 12
        values are written to the actuators (targets or torques, by variant).
        """
        n = whole(n, "n (physics steps)", 0)
        model, data, actuators = self.model, self.data, self.actuator_ids
        for _ in range(n):
            if controller is not None:
                data.ctrl[actuators] = self.check_q(controller(), "controller output")
            mujoco.mj_step(model, data)
