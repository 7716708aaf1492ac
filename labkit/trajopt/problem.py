"""A Franka trajectory problem: the discrete trajectory model, the goal region and the limits.

The discrete trajectory model (the contract the optimisers and the grader share)
-----------------------------------------------------------------------------
A trajectory is ``N + 1`` knots ``q_0 … q_N`` (an array of shape (N+1, 7)) at the times
``t_k = k·dt``, ``dt = T / N``. Between two knots the arm moves along the straight line in
joint space at constant velocity, so on interval ``k = 0 … N−1``

    v_k = (q_{k+1} − q_k) / dt.

At the knots the velocities and accelerations are central differences,

    q̇_k = (q_{k+1} − q_{k−1}) / (2 dt),    q̈_k = (q_{k+1} − 2 q_k + q_{k−1}) / dt²,

and the arm rests before ``t_0`` and after ``t_N``: the knots are padded with
``q_{−1} = q_0`` and ``q_{N+1} = q_N``, so both are defined at every knot ``k = 0 … N``
(at ``k = 0``: ``q̇_0 = (q_1 − q_0) / (2 dt)`` and ``q̈_0 = (q_1 − q_0) / dt²``, the start-up
from rest; likewise the stop at ``k = N``). :func:`finite_differences` computes both.

The joint torques are the inverse dynamics at the knots, ``τ_k = ID(q_k, q̇_k, q̈_k)``
(MuJoCo's ``mj_inverse`` through :meth:`~labkit.robots.base.Robot.inverse_dynamics`:
``M(q) q̈ + c(q, q̇) − τ_passive``, contacts off), checked at every knot ``k = 0 … N``;
the torque rates are ``(τ_{k+1} − τ_k) / dt`` for ``k = 0 … N−1``. A trajectory is valid
when ``q_0`` is the start, ``q_N`` lies in the :class:`GoalRegion`, every knot is within
the joint limits, every ``|v_k|``, ``|τ_k|`` and torque rate within its limit, joint by
joint, and the straight segments between the knots are collision-free
(:func:`~labkit.trajopt.verify.verify_trajectory` checks them at 10 points per interval).

Why this model: it is the one a transcription writes as constraints on the knots alone
(IPOPT, SCP) and the one CHOMP's and STOMP's finite-difference smoothness costs use, so
what an optimiser enforces is exactly what the grader re-checks; the padding makes the
start and the stop from rest cost torque like every other knot instead of being free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from labkit.robots.arm import DOF
from labkit.validation import as_array, as_configuration, format_q, frozen, whole

if TYPE_CHECKING:
    from labkit.robots.arm import FrankaArm
    from labkit.robots.scenes import Obstacle

__all__ = [
    "GoalRegion",
    "TORQUE_RATE_LIMIT",
    "TrajectoryProblem",
    "finite_differences",
    "interval_velocities",
    "joint_label",
    "penetrations",
]

#: the Franka's published joint torque rate limit, N·m/s, the same for every joint
TORQUE_RATE_LIMIT = 1000.0


def joint_label(arm: FrankaArm, j: int) -> str:
    """How messages name joint ``j``: the model's joint name and the index into ``q``."""
    return f"{arm.joint_names[j]} (q[{j}])"


def penetrations(arm: FrankaArm, q) -> dict[tuple[str, str], float]:
    """The penetrating geom pairs of the arm at ``q`` and how deep (m, positive), robot geom
    first (MuJoCo's contacts: :meth:`~labkit.robots.arm.FrankaArm.contacts`)."""
    obstacles = set(arm.obstacle_names())
    pairs: dict[tuple[str, str], float] = {}
    for a, b, dist in arm.contacts(q):
        pair = (b, a) if a in obstacles else (a, b)
        pairs[pair] = max(pairs.get(pair, 0.0), -dist)
    return pairs


def _knots_array(positions, name: str = "positions") -> np.ndarray:
    """``positions`` as a finite float (N+1, dof) array with N >= 1, or a ValueError."""
    try:
        array = np.array(positions, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be an (N+1, dof) array of numbers") from error
    if array.ndim != 2 or len(array) < 2:
        raise ValueError(
            f"{name} must have shape (N+1, dof) with at least 2 knots, got shape {array.shape}"
        )
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return array


def _positive_time_step(dt) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    return dt


def interval_velocities(positions, dt: float) -> np.ndarray:
    """``v_k = (q_{k+1} − q_k) / dt``, shape (N, dof): the constant velocity on each interval."""
    positions = _knots_array(positions)
    return np.diff(positions, axis=0) / _positive_time_step(dt)


def finite_differences(positions, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Knot velocities and accelerations (each (N+1, dof)) of knots ``positions`` (N+1, dof).

    Central differences on the knots padded with ``q_{−1} = q_0`` and ``q_{N+1} = q_N``
    (the arm rests before and after; see the module docstring):
    ``q̇_k = (q_{k+1} − q_{k−1}) / (2 dt)``, ``q̈_k = (q_{k+1} − 2 q_k + q_{k−1}) / dt²``.
    """
    positions = _knots_array(positions)
    dt = _positive_time_step(dt)
    padded = np.concatenate([positions[:1], positions, positions[-1:]])
    velocities = (padded[2:] - padded[:-2]) / (2 * dt)
    accelerations = (padded[2:] - 2 * padded[1:-1] + padded[:-2]) / dt**2
    return velocities, accelerations


def _direction(vector: np.ndarray) -> str:
    """``+x``, ``−z``, ... for a unit axis vector."""
    j = int(np.argmax(np.abs(vector)))
    return ("+" if vector[j] > 0 else "−") + "xyz"[j]


@dataclass(frozen=True, eq=False)
class GoalRegion:
    """The end-effector poses that count as reaching the goal.

    The ``ee`` site's position ``p`` must lie in the axis-aligned box
    ``|p − centre| ≤ half_extents`` (metres, per axis); with ``axis`` given, the hand's
    approach axis ``z`` (the site's z axis, ``arm.fk(q)[1][:, 2]``) must also be within
    ``angle`` radians of it: ``z · a ≥ cos(angle)`` for the unit vector ``a`` along
    ``axis``. A box rather than a point because a trajectory optimiser meets a
    point goal only to its solver's tolerance, and a grader that compares a pose to a
    point needs a tolerance anyway; the box makes that tolerance part of the task.

    An optimiser needs :attr:`centre`, :attr:`half_extents` (or :attr:`lower` /
    :attr:`upper`), :attr:`unit_axis` and :attr:`cos_angle`.
    """

    centre: np.ndarray
    half_extents: np.ndarray
    axis: np.ndarray | None = None
    angle: float | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "centre", frozen(as_array(self.centre, "GoalRegion.centre", (3,))))
        half = frozen(as_array(self.half_extents, "GoalRegion.half_extents", (3,)))
        if np.any(half <= 0):
            raise ValueError(
                f"GoalRegion.half_extents must be positive (metres), got {half.tolist()}"
            )
        set_(self, "half_extents", half)
        if (self.axis is None) != (self.angle is None):
            raise ValueError(
                "GoalRegion needs both axis and angle (the approach direction and how far the "
                "hand may tilt from it), or neither"
            )
        if self.axis is not None:
            axis = frozen(as_array(self.axis, "GoalRegion.axis", (3,)))
            if not np.linalg.norm(axis) > 1e-9:
                raise ValueError(f"GoalRegion.axis must be a non-zero vector, got {axis.tolist()}")
            angle = float(self.angle)
            if not (math.isfinite(angle) and 0 < angle <= math.pi):
                raise ValueError(f"GoalRegion.angle must be in (0, π] radians, got {self.angle!r}")
            set_(self, "axis", axis)
            set_(self, "angle", angle)

    # ------------------------------------------------------- for optimisers
    @property
    def lower(self) -> np.ndarray:
        """The box's lower corner ``centre − half_extents``."""
        return self.centre - self.half_extents

    @property
    def upper(self) -> np.ndarray:
        """The box's upper corner ``centre + half_extents``."""
        return self.centre + self.half_extents

    @property
    def unit_axis(self) -> np.ndarray | None:
        """``axis`` normalised (None without an orientation condition)."""
        return None if self.axis is None else self.axis / np.linalg.norm(self.axis)

    @property
    def cos_angle(self) -> float | None:
        """``cos(angle)``: the least ``z · unit_axis`` allowed (None without ``axis``)."""
        return None if self.angle is None else math.cos(self.angle)

    # ---------------------------------------------------------------- check
    def excess(self, position) -> np.ndarray:
        """How far ``position`` (3,) is outside the box along each axis, metres (0 inside)."""
        offset = np.asarray(position, dtype=float) - self.centre
        return np.maximum(np.abs(offset) - self.half_extents, 0.0)

    def violation(self, arm: FrankaArm, q) -> str | None:
        """Why the hand at ``q`` is not in the goal region, as a sentence; None if it is."""
        position, rotation = arm.fk(q)
        reasons = []
        offset = position - self.centre
        excess = self.excess(position)
        beyond = [
            f"{100 * excess[j]:.1f} cm{' beyond the goal box' if not n else ''} in "
            f"{'+' if offset[j] > 0 else '−'}{'xyz'[j]}"
            for n, j in enumerate(np.flatnonzero(excess > 0))
        ]
        if beyond:
            reasons.append(
                f"the hand is {' and '.join(beyond)} (ee site at {format_q(position)}, box "
                f"{format_q(self.lower)} to {format_q(self.upper)})"
            )
        if self.axis is not None:
            approach = rotation[:, 2]
            cosine = float(np.clip(approach @ self.unit_axis, -1.0, 1.0))
            if cosine < self.cos_angle:
                tilt = math.degrees(math.acos(cosine))
                reasons.append(
                    f"the hand's approach axis {format_q(approach)} is {tilt:.1f}° from the goal "
                    f"axis {format_q(self.unit_axis)} ({_direction(self.unit_axis)}), more than "
                    f"the {math.degrees(self.angle):.1f}° allowed"
                )
        return "; ".join(reasons) if reasons else None

    def contains(self, arm: FrankaArm, q) -> bool:
        """Whether the hand at ``q`` is in the goal region."""
        return self.violation(arm, q) is None


def _limits(value, default: np.ndarray, what: str, unit: str) -> np.ndarray:
    """A per-joint limit vector (7,) from ``value`` (None: ``default``; a number: every joint)."""
    raw = default if value is None else value
    try:
        array = np.broadcast_to(np.array(raw, dtype=float), (7,)).copy()
    except (TypeError, ValueError) as error:
        raise ValueError(f"{what} must be one number or 7 numbers ({unit}), got {raw!r}") from error
    if not (np.isfinite(array).all() and np.all(array > 0)):
        raise ValueError(f"{what} must be positive and finite ({unit}), got {array.tolist()}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class TrajectoryProblem:
    """Move the Franka from ``start`` at rest into the ``goal`` region, at rest, in ``duration``.

    The trajectory is ``knots + 1`` knots ``dt = duration / knots`` apart (the model of
    the module docstring). Limits are per joint: ``velocity_limits`` (rad/s, default
    ``arm.velocity_limits``), ``torque_limits`` (N·m, default ``arm.torque_limits``),
    ``torque_rate_limits`` (N·m/s, default :data:`TORQUE_RATE_LIMIT` for every joint);
    the joint limits are ``arm.lower`` and ``arm.upper``. A number for a limit applies to
    every joint. The constructor checks everything and raises a ``ValueError`` that
    says what was expected; :meth:`from_scene` loads the arm too.
    """

    arm: FrankaArm
    start: np.ndarray
    goal: GoalRegion
    duration: float
    knots: int = 50
    velocity_limits: np.ndarray | None = None
    torque_limits: np.ndarray | None = None
    torque_rate_limits: np.ndarray | None = None
    name: str = "trajectory"

    def __post_init__(self):
        set_ = object.__setattr__
        arm = self.arm
        if not hasattr(arm, "inverse_dynamics") or getattr(arm, "ndof", None) != DOF:
            raise ValueError(
                f"arm must be a labkit FrankaArm (labkit.load_arm), got {type(arm).__name__}"
            )
        if not isinstance(self.goal, GoalRegion):
            raise ValueError(
                f"goal must be a labkit.trajopt.problem.GoalRegion, got {type(self.goal).__name__}"
            )
        set_(self, "knots", whole(self.knots, "knots (intervals of the trajectory)", 2))
        try:
            duration = float(self.duration)
        except (TypeError, ValueError) as error:
            raise ValueError(f"duration must be seconds, got {self.duration!r}") from error
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
        set_(self, "duration", duration)
        for what, default, unit in (
            ("velocity_limits", arm.velocity_limits, "rad/s"),
            ("torque_limits", arm.torque_limits, "N·m"),
            ("torque_rate_limits", TORQUE_RATE_LIMIT, "N·m/s"),
        ):
            set_(self, what, _limits(getattr(self, what), default, what, unit))
        start = as_configuration(self.start, 7, "start")
        start.setflags(write=False)
        set_(self, "start", start)
        outside = np.flatnonzero((start < arm.lower) | (start > arm.upper))
        if len(outside):
            j = int(outside[0])
            raise ValueError(
                f"start {format_q(start)} is outside the joint limits: {joint_label(arm, j)} = "
                f"{start[j]:.4g} rad is not in [{arm.lower[j]:.4g}, {arm.upper[j]:.4g}]"
            )
        if arm.in_collision(start):
            pairs = [
                f"{a}–{b} ({1000 * depth:.1f} mm deep)"
                for (a, b), depth in sorted(penetrations(arm, start).items())
            ]
            raise ValueError(
                f"start {format_q(start)} is in collision: {', '.join(pairs) or 'geoms touch'}"
            )
        # The arm rests at the start: holding it there must be possible at all.
        gravity = arm.gravity_torques(start)
        over = np.flatnonzero(np.abs(gravity) > self.torque_limits)
        if len(over):
            j = int(over[0])
            raise ValueError(
                f"the arm cannot rest at start: {joint_label(arm, j)} needs "
                f"{gravity[j]:.1f} N·m against gravity, beyond its {self.torque_limits[j]:g} N·m "
                "limit"
            )

    @classmethod
    def from_scene(
        cls,
        scene: str,
        start,
        goal: GoalRegion,
        duration: float,
        obstacles: tuple[Obstacle, ...] | list[Obstacle] = (),
        **options,
    ) -> TrajectoryProblem:
        """A problem in the Franka ``scene`` with extra ``obstacles`` (see
        :func:`labkit.load_arm`); ``options`` are the other fields (``knots``, limits, ``name``)."""
        from labkit.robots.arm import load_arm

        options.setdefault("name", scene)
        return cls(load_arm(scene, obstacles), start, goal, duration, **options)

    # ------------------------------------------------------------ properties
    @property
    def dt(self) -> float:
        """The time between knots, ``duration / knots`` (s)."""
        return self.duration / self.knots

    @property
    def times(self) -> np.ndarray:
        """The knot times ``t_k = k·dt`` (N+1,)."""
        return np.linspace(0.0, self.duration, self.knots + 1)

    @property
    def lower(self) -> np.ndarray:
        """The lower joint limits (rad)."""
        return self.arm.lower

    @property
    def upper(self) -> np.ndarray:
        """The upper joint limits (rad)."""
        return self.arm.upper

    @property
    def shape(self) -> tuple[int, int]:
        """The shape of a trajectory's knot array, ``(knots + 1, 7)``."""
        return (self.knots + 1, 7)

    def straight_line(self, end, start=None) -> np.ndarray:
        """Knots (N+1, 7) along the straight joint-space line from ``start`` (default the
        problem's) to ``end`` with the quintic time profile
        ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``, ``τ = t / T``: rest to rest with zero acceleration
        at both ends, the usual first guess of an optimiser (collisions not considered)."""
        start = self.start if start is None else as_configuration(start, 7, "start")
        end = as_configuration(end, 7, "end")
        tau = np.linspace(0.0, 1.0, self.knots + 1)
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        return start + s[:, None] * (end - start)

    # ------------------------------------------------------------- dynamics
    def torques(self, positions) -> np.ndarray:
        """``τ_k = ID(q_k, q̇_k, q̈_k)`` at every knot (N+1, 7), N·m (module docstring)."""
        positions = self.check_positions(positions)
        velocities, accelerations = finite_differences(positions, self.dt)
        return self.arm.inverse_dynamics_batch(positions, velocities, accelerations)

    def check_positions(self, positions, name: str = "positions") -> np.ndarray:
        """``positions`` as a finite float array of shape ``(knots + 1, 7)``, or a ValueError."""
        array = _knots_array(positions, name)
        if array.shape != self.shape:
            raise ValueError(
                f"{name} must have shape {self.shape} ({self.knots + 1} knots of 7 joint "
                f"angles), got shape {array.shape}"
            )
        return array

    def __repr__(self) -> str:
        return (
            f"TrajectoryProblem({self.name!r}, start={format_q(self.start)}, knots={self.knots}, "
            f"duration={self.duration:g} s)"
        )
