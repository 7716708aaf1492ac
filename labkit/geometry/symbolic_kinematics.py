"""The Franka's kinematic chain in CasADi: the world frames of its bodies as SX of ``q``.

:func:`body_frames` writes the composition of :class:`~labkit.geometry.chain.KinematicChain`
term by term, body after body (parents first), on the SX joint angles ``q`` (7,)::

    R'_b = R_p(b) Q_b,          x'_b = x_p(b) + R_p(b) o_b          (offset)
    hinge:  R_b = R'_b Rot(a_b, θ),  x_b = x'_b + R'_b (j_b − Rot(a_b, θ) j_b)
    slide:  R_b = R'_b,              x_b = x'_b + R'_b a_b (0 − d₀)     (the fingers at slide 0)

with ``θ = q_j − θ₀`` (``θ₀``, ``d₀`` the joints' reference positions, ``qpos0``) and
``Rot`` Rodrigues' formula (:func:`axis_rotation`)

    Rot(a, θ) = cos θ I + sin θ [a]× + (1 − cos θ) a aᵀ.

The fixed offsets enter as constants (``casadi.DM``), so the only symbols are the seven
angles, and a zero of an axis or an anchor stays a structural zero: the Franka's joints
turn about their body ``z`` axes and sit at the body origins, so each ``Rot`` is the 2×2
block of ``cos θ`` and ``sin θ`` and the anchor term is left out. The arrays are the ones
the numpy batch kinematics of :mod:`~labkit.geometry.chain` runs on, so the two agree to
rounding (the tests compare both with MuJoCo's ``xpos`` and ``xmat``).

Why a module of its own: :class:`~labkit.geometry.symbolic.SymbolicArm` places its spheres
on these frames, and :mod:`labkit.trajopt.dynamics` turns its links with the same
:func:`axis_rotation`, one expression for both.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from labkit.geometry.chain import HINGE, SLIDE, KinematicChain

__all__ = ["axis_rotation", "body_frames"]


def axis_rotation(axis: np.ndarray, angle) -> ca.SX:
    """Rodrigues' rotation ``cos θ I + sin θ [a]× + (1 − cos θ) a aᵀ`` about the unit ``axis``
    (3×3 SX; the exact zeros of an axis along x, y or z stay zeros)."""
    cross = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    cos, sin = ca.cos(angle), ca.sin(angle)
    return cos * ca.DM(np.eye(3)) + sin * ca.DM(cross) + (1.0 - cos) * ca.DM(np.outer(axis, axis))


def body_frames(chain: KinematicChain, q) -> tuple[list, list]:
    """World positions (B SX (3, 1)) and rotations (B SX (3, 3)) of the bodies of ``chain``
    at the SX joint angles ``q`` (7, 1): the composition of the module docstring."""
    offset_rot = chain.offset_rot
    positions: list = []
    rotations: list = []
    for b in range(chain.nbody):
        parent = int(chain.parent[b])
        if parent < 0:
            r_parent, x_parent = ca.SX(ca.DM(chain.world_rot)), ca.SX(ca.DM(chain.world_pos))
        else:
            r_parent, x_parent = rotations[parent], positions[parent]
        r_offset = r_parent @ ca.DM(offset_rot[b])
        x_offset = x_parent + r_parent @ ca.DM(chain.offset_pos[b])
        kind = chain.joint_kind[b]
        if kind == HINGE:
            axis = chain.joint_axis[b] / np.linalg.norm(chain.joint_axis[b])
            angle = q[int(chain.joint_index[b])] - float(chain.joint_ref[b])
            turn = axis_rotation(axis, angle)
            rotation = r_offset @ turn
            anchor = ca.DM(chain.joint_pos[b])
            position = x_offset
            if chain.joint_pos[b].any():
                position = x_offset + r_offset @ (anchor - turn @ anchor)
        elif kind == SLIDE:
            # the fingers at slide 0, as chain.frames by default
            rotation = r_offset
            shift = ca.DM(chain.joint_axis[b] * -float(chain.joint_ref[b]))
            position = x_offset + r_offset @ shift
        else:
            rotation, position = r_offset, x_offset
        rotations.append(rotation)
        positions.append(position)
    return positions, rotations
