"""The Franka's seven moving links as rigid bodies: the numbers its symbolic dynamics runs on.

:meth:`Links.from_model` reads the compiled MuJoCo model once and keeps, per link ``i``
(``link1`` … ``link7``, parents first), what the recursive Newton–Euler algorithm of
:mod:`labkit.trajopt.dynamics` needs: the fixed pose ``(E_i, r_i)`` of the link's frame in
its parent's at ``θ_i = 0``, the joint axis ``a_i`` and reference ``q0_i``, the mass
``m_i``, the centre of mass ``c_i`` and the inertia ``I_i`` about it, and the joint's
armature, damping and stiffness. A link's frame has the orientation of its MuJoCo body and
its origin at the joint anchor; every body is placed in the frame of the link it is rigid
in by the composition of :class:`~labkit.geometry.chain.KinematicChain` (the fingers at the
slide positions of ``qpos``).

A link is its hinge body and every body welded below it (``link7`` carries the hand and the
fingers), lumped into one rigid body by the parallel-axis theorem::

    m = Σ_k m_k,    c = Σ_k m_k c_k / m,
    I = Σ_k [ P_k diag(i_k) P_kᵀ + m_k (‖d_k‖² 1 − d_k d_kᵀ) ],    d_k = c_k − c

with ``c_k`` the body's ``body_ipos``, ``P_k`` its principal axes (``body_iquat``) and
``i_k`` its ``body_inertia``, all in the link's frame. Damping, stiffness and gravity are
zero where the model's disable flags turn dampers, springs or gravity off.

Why read them apart from the algebra: :func:`~labkit.trajopt.dynamics.rnea` then sees plain
arrays, never the model, and a model with features ``mj_inverse`` would include beyond them
(:mod:`labkit.trajopt.dynamics` lists them; the lab's Franka models have none) is refused
here, with a ``ValueError`` that names them, before any expression is written.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from labkit.geometry.chain import HINGE, SLIDE, KinematicChain
from labkit.robots.arm import DOF
from labkit.validation import frozen

__all__ = ["Links"]

#: offset-rotation entries this close to 0 or ±1 are rounding of exact values (2.2e-16 in
#: the Franka's 90° turns); made exact, they leave out their products: 1012 instead of 1176
#: SX instructions for the torques, which move by less than 1e-13 N·m (measured)
_ROUNDING = 1e-12


@dataclass(frozen=True, eq=False)
class Links:
    """The arm's seven moving links as rigid bodies: the numbers the RNEA runs on.

    Link ``i`` is the MuJoCo body ``names[i]`` with every welded body below it (and the
    fingers at their slide positions) lumped in; its frame has the body's orientation and
    its origin at the joint anchor. Arrays, per link (parents first):

    - ``names`` (7,): the body of each link; ``members`` (7,): the bodies lumped into it;
    - ``joint`` (7,): the arm joint (0 … 6) that turns it; ``parent`` (7,): the parent
      link, -1 for the world (the welded base);
    - ``rotation`` (7, 3, 3): ``E_i``, the link's orientation in its parent's frame at
      ``θ_i = 0``; ``origin`` (7, 3): ``r_i``, its anchor in the parent's frame; ``axis``
      (7, 3): the unit joint axis ``a_i`` in the link's frame; ``ref`` (7,): ``q0_i``;
    - ``mass`` (7,), ``com`` (7, 3) (``c_i``), ``inertia`` (7, 3, 3) (about ``c_i``, in
      the link's frame);
    - ``armature``, ``damping``, ``stiffness``, ``spring_ref`` (7,): per joint (damping and
      stiffness zero where the model disables dampers or springs);
    - ``gravity`` (3,): the gravity vector in the world frame (zero if disabled).
    """

    names: tuple[str, ...]
    members: tuple[tuple[str, ...], ...]
    joint: np.ndarray
    parent: np.ndarray
    rotation: np.ndarray
    origin: np.ndarray
    axis: np.ndarray
    ref: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    armature: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    spring_ref: np.ndarray
    gravity: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel, qpos: np.ndarray | None = None) -> Links:
        """The links of the Franka in a compiled ``model``, the fingers at the slide
        positions of ``qpos`` (nq,) (default: the model's ``qpos0``)."""
        if not isinstance(model, mujoco.MjModel):
            raise ValueError(f"model must be a mujoco.MjModel, got {type(model).__name__}")
        qpos = model.qpos0 if qpos is None else np.asarray(qpos, dtype=float)
        if qpos.shape != (model.nq,) or not np.isfinite(qpos).all():
            raise ValueError(f"qpos must be {model.nq} finite numbers, got shape {qpos.shape}")
        chain = KinematicChain.from_model(model)
        _refuse_unsupported(model, chain)
        nb = chain.nbody
        # pose (R, x) of every body's frame in the frame of the link it is rigid in
        link_of = np.full(nb, -1)
        pose_rot, pose_pos = [None] * nb, [None] * nb
        hinge_bodies: list[int] = []
        rotation, origin = [], []
        offset_rot = chain.offset_rot
        for b in range(nb):
            p = int(chain.parent[b])
            if p < 0:
                r_parent, x_parent, parent_link = chain.world_rot, chain.world_pos, -1
            else:
                r_parent, x_parent, parent_link = pose_rot[p], pose_pos[p], int(link_of[p])
            r_offset = r_parent @ offset_rot[b]
            x_offset = x_parent + r_parent @ chain.offset_pos[b]
            kind = chain.joint_kind[b]
            if kind == HINGE:
                anchor = chain.joint_pos[b]
                snapped = np.round(r_offset)
                exact = np.abs(r_offset - snapped) < _ROUNDING
                rotation.append(np.where(exact, snapped, r_offset))
                origin.append(x_offset + r_offset @ anchor)
                hinge_bodies.append(b)
                link_of[b] = len(hinge_bodies) - 1
                pose_rot[b], pose_pos[b] = np.eye(3), -anchor
                continue
            link_of[b] = parent_link
            if kind == SLIDE:
                name = chain.coordinate_names[int(chain.joint_index[b])]
                adr = int(model.jnt_qposadr[model.joint(name).id])
                shift = chain.joint_axis[b] * (qpos[adr] - chain.joint_ref[b])
                x_offset = x_offset + r_offset @ shift
            pose_rot[b], pose_pos[b] = r_offset, x_offset

        names, members, parent, joint, axis, ref = [], [], [], [], [], []
        mass, com, inertia = [], [], []
        for i, b in enumerate(hinge_bodies):
            names.append(chain.names[b])
            p = int(chain.parent[b])
            parent.append(int(link_of[p]) if p >= 0 else -1)
            joint.append(int(chain.joint_index[b]))
            axis.append(chain.joint_axis[b] / np.linalg.norm(chain.joint_axis[b]))
            ref.append(float(chain.joint_ref[b]))
            bodies = [k for k in range(nb) if link_of[k] == i]
            members.append(tuple(chain.names[k] for k in bodies))
            m, c, inertia_i = _lumped(model, chain, bodies, pose_rot, pose_pos)
            mass.append(m)
            com.append(c)
            inertia.append(inertia_i)

        dofs = [int(model.jnt_dofadr[model.joint(f"joint{j + 1}").id]) for j in joint]
        jnts = [model.joint(f"joint{j + 1}").id for j in joint]
        flags = int(model.opt.disableflags)
        damping = model.dof_damping[dofs].copy()
        stiffness = model.jnt_stiffness[jnts].copy()
        if flags & mujoco.mjtDisableBit.mjDSBL_DAMPER:
            damping[:] = 0.0
        if flags & mujoco.mjtDisableBit.mjDSBL_SPRING:
            stiffness[:] = 0.0
        gravity = np.array(model.opt.gravity, dtype=float)
        if flags & mujoco.mjtDisableBit.mjDSBL_GRAVITY:
            gravity[:] = 0.0
        return cls(
            names=tuple(names),
            members=tuple(members),
            joint=frozen(joint, int),
            parent=frozen(parent, int),
            rotation=frozen(rotation),
            origin=frozen(origin),
            axis=frozen(axis),
            ref=frozen(ref),
            mass=frozen(mass),
            com=frozen(com),
            inertia=frozen(inertia),
            armature=frozen(model.dof_armature[dofs]),
            damping=frozen(damping),
            stiffness=frozen(stiffness),
            spring_ref=frozen(model.qpos_spring[model.jnt_qposadr[jnts]]),
            gravity=frozen(gravity),
        )


def _lumped(model, chain, bodies, pose_rot, pose_pos) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass (3,) and inertia about it (3, 3), in the link's frame, of the
    chain ``bodies`` rigid in one link (parallel-axis theorem)."""
    masses, centres, inertias = [], [], []
    for k in bodies:
        body = int(chain.body_ids[k])
        frame = np.zeros(9)
        mujoco.mju_quat2Mat(frame, model.body_iquat[body])
        principal = pose_rot[k] @ frame.reshape(3, 3)  # inertia frame in the link's frame
        masses.append(float(model.body_mass[body]))
        centres.append(pose_pos[k] + pose_rot[k] @ model.body_ipos[body])
        inertias.append(principal @ np.diag(model.body_inertia[body]) @ principal.T)
    masses, centres = np.array(masses), np.array(centres)
    total = float(masses.sum())
    if total <= 0:
        raise ValueError(f"the link of bodies {[chain.names[k] for k in bodies]} has no mass")
    com = masses @ centres / total
    inertia = np.zeros((3, 3))
    for m, c, inertia_k in zip(masses, centres, inertias, strict=True):
        d = c - com
        inertia += inertia_k + m * (d @ d * np.eye(3) - np.outer(d, d))
    return total, com, inertia


def _refuse_unsupported(model: mujoco.MjModel, chain: KinematicChain) -> None:
    """A ``ValueError`` naming the model features ``mj_inverse`` would include that the
    symbolic dynamics does not write (none of them is in the lab's Franka models)."""
    joints = [model.joint(f"joint{k}").id for k in range(1, DOF + 1)]
    dofs = model.jnt_dofadr[joints]
    checks = {
        "dof_dampingpoly": model.dof_dampingpoly[dofs],
        "jnt_stiffnesspoly": model.jnt_stiffnesspoly[joints],
        "jnt_springyield": model.jnt_springyield[joints],
        "body_gravcomp": model.body_gravcomp[chain.body_ids],
        "tendon_armature": model.tendon_armature,
        "tendon_damping": model.tendon_damping,
        "tendon_stiffness": model.tendon_stiffness,
        "actuator_armature": model.actuator_armature,
        "actuator_damping": model.actuator_damping,
        "opt.density": np.array([model.opt.density]),
        "opt.viscosity": np.array([model.opt.viscosity]),
    }
    found = [name for name, values in checks.items() if np.any(values)]
    if model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_INVDISCRETE:
        found.append("mjENBL_INVDISCRETE")
    if found:
        raise ValueError(
            "the symbolic dynamics writes rigid bodies, armature, linear joint damping and "
            f"springs only; this model also has {', '.join(found)} (nonzero), which "
            "mj_inverse would include"
        )
