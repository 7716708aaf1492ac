"""The Franka's kinematic tree as plain arrays, and batch forward kinematics in numpy.

A :class:`KinematicChain` lists the bodies of the arm (``link0`` … ``link7``,
``hand``, the fingers), parents before children, with what MuJoCo's
``mj_kinematics`` needs to place them: per body ``b`` its parent ``p(b)``, the
fixed offset ``(o_b, Q_b)`` (``body_pos``, ``body_quat``) and at most one joint
(axis ``a_b`` and anchor ``j_b`` in the body frame, reference angle
``qpos0``). The world pose ``(x_b, R_b)`` of body ``b`` is

    R'_b = R_p(b) Q_b,          x'_b = x_p(b) + R_p(b) o_b          (offset)
    hinge:  R_b = R'_b Rot(a_b, θ),  x_b = x'_b + R'_b (j_b − Rot(a_b, θ) j_b)
    slide:  R_b = R'_b,              x_b = x'_b + R'_b a_b d

with ``θ`` (or ``d``) the joint coordinate minus its reference — the same
composition as MuJoCo, so :meth:`KinematicChain.frames` matches ``xpos`` and
``xmat`` to rounding (1e-15 measured, tested to 1e-9).

The arrays are backend-neutral on purpose: the same chain drives this numpy
forward kinematics and a symbolic (CasADi) one. Coordinates are the seven arm
joints followed by the finger slides (``coordinate_names``); :meth:`frames`
takes the arm joints and holds the slides at a value (default 0, closed).

Why numpy batches: a planner checks thousands of configurations per second;
one MuJoCo call per configuration costs ~11 µs of Python-to-C round trip,
while one vectorised pass places every body of N configurations at once.
The hot loop is one 4×4 matrix product per body (all configurations in one
BLAS call) and, for a hinge about the body ``z`` axis (all seven Franka
joints), one complex multiplication: the first two columns of ``R'_b`` as
``c₀ + i c₁`` times ``e^{−iθ}`` give the columns of ``R'_b Rz(θ)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from labkit.robots.arm import DOF
from labkit.validation import as_configurations, frozen

__all__ = ["KinematicChain", "FIXED", "HINGE", "SLIDE", "ARM_BODIES"]

#: joint kinds of :attr:`KinematicChain.joint_kind`
FIXED, HINGE, SLIDE = "fixed", "hinge", "slide"
#: the bodies of the arm, base to tip (the chain is this subtree of the model)
ARM_BODIES = (
    "link0",
    "link1",
    "link2",
    "link3",
    "link4",
    "link5",
    "link6",
    "link7",
    "hand",
    "left_finger",
    "right_finger",
)


def _quat_to_rot(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in MuJoCo's w, x, y, z order."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=float), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


@dataclass(frozen=True, eq=False)
class KinematicChain:
    """The arm's bodies (B of them, parents first) and joints as plain arrays.

    Attributes (``b`` indexes bodies of the chain, not MuJoCo body ids):

    - ``names`` (B,): body names; ``body_ids`` (B,): their MuJoCo ids.
    - ``parent`` (B,): index of the parent body in the chain, -1 for the world.
    - ``offset_pos`` (B, 3), ``offset_quat`` (B, 4) (w, x, y, z), ``offset_rot``
      (B, 3, 3): the fixed pose of the body in its parent's frame.
    - ``joint_kind`` (B,): ``"hinge"``, ``"slide"`` or ``"fixed"`` (welded).
    - ``joint_index`` (B,): the coordinate the joint reads (index into
      ``coordinate_names``; 0–6 are the arm joints), -1 when fixed.
    - ``joint_axis`` (B, 3), ``joint_pos`` (B, 3): axis and anchor in the body
      frame; ``joint_ref`` (B,): the coordinate at which the joint is at its
      offset pose (MuJoCo's ``qpos0``).
    - ``coordinate_names``: joint1 … joint7, then the finger slides.
    - ``world_pos`` (3,), ``world_rot`` (3, 3): the pose of the root's parent
      (the world frame: zero and identity).
    """

    names: tuple[str, ...]
    body_ids: np.ndarray
    parent: np.ndarray
    offset_pos: np.ndarray
    offset_quat: np.ndarray
    joint_kind: tuple[str, ...]
    joint_index: np.ndarray
    joint_axis: np.ndarray
    joint_pos: np.ndarray
    joint_ref: np.ndarray
    coordinate_names: tuple[str, ...]
    world_pos: np.ndarray
    world_rot: np.ndarray

    # ------------------------------------------------------------ building
    @classmethod
    def from_model(cls, model: mujoco.MjModel, bodies=ARM_BODIES) -> KinematicChain:
        """The chain of ``bodies`` (names, parents before children) of a compiled model."""
        ids = []
        for name in bodies:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if body < 0:
                valid = [model.body(b).name for b in range(model.nbody)]
                raise ValueError(f"the model has no body {name!r}; bodies: {', '.join(valid)}")
            ids.append(body)
        index = {body: k for k, body in enumerate(ids)}
        parent, kinds, joint_index = [], [], []
        axes, anchors, refs = [], [], []
        arm_joints = [f"joint{k}" for k in range(1, DOF + 1)]
        slides = []
        for k, body in enumerate(ids):
            mj_parent = int(model.body_parentid[body])
            if mj_parent in index:
                if index[mj_parent] >= k:
                    raise ValueError(f"body {bodies[k]!r} is listed before its parent")
                parent.append(index[mj_parent])
            elif k == 0 and mj_parent == 0:
                parent.append(-1)
            else:
                raise ValueError(
                    f"body {bodies[k]!r}: its parent {model.body(mj_parent).name!r} is not in the "
                    "chain (only the first body may hang from the world)"
                )
            njnt = int(model.body_jntnum[body])
            if njnt > 1:
                raise ValueError(f"body {bodies[k]!r} has {njnt} joints; the chain allows one")
            if njnt == 0:
                kinds.append(FIXED)
                joint_index.append(-1)
                axes.append(np.zeros(3))
                anchors.append(np.zeros(3))
                refs.append(0.0)
                continue
            joint = int(model.body_jntadr[body])
            jtype = int(model.jnt_type[joint])
            name = model.joint(joint).name
            if jtype == mujoco.mjtJoint.mjJNT_HINGE:
                kinds.append(HINGE)
                if name not in arm_joints:
                    raise ValueError(f"hinge {name!r} is not one of {', '.join(arm_joints)}")
                joint_index.append(arm_joints.index(name))
            elif jtype == mujoco.mjtJoint.mjJNT_SLIDE:
                kinds.append(SLIDE)
                slides.append(name)
                joint_index.append(DOF + len(slides) - 1)
            else:
                raise ValueError(f"joint {name!r} is neither a hinge nor a slide")
            axes.append(model.jnt_axis[joint])
            anchors.append(model.jnt_pos[joint])
            refs.append(model.qpos0[model.jnt_qposadr[joint]])
        coordinates = tuple(arm_joints) + tuple(slides)
        used = sorted(j for j in joint_index if 0 <= j < DOF)
        if used != list(range(DOF)):
            raise ValueError(f"the chain must contain each of {', '.join(arm_joints)} once")
        return cls(
            names=tuple(bodies),
            body_ids=frozen(ids, int),
            parent=frozen(parent, int),
            offset_pos=frozen(model.body_pos[ids]),
            offset_quat=frozen(model.body_quat[ids]),
            joint_kind=tuple(kinds),
            joint_index=frozen(joint_index, int),
            joint_axis=frozen(axes),
            joint_pos=frozen(anchors),
            joint_ref=frozen(refs),
            coordinate_names=coordinates,
            world_pos=frozen(np.zeros(3)),
            world_rot=frozen(np.eye(3)),
        )

    @classmethod
    def from_arm(cls, arm) -> KinematicChain:
        """The chain of a :class:`~labkit.robots.arm.FrankaArm` (``labkit.load_arm(...)``)."""
        return cls.from_model(arm.model)

    def __post_init__(self):
        # Precomputed, per body: the 4×4 offset, folded with the change of frame that
        # turns the joint into a rotation about z through the origin (identity for the
        # Franka), and the inverse change applied after the joint.
        nb = len(self.names)
        offsets = np.zeros((nb, 4, 4))
        offsets[:, :3, :3] = self.offset_rot
        offsets[:, :3, 3] = self.offset_pos
        offsets[:, 3, 3] = 1.0
        post = [None] * nb
        for b, kind in enumerate(self.joint_kind):
            if kind != HINGE:
                continue
            axis = self.joint_axis[b] / np.linalg.norm(self.joint_axis[b])
            anchor = self.joint_pos[b]
            if np.allclose(axis, [0, 0, 1], rtol=0, atol=1e-15) and not anchor.any():
                continue
            basis = _basis_with_z(axis)
            to_joint = np.eye(4)
            to_joint[:3, :3], to_joint[:3, 3] = basis, anchor
            back = np.eye(4)
            back[:3, :3], back[:3, 3] = basis.T, -basis.T @ anchor
            offsets[b] = offsets[b] @ to_joint
            post[b] = back
        object.__setattr__(self, "_offsets", offsets)
        object.__setattr__(self, "_post", tuple(post))
        world = np.zeros((3, 4))
        world[:, :3], world[:, 3] = self.world_rot, self.world_pos
        object.__setattr__(self, "_world", world)
        ref = np.zeros(DOF)
        for b, kind in enumerate(self.joint_kind):
            if kind == HINGE:
                ref[self.joint_index[b]] = self.joint_ref[b]
        object.__setattr__(self, "_ref", ref)

    # ---------------------------------------------------------- properties
    @property
    def nbody(self) -> int:
        return len(self.names)

    @property
    def offset_rot(self) -> np.ndarray:
        """(B, 3, 3) rotation matrices of :attr:`offset_quat`."""
        return _quat_to_rot(self.offset_quat)

    def index(self, name: str) -> int:
        """The chain index of body ``name``."""
        if name not in self.names:
            raise ValueError(f"no body {name!r} in the chain; bodies: {', '.join(self.names)}")
        return self.names.index(name)

    def moved_by(self) -> np.ndarray:
        """(B, 7) bool: whether arm joint ``j`` moves body ``b`` (joint of ``b`` or an ancestor)."""
        moved = np.zeros((self.nbody, DOF), dtype=bool)
        for b in range(self.nbody):
            p = self.parent[b]
            if p >= 0:
                moved[b] = moved[p]
            j = self.joint_index[b]
            if self.joint_kind[b] == HINGE:
                moved[b, j] = True
        return moved

    # ---------------------------------------------------------- kinematics
    def frames(self, qs, slides=None) -> tuple[np.ndarray, np.ndarray]:
        """World positions (N, B, 3) and rotations (N, B, 3, 3) of every body, for
        configurations ``qs`` (N, 7); the finger ``slides`` (per slide, or (N, slides))
        default to 0. Equal to MuJoCo's ``xpos``/``xmat`` at those coordinates."""
        qs = as_configurations(qs, DOF)
        transforms = self.transforms(qs, slides)
        return (
            transforms[..., 3].transpose(2, 0, 1).copy(),
            transforms[..., :3].transpose(2, 0, 1, 3).copy(),
        )

    def transforms(
        self, qs: np.ndarray, slides=None, out: np.ndarray | None = None, bodies: int | None = None
    ) -> np.ndarray:
        """Body poses as a (B, 3, N, 4) array: ``T[b, i, n]`` is row ``i`` of the 3×4 pose
        ``[R_b | x_b]`` at configuration ``n``, for a validated float array ``qs`` (N, 7).

        Each body's block is contiguous, so its rows form one (3N, 4) matrix: a child's
        offset is one matrix product for all configurations, and the points rigid in
        body ``b`` are ``T[b].reshape(3N, 4) @ [p; 1]``, coordinate-major (x of every
        configuration, then y, then z). ``out`` (a C-contiguous (B, 3, N, 4) float
        array) avoids an allocation in hot loops; with ``bodies`` only the first
        ``bodies`` bodies are placed.
        """
        n = len(qs)
        nb = self.nbody if bodies is None else int(bodies)
        if out is None:
            out = np.empty((self.nbody, 3, n, 4))
        rows = out.reshape(self.nbody, 3 * n, 4)
        # columns 0 + 1j * 1 of every rotation, as complex numbers (B, 3, N)
        columns = out.view(np.complex128)[..., 0]
        # e^{-iθ} of the seven joints (7, N); float64 cos and sin cost ~10 ns each here,
        # a large single item of the pass at N = 256 (measured)
        angles = (qs - self._ref).T
        phase = np.empty(angles.shape, dtype=np.complex128)
        np.cos(angles, out=phase.real)
        np.sin(angles, out=phase.imag)
        np.negative(phase.imag, out=phase.imag)
        slide_values = self._slides(slides, n)
        for b in range(nb):
            p = self.parent[b]
            if p < 0:
                out[b] = (self._world @ self._offsets[b])[:, None, :]
            else:
                np.matmul(rows[p], self._offsets[b], out=rows[b])
            kind = self.joint_kind[b]
            if kind == HINGE:
                np.multiply(columns[b], phase[self.joint_index[b]], out=columns[b])
                if self._post[b] is not None:
                    rows[b] = rows[b] @ self._post[b]
            elif kind == SLIDE and slide_values is not None:
                k = self.joint_index[b] - DOF
                shift = out[b, :, :, :3] @ self.joint_axis[b]  # (3, N)
                out[b, :, :, 3] += shift * slide_values[:, k]
        return out

    def _slides(self, slides, n: int) -> np.ndarray | None:
        """Slide displacements (N, slides) from the reference, or None when all are zero."""
        count = len(self.coordinate_names) - DOF
        ref = self._slide_ref()
        if slides is None:
            return None if not ref.any() else np.broadcast_to(-ref, (n, count))
        values = np.asarray(slides, dtype=float)
        if values.shape == (count,):
            values = np.broadcast_to(values, (n, count))
        if values.shape != (n, count) or not np.isfinite(values).all():
            raise ValueError(
                f"slides must be {count} finite numbers or an ({n}, {count}) array, "
                f"got shape {values.shape}"
            )
        return values - ref

    def _slide_ref(self) -> np.ndarray:
        count = len(self.coordinate_names) - DOF
        ref = np.zeros(count)
        for b, kind in enumerate(self.joint_kind):
            if kind == SLIDE:
                ref[self.joint_index[b] - DOF] = self.joint_ref[b]
        return ref


def _basis_with_z(axis: np.ndarray) -> np.ndarray:
    """An orthonormal right-handed basis (columns) whose third column is ``axis``."""
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(axis, x), axis])
