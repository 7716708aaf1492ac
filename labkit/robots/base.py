"""What the arm and the quadruped share: joints, limits, a private ``MjData``, pickling, dynamics.

:class:`Robot` is the base of :class:`~labkit.robots.arm.FrankaArm` and
:class:`~labkit.robots.quadruped.Quadruped`. One convention for both: ``q`` and
``qd`` are the robot's joint positions and velocities in :attr:`joint_names`
order (properties that read ``data``); queries run on private ``MjData`` and
never disturb the simulation.

The dynamics are those of the compiled model (the identified link inertias of
the real robots), computed by MuJoCo on the joint subspace: every other degree
of freedom (the fingers, the quadruped's floating base) stays as it is in the
simulation state, with zero velocity and acceleration. In joint space

    τ = M(q) q̈ + c(q, q̇) − τ_passive(q, q̇)

where ``M`` is the mass matrix (:meth:`Robot.mass_matrix`), ``c`` the bias
forces — Coriolis, centrifugal and gravity — (:meth:`Robot.bias_forces`) and
``τ_passive`` the model's joint damping and springs. :meth:`Robot.inverse_dynamics`
returns ``τ`` through ``mj_inverse``, the same computation the graders use to
check the torques of a trajectory; :meth:`Robot.inverse_dynamics_batch` does
it for a whole trajectory.

These are the dynamics of free motion: constraints (contacts, joint limits,
the finger coupling) are switched off while they are computed. A random arm
configuration touches itself or the floor, and ``mj_inverse`` would then add
thousands of N·m of contact forces (23 kN·m measured at one such
configuration) that no motor provides; collisions are checked separately.
"""

from __future__ import annotations

import mujoco
import numpy as np

from labkit.returns import register_simulated_type
from labkit.robots import snapshots
from labkit.validation import as_configuration, as_configurations

__all__ = ["Robot"]

_NO_CONSTRAINTS = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)


class _free_motion:  # noqa: N801 - used like a function: `with _free_motion(model):`
    """Switch the model's constraints off for a dynamics query, and back on after it."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model

    def __enter__(self) -> None:
        self.flags = int(self.model.opt.disableflags)
        self.model.opt.disableflags = self.flags | _NO_CONSTRAINTS

    def __exit__(self, *exc) -> None:
        self.model.opt.disableflags = self.flags


class Robot:
    """A robot in a compiled MuJoCo scene (see the module docstring)."""

    ndof: int
    joint_names: tuple[str, ...]
    #: how users load it, for error messages
    loader = "labkit"

    def __reduce__(self):
        """Pickle as how it was loaded plus its state, not as the whole compiled model."""
        return snapshots.reduce(self)

    def _bind(self, model: mujoco.MjModel, data: mujoco.MjData | None) -> list[int]:
        """Set ``model``, ``data``, the joint addresses and limits; the joint ids."""
        self.model = model
        self.data = data if data is not None else mujoco.MjData(model)
        missing = [
            n
            for n in self.joint_names
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) < 0
        ]
        if missing:
            raise ValueError(
                f"the model has no joints {missing} of this robot; load it with {self.loader}()"
            )
        joint_ids = [model.joint(name).id for name in self.joint_names]
        self.qpos_adr = np.array(model.jnt_qposadr[joint_ids])
        self.dof_adr = np.array(model.jnt_dofadr[joint_ids])
        self.lower = model.jnt_range[joint_ids, 0].copy()
        self.upper = model.jnt_range[joint_ids, 1].copy()
        self.torque_limits = model.jnt_actfrcrange[joint_ids, 1].copy()
        self._query = mujoco.MjData(model)
        self._dynamics = mujoco.MjData(model)
        self._mass = np.zeros((model.nv, model.nv))
        return joint_ids

    # ------------------------------------------------------------ validation
    def check_q(self, q, name: str = "q") -> np.ndarray:
        """``q`` as a float array of shape (ndof,), or a ``ValueError`` saying what is wrong."""
        return as_configuration(q, self.ndof, name)

    def check_batch(self, qs, name: str = "qs") -> np.ndarray:
        """``qs`` as a float array of shape (N, ndof)."""
        return as_configurations(qs, self.ndof, name)

    def within_limits(self, q) -> bool:
        """Whether ``q`` lies within the joint limits."""
        q = self.check_q(q)
        return bool(np.all(q >= self.lower) and np.all(q <= self.upper))

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration drawn uniformly within the joint limits."""
        return rng.uniform(self.lower, self.upper)

    # ----------------------------------------------------------------- state
    @property
    def q(self) -> np.ndarray:
        """The joint positions (ndof,) of the simulation state (a copy)."""
        return self.data.qpos[self.qpos_adr].copy()

    @property
    def qd(self) -> np.ndarray:
        """The joint velocities (ndof,) of the simulation state (a copy)."""
        return self.data.qvel[self.dof_adr].copy()

    # -------------------------------------------------------------- dynamics
    def _at(self, q, qd=None) -> mujoco.MjData:
        """The dynamics data at the simulation state with the joints at ``q``, ``qd`` (other
        velocities zero), positions and velocities propagated, without constraints."""
        with _free_motion(self.model):
            return self._propagate(q, qd)

    def _propagate(self, q, qd) -> mujoco.MjData:
        dyn = self._dynamics
        dyn.qpos[:] = self.data.qpos
        dyn.qpos[self.qpos_adr] = self.check_q(q)
        dyn.qvel[:] = 0
        if qd is not None:
            dyn.qvel[self.dof_adr] = self.check_q(qd, "qd")
        if self.model.nmocap:
            dyn.mocap_pos[:] = self.data.mocap_pos
            dyn.mocap_quat[:] = self.data.mocap_quat
        mujoco.mj_fwdPosition(self.model, dyn)
        mujoco.mj_fwdVelocity(self.model, dyn)
        return dyn

    def mass_matrix(self, q, full: bool = False) -> np.ndarray:
        """The joint-space mass matrix M(q) (ndof, ndof), symmetric positive definite; with
        ``full`` the whole (nv, nv) matrix of the model (base and fingers included)."""
        dyn = self._at(q)
        mujoco.mj_fullM(self.model, dyn, self._mass)
        if full:
            return self._mass.copy()
        return self._mass[np.ix_(self.dof_adr, self.dof_adr)].copy()

    def bias_forces(self, q, qd) -> np.ndarray:
        """c(q, q̇) (ndof,): the Coriolis, centrifugal and gravity forces, ``M q̈ + c = τ``."""
        return self._at(q, qd).qfrc_bias[self.dof_adr].copy()

    def gravity_torques(self, q) -> np.ndarray:
        """Joint torques (ndof,) that hold the robot still at ``q`` against gravity (c at q̇ = 0)."""
        return self._at(q).qfrc_bias[self.dof_adr].copy()

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """The joint torques (ndof,) that give acceleration ``qdd`` at ``q``, ``qd``
        (``mj_inverse``: M q̈ + c − passive forces; other degrees of freedom held still)."""
        qdd = self.check_q(qdd, "qdd")
        with _free_motion(self.model):
            dyn = self._propagate(q, qd)
            dyn.qacc[:] = 0
            dyn.qacc[self.dof_adr] = qdd
            mujoco.mj_inverse(self.model, dyn)
        return dyn.qfrc_inverse[self.dof_adr].copy()

    def inverse_dynamics_batch(self, qs, qds, qdds) -> np.ndarray:
        """:meth:`inverse_dynamics` for every row of three (N, ndof) arrays (a trajectory)."""
        qs, qds, qdds = (
            self.check_batch(a, n) for a, n in ((qs, "qs"), (qds, "qds"), (qdds, "qdds"))
        )
        if not qs.shape == qds.shape == qdds.shape:
            raise ValueError(
                f"qs, qds and qdds must have the same shape, got {qs.shape}, {qds.shape}, "
                f"{qdds.shape}"
            )
        return np.array([self.inverse_dynamics(*row) for row in zip(qs, qds, qdds, strict=True)])

    def torques_within_limits(self, tau) -> bool:
        """Whether every joint torque satisfies ``|τ_i| ≤ torque_limits[i]`` (N·m)."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape[-1:] != (self.ndof,):
            raise ValueError(f"tau must have shape (..., {self.ndof}), got shape {tau.shape}")
        return bool(np.all(np.abs(tau) <= self.torque_limits))


# every robot crosses to the student worker as its recipe once, then as its state
register_simulated_type(
    Robot,
    build=snapshots.build,
    rebuild=snapshots.rebuild,
    state=snapshots.state,
    apply_state=snapshots.apply_state,
    same_state=snapshots.same_state,
    extras=snapshots.extras,
)
