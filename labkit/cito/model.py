"""The single-rigid-body (SRB) model of the quadruped: its parameters and its rotations.

The whole robot as one rigid body of mass ``m`` and inertia ``I_B`` (about its centre of mass,
in body axes) driven by four foot forces. State and input of notebook 06:

    x = [c, θ, ċ, ω, r₁…r₄, ṙ₁…ṙ₄]  (3 + 3 + 3 + 3 + 12 + 12 = 36),
    u = [f₁…f₄, r̈₁…r̈₄]              (12 + 12 = 24),

``c`` the centre of mass (world), ``θ = (yaw ψ, pitch ϑ, roll φ)`` the Z-Y-X Euler angles of
the body, ``ω`` its angular velocity in world axes, ``r_i`` the feet (world), ``f_i`` the
forces the ground puts on them. The dynamics (written in the exercise, not here):

    c̈ = Σ f_i / m + g,   ω̇ = I_W⁻¹ (Σ (r_i − c) × f_i − ω × I_W ω),   θ̇ = T(θ) ω,
    I_W = R I_B Rᵀ.

This module gives what the dynamics need and nothing to learn: :class:`SrbModel` (mass,
inertia, gravity, the nominal feet relative to the CoM) read from the lab's quadruped, and
:func:`rotation` and :func:`euler_rates` for numpy arrays and CasADi symbols alike (CasADi's
``SX``/``MX`` build the optimisation problem; numpy checks its result).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi
import numpy as np

from labkit.cito.algebra import is_symbolic
from labkit.returns import register_return_type

__all__ = ["SrbModel", "euler_rates", "rotation", "rotation_to_euler"]


def _backend(*values):
    """numpy, or casadi where any value is a CasADi object."""
    return casadi if is_symbolic(*values) else np


def _build(ops, rows):
    if ops is np:
        return np.array(rows, dtype=float)
    return ops.vertcat(*[ops.horzcat(*row) for row in rows])


def _angles(euler):
    if is_symbolic(euler):
        return euler[0], euler[1], euler[2]
    euler = np.asarray(euler, dtype=float)
    if euler.shape != (3,):
        raise ValueError(f"euler must be (yaw, pitch, roll), shape (3,), got {euler.shape}")
    return float(euler[0]), float(euler[1]), float(euler[2])


def rotation(euler):
    """R = R_z(ψ) R_y(ϑ) R_x(φ) (3, 3) for ``euler`` = (yaw ψ, pitch ϑ, roll φ): body → world."""
    ops = _backend(euler)
    yaw, pitch, roll = _angles(euler)
    cy, sy = ops.cos(yaw), ops.sin(yaw)
    cp, sp = ops.cos(pitch), ops.sin(pitch)
    cr, sr = ops.cos(roll), ops.sin(roll)
    return _build(
        ops,
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ],
    )


def euler_rates(euler):
    """T(θ) (3, 3) with ``θ̇ = T(θ) ω``, ω the angular velocity in world axes.

    From ``ω = ψ̇ e_z + ϑ̇ R_z e_y + φ̇ R_z R_y e_x = E(θ) θ̇``, T = E⁻¹; singular at pitch
    ±90° (the Z-Y-X angles' gimbal lock), far from anything a walking robot does.
    """
    ops = _backend(euler)
    yaw, pitch, _ = _angles(euler)
    cy, sy = ops.cos(yaw), ops.sin(yaw)
    cp, tp = ops.cos(pitch), ops.tan(pitch)
    return _build(
        ops,
        [
            [cy * tp, sy * tp, 1.0],
            [-sy, cy, 0.0],
            [cy / cp, sy / cp, 0.0],
        ],
    )


def rotation_to_euler(matrix) -> np.ndarray:
    """(yaw, pitch, roll) of a rotation matrix (numpy), the inverse of :func:`rotation` for
    pitch within ±90°."""
    r = np.asarray(matrix, dtype=float)
    if r.shape != (3, 3):
        raise ValueError(f"matrix must be a (3, 3) rotation, got shape {r.shape}")
    pitch = np.arcsin(np.clip(-r[2, 0], -1.0, 1.0))
    return np.array([np.arctan2(r[1, 0], r[0, 0]), pitch, np.arctan2(r[2, 1], r[2, 2])])


@dataclass(frozen=True, eq=False)
class SrbModel:
    """The single rigid body: ``mass`` (kg), ``inertia`` I_B (3, 3) about the CoM in body
    axes (kg m²), ``gravity`` (3,) (m/s²), and ``feet`` (4, 3): the stand pose's feet relative
    to the CoM in body axes (m), legs ``LF, RF, LH, RH``; ``foot_radius`` (m), the sole below
    a foot's centre."""

    mass: float
    inertia: np.ndarray
    gravity: np.ndarray
    feet: np.ndarray
    foot_radius: float = 0.03

    def __post_init__(self):
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"mass must be a positive number of kg, got {self.mass!r}")
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T, atol=1e-9):
            raise ValueError(f"inertia must be a symmetric (3, 3) matrix, got {inertia!r}")
        if np.linalg.eigvalsh(inertia).min() <= 0:
            raise ValueError("inertia must be positive definite")
        gravity = np.asarray(self.gravity, dtype=float)
        feet = np.asarray(self.feet, dtype=float)
        if gravity.shape != (3,) or feet.shape != (4, 3):
            raise ValueError(
                f"gravity must be (3,) and feet (4, 3), got {gravity.shape} and {feet.shape}"
            )
        for name, value in (("inertia", inertia), ("gravity", gravity), ("feet", feet)):
            value = value.copy()
            value.flags.writeable = False
            object.__setattr__(self, name, value)
        object.__setattr__(self, "mass", float(self.mass))

    @classmethod
    def from_quadruped(cls, robot=None) -> SrbModel:
        """The lab's quadruped at its stand pose (``labkit.load_quadruped()`` by default): its
        total mass, the composite inertia of all its bodies about the CoM
        (``Quadruped.base_inertia``), the model's gravity, and the feet relative to the CoM."""
        from labkit.robots.quadruped import Quadruped, load_quadruped

        robot = load_quadruped() if robot is None else robot
        if not isinstance(robot, Quadruped):
            raise TypeError(f"robot must be a labkit Quadruped, got {type(robot).__name__}")
        centre = robot.com_position()
        body = robot.base_rotation()
        feet = (robot.foot_positions() - centre) @ body  # rows: Rᵀ (r − c)
        return cls(
            mass=robot.total_mass,
            inertia=robot.base_inertia(),
            gravity=np.array(robot.model.opt.gravity),
            feet=feet,
        )

    def world_inertia(self, euler):
        """I_W = R I_B Rᵀ at the orientation ``euler`` (numpy or CasADi)."""
        r = rotation(euler)
        return r @ self.inertia @ r.T

    def stand_state(self, height: float = 0.5) -> np.ndarray:
        """The state (36,) of the body at rest, level, its CoM ``height`` m above the origin
        and its feet where the stand puts them."""
        centre = np.array([0.0, 0.0, float(height)])
        return np.concatenate([centre, np.zeros(9), (centre + self.feet).ravel(), np.zeros(12)])

    @property
    def weight(self) -> float:
        """m ‖g‖ (N): the total normal force that holds the body up."""
        return self.mass * float(np.linalg.norm(self.gravity))


# A model crosses the worker's wire when a submission's function passes it to one of the
# grader's (srb_step handing it to the grader's srb_dynamics); its constructor checks it.
register_return_type(
    SrbModel,
    "srb_model",
    lambda m: (m.mass, m.inertia, m.gravity, m.feet, m.foot_radius),
    lambda mass, inertia, gravity, feet, radius: SrbModel(mass, inertia, gravity, feet, radius),
)
