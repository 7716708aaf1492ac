"""Kinematic boxes Ψ_i: where each foot may be, relative to the body.

The SRB has no legs; a leg's reach becomes a box in the body frame that each foot must stay
in,

    −h_i ≤ R(θ)ᵀ (r_i − c) − p_i ≤ h_i,

``p_i`` the box's centre (the stand's foot, relative to the CoM), ``h_i`` its half sizes.
:meth:`KinematicBoxes.from_quadruped` sizes them from the lab's quadruped: the leg length
L (hip-pitch axis to the foot), a foot between 0.70 L and 0.95 L below the hip-pitch axis
(a straight leg has no push left; a folded one no force), and sideways as far as a
0.95 L-long leg reaches at the bottom of the box, 85 % of it forward and backward, 50 %
sideways (so that left and right boxes stay apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labkit.cito.algebra import concat, dot, is_symbolic
from labkit.cito.model import SrbModel, rotation

__all__ = ["KinematicBoxes"]


@dataclass(frozen=True, eq=False)
class KinematicBoxes:
    """``centres`` (4, 3) and ``half_sizes`` (4, 3), body frame relative to the CoM (m)."""

    centres: np.ndarray
    half_sizes: np.ndarray

    def __post_init__(self):
        centres = np.array(self.centres, dtype=float)
        half = np.array(self.half_sizes, dtype=float)
        if centres.shape != (4, 3) or half.shape != (4, 3):
            raise ValueError(
                f"centres and half_sizes must be (4, 3), got {centres.shape} and {half.shape}"
            )
        if np.any(half <= 0):
            raise ValueError("half_sizes must be positive")
        for name, value in (("centres", centres), ("half_sizes", half)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    @classmethod
    def from_quadruped(cls, model: SrbModel, robot=None) -> KinematicBoxes:
        """The boxes of the module docstring for the lab's quadruped at its stand pose."""
        import mujoco

        from labkit.robots.quadruped import Quadruped, load_quadruped

        robot = load_quadruped() if robot is None else robot
        if not isinstance(robot, Quadruped):
            raise TypeError(f"robot must be a labkit Quadruped, got {type(robot).__name__}")
        data = robot._kinematics()
        centre, body = robot.com_position(), robot.base_rotation()
        feet = robot.foot_positions()
        # the hip-pitch axis: the thigh body's origin (the HFE joint sits there)
        thighs = np.array(
            [
                data.xpos[mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_thigh")]
                for leg in robot.leg_names
            ]
        )
        shank = np.array([robot.model.body(f"{leg}_shank").pos for leg in robot.leg_names])
        site = np.array([robot.model.site_pos[s] for s in robot.foot_sites])
        length = np.linalg.norm(shank, axis=1) + np.linalg.norm(site, axis=1)  # (4,)
        hips = (thighs - centre) @ body  # body frame, relative to the CoM
        nominal = (feet - centre) @ body
        top, bottom = hips[:, 2] - 0.70 * length, hips[:, 2] - 0.95 * length
        reach = np.sqrt(length**2 - (0.95 * length) ** 2)
        centres = np.column_stack([nominal[:, 0], nominal[:, 1], (top + bottom) / 2])
        half = np.column_stack([0.85 * reach, 0.5 * reach, (top - bottom) / 2])
        del model  # the boxes are the robot's; the model fixes the frame (CoM, body axes)
        return cls(centres=centres, half_sizes=half)

    def rows(self, x):
        """(24,) values that must be ≥ 0 at state ``x`` (36,): for each foot, h − d and h + d
        with d = R(θ)ᵀ(r_i − c) − p_i (numpy or CasADi)."""
        c, rt = x[0:3], rotation(x[3:6]).T
        parts = []
        for i in range(4):
            d = dot(rt, x[12 + 3 * i : 15 + 3 * i] - c) - self.centres[i]
            parts += [self.half_sizes[i] - d, self.half_sizes[i] + d]
        return concat(*parts) if is_symbolic(x) else np.concatenate(parts)

    def outside(self, states: np.ndarray) -> np.ndarray:
        """(K, 4): how far (m) each foot is outside its box at each of ``states`` (K, 36),
        0 inside (the largest violated row of :meth:`rows`)."""
        states = np.asarray(states, dtype=float)
        rows = np.array([self.rows(s).reshape(4, 6) for s in states])
        return np.maximum(-rows.min(axis=2), 0.0)

    def violation(self, states: np.ndarray) -> float:
        """The largest distance (m) a foot is outside its box over ``states`` (K, 36)."""
        return float(self.outside(states).max())
