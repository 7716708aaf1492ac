"""2-D motions on the Franka: drawing on a plane, runs from perturbed starts, and the
correspondence problem.

A learned dynamical system ``ẋ = f(x)`` lives in the 2-D coordinates of its demonstrations
(the LASA shapes: millimetres, target at the origin). To run it on the arm:

* :class:`DrawingPlane` maps plane coordinates ``(x, y)`` (mm) to hand positions
  ``p = o + s (x u + y v)`` (m) on a plane of the workspace (origin ``o``, orthonormal axes
  ``u``, ``v``, scale ``s`` m per mm) and back, ``(x, y) = (p − o)·[u v] / s``; the pen (the
  ``ee`` site's z axis) points at the plane along ``−n``, ``n = u × v``, at a fixed rotation.
* :func:`drive_hand` closes the loop on the simulated, position-controlled arm
  (:func:`labkit.reactive.simulate`, MuJoCo at 1 kHz): every control period ``Δt`` it reads the
  joint angles, computes the hand position, projects it on the plane, asks the field for a
  velocity and commands the hand twist

      v = s (f_x u + f_y v) − k_n ((p − o)·n) n,     ω = k_R e_R(R, R*),

  the field's velocity plus corrections that hold the hand on the plane and its orientation
  (``e_R = ½ Σ_i r_i × r_i*``, the rotation vector from ``R`` to ``R*`` for small errors).
  Differential IK turns the twist into joint velocities, ``q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ [v; ω]``
  (damped least squares on MuJoCo's Jacobian), with the joints that are at a limit and would
  go further taken out. The field is the feedback in the plane: the arm is never told where
  the ideal path is, and :class:`HandRun` compares the two.
* :func:`closest_motion` is the correspondence problem: the Franka joint path that comes
  closest to a demonstrated hand path under a metric — a weighted sum of position error,
  direction error of the path's tangent, posture error and orientation error, one bounded
  least-squares problem per sample (scipy ``least_squares``, bounds = joint limits) warm-started
  from the previous one. A demonstration by a body with other kinematics (:class:`HumanArm`,
  longer links) or a shape scaled beyond the reach (:func:`scaled`) has no exact solution: the
  residual says by how much, sample by sample.

The metrics of "what to imitate" between two motions (same target, direction, speed, posture)
are plain array functions in :mod:`labkit.imitation.what_to_imitate`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from labkit.imitation.dynamical_system import integrate
from labkit.imitation.what_to_imitate import direction_error
from labkit.reactive.loop import ACCELERATION_LIMITS, simulate
from labkit.robots.arm import FrankaArm
from labkit.validation import positive

__all__ = [
    "Correspondence",
    "DrawingPlane",
    "Field",
    "HandRun",
    "HumanArm",
    "Weights",
    "closest_motion",
    "drive_hand",
    "drive_hands",
    "perturbed_starts",
    "reach_pose",
    "rotation_error",
    "scaled",
]

#: a learned dynamical system: (n, 2) positions (mm) -> (n, 2) velocities (mm/s), vectorised
Field = Callable[[np.ndarray], np.ndarray]


# ------------------------------------------------------------------- inputs
def _vector(value, length: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (length,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be {length} finite numbers, got {value!r}")
    return array


def _points(value, width: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim == 0 or array.shape[-1] != width or not np.all(np.isfinite(array)):
        raise ValueError(
            f"{name} must be finite numbers of shape (..., {width}), got shape {array.shape}"
        )
    return array


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


def _check_arm(arm) -> FrankaArm:
    if not isinstance(arm, FrankaArm):
        raise TypeError(f"arm must be a labkit.FrankaArm (labkit.load_arm()), got {type(arm)}")
    return arm


# -------------------------------------------------------------------- plane
@dataclass(frozen=True, eq=False)
class DrawingPlane:
    """A plane of the Franka's workspace on which 2-D data (mm) are drawn (module docstring).

    ``origin`` (m) is where the data's origin (a LASA shape's target) goes; ``u`` and ``v``
    are orthonormal world directions of the data's x and y axes; ``scale`` is metres per data
    unit (1e-3: a millimetre of data is a millimetre on the plane). The pen lies on the side
    of ``normal = u × v`` and points along ``−normal``; the hand's rotation :attr:`rotation`
    has columns ``[v, −normal × v, −normal]`` (its x axis along the data's y).

    The default is :meth:`table`: 5 cm above the table of the ``"table"`` scene, seen as a
    person at the robot's place would write on a desk; a 0.3 m square around its origin is
    reachable with the pen orientation (IK error below 0.02 mm on a 7 × 7 grid, manipulability
    ≥ 0.057; measured). :meth:`wall` is a whiteboard in front of the robot.
    """

    origin: Sequence[float] = (0.55, 0.0, 0.30)
    u: Sequence[float] = (0.0, -1.0, 0.0)
    v: Sequence[float] = (1.0, 0.0, 0.0)
    scale: float = 1e-3

    def __post_init__(self):
        origin = _vector(self.origin, 3, "DrawingPlane.origin")
        u = _vector(self.u, 3, "DrawingPlane.u")
        v = _vector(self.v, 3, "DrawingPlane.v")
        for name, axis in (("u", u), ("v", v)):
            if abs(np.linalg.norm(axis) - 1.0) > 1e-9:
                raise ValueError(
                    f"DrawingPlane.{name} must be a unit vector, got length "
                    f"{np.linalg.norm(axis):.6g}; divide it by its norm"
                )
        if abs(float(u @ v)) > 1e-9:
            raise ValueError(f"DrawingPlane.u and v must be orthogonal, got u·v = {u @ v:.3g}")
        scale = positive(self.scale, "DrawingPlane.scale", "metres per data unit")
        normal = np.cross(u, v)
        pen = -normal
        rotation = np.column_stack([v, np.cross(pen, v), pen])
        for name, value in (("origin", origin), ("u", u), ("v", v)):
            object.__setattr__(self, name, _frozen(value))
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "_normal", _frozen(normal))
        object.__setattr__(self, "_rotation", _frozen(rotation))

    @classmethod
    def table(cls, height: float = 0.30, x: float = 0.55, scale: float = 1e-3) -> DrawingPlane:
        """A horizontal plane at ``height`` (m), centred at ``(x, 0)``, pen pointing down; the
        data's x axis along the robot's right (−y), its y axis away from the robot (+x)."""
        return cls((x, 0.0, height), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0), scale)

    @classmethod
    def wall(cls, x: float = 0.65, height: float = 0.55, scale: float = 1e-3) -> DrawingPlane:
        """A vertical plane facing the robot at ``x`` (m), centred at height ``height``, pen
        pointing forward (+x); seen from behind the robot the data's x axis is to the right
        (−y) and its y axis up (+z), like a whiteboard."""
        return cls((x, 0.0, height), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), scale)

    @property
    def normal(self) -> np.ndarray:
        """``u × v``: the unit normal on the pen's side."""
        return self._normal

    @property
    def rotation(self) -> np.ndarray:
        """The hand's (``ee`` site's) rotation matrix while drawing: its z axis is the pen,
        ``−normal``."""
        return self._rotation

    def to_world(self, xy) -> np.ndarray:
        """(..., 3) hand positions (m) ``o + s (x u + y v)`` of plane coordinates ``xy``
        (..., 2) (data units, mm)."""
        xy = _points(xy, 2, "xy")
        return self.origin + self.scale * (xy[..., :1] * self.u + xy[..., 1:] * self.v)

    def to_plane(self, p) -> np.ndarray:
        """(..., 2) plane coordinates (mm) of points ``p`` (..., 3) (m), projected on the
        plane along its normal."""
        p = _points(p, 3, "p")
        return (p - self.origin) @ np.stack([self.u, self.v], axis=1) / self.scale

    def off_plane(self, p) -> np.ndarray:
        """(...,) signed distances (m) of points ``p`` (..., 3) from the plane, positive on
        the pen's side."""
        p = _points(p, 3, "p")
        return (p - self.origin) @ self.normal

    def velocity_to_world(self, vxy) -> np.ndarray:
        """(..., 3) hand velocities (m/s) of plane velocities ``vxy`` (..., 2) (mm/s)."""
        vxy = _points(vxy, 2, "vxy")
        return self.scale * (vxy[..., :1] * self.u + vxy[..., 1:] * self.v)


def scaled(plane: DrawingPlane, factor: float) -> DrawingPlane:
    """``plane`` with its scale multiplied by ``factor``: the same data drawn ``factor`` times
    bigger around the same origin (a LASA shape made too big for the Franka, ``factor`` ≈ 5)."""
    if not isinstance(plane, DrawingPlane):
        raise TypeError(f"plane must be a DrawingPlane, got {type(plane).__name__}")
    factor = positive(factor, "factor", "times")
    return dataclasses.replace(plane, scale=plane.scale * factor)


# ----------------------------------------------------------------- rotation
def rotation_error(rotation, target) -> np.ndarray:
    """(3,) ``e_R = ½ Σ_i r_i × r_i*`` (world frame) between the columns ``r_i`` of
    ``rotation`` and ``r_i*`` of ``target`` (3, 3): zero when they agree, the rotation vector
    from ``rotation`` to ``target`` for small errors (so ``ω = k e_R`` turns towards it)."""
    # Σ_i a_i × b_i = vex(B Aᵀ − A Bᵀ); np.cross would take ~150 µs a call here (measured).
    rotation, target = np.asarray(rotation, dtype=float), np.asarray(target, dtype=float)
    s = target @ rotation.T - rotation @ target.T
    return 0.5 * np.array([s[2, 1], s[0, 2], s[1, 0]])


def _rotation_angle(rotation: np.ndarray, target: np.ndarray) -> float:
    """The angle (rad) of the rotation ``rotationᵀ target``."""
    cosine = (np.trace(rotation.T @ target) - 1.0) / 2.0
    return float(np.arccos(np.clip(cosine, -1.0, 1.0)))


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


# -------------------------------------------------------------- correspondence
@dataclass(frozen=True)
class Weights:
    """Weights of the correspondence metric, per sample ``k`` (SI units):

        c_k(q) = w_x ‖x(q) − x_k*‖² + w_d ‖û(q) − û_k*‖² + w_θ ‖q − θ_k*‖²
                 + w_R ‖R(q) − R*‖²_F

    ``x`` the hand position (m), ``û`` the unit tangent of the path (the step from the
    previous sample's reached hand), ``θ*`` a posture reference (rad), ``R`` the hand's
    rotation and ``R*`` a target rotation (only with one; ``‖R − R*‖²_F = 4 (1 − cos φ)``
    for a turn by ``φ``, zero only at ``R = R*``, unlike ``e_R``, which also vanishes at
    half turns and left the solver stuck 180° away, measured). With the defaults position
    dominates; the small posture weight only settles the arm's redundancy (towards home when
    no posture is demonstrated) and moves a reachable solution by micrometres.
    """

    position: float = 1.0
    direction: float = 1e-3
    posture: float = 1e-6
    orientation: float = 0.0

    def __post_init__(self):
        for name in ("position", "direction", "posture", "orientation"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"Weights.{name} must be a number >= 0, got {value!r}")
        if self.position == self.direction == self.posture == self.orientation == 0:
            raise ValueError("at least one of the Weights must be positive")


@dataclass(frozen=True, eq=False)
class Correspondence:
    """What :func:`closest_motion` found, per sample ``k`` of a demonstrated hand path.

    ``targets`` (T, 3) the demonstration (m), ``q`` (T, 7) the Franka's joint path (within the
    joint limits), ``hand`` (T, 3) where it puts the hand. Residuals of each term:
    ``position_error`` (T,) ``‖x(q_k) − x_k*‖`` (m); ``direction_error`` (T,) the angle (rad)
    between the reached and the demonstrated steps into sample k (``nan`` at k = 0 and where
    either path pauses); ``posture_error`` (T,) ``‖q_k − θ_k*‖`` (rad); ``orientation_error``
    (T,) the angle (rad) of the hand from the target rotation (``nan`` without one); ``cost``
    (T,) the weighted sum :class:`Weights` minimised.
    """

    targets: np.ndarray
    q: np.ndarray
    hand: np.ndarray
    position_error: np.ndarray
    direction_error: np.ndarray
    posture_error: np.ndarray
    orientation_error: np.ndarray
    cost: np.ndarray
    weights: Weights

    @property
    def max_position_error(self) -> float:
        """The largest position residual (m): ~0 where the path is reachable."""
        return float(self.position_error.max())

    def reachable(self, tolerance: float = 1e-3) -> np.ndarray:
        """(T,) whether each sample was reached within ``tolerance`` metres."""
        return self.position_error <= tolerance

    def summary(self) -> dict[str, float]:
        """The residuals as plain numbers (mm and degrees, for a table)."""
        finite = self.direction_error[np.isfinite(self.direction_error)]
        return {
            "max position error (mm)": 1e3 * self.max_position_error,
            "mean position error (mm)": 1e3 * float(self.position_error.mean()),
            "mean direction error (deg)": (
                float(np.degrees(finite.mean())) if len(finite) else math.nan
            ),
            "mean posture error (rad)": float(self.posture_error.mean()),
            "reached (fraction)": float(self.reachable().mean()),
        }


#: a reached step shorter than this (m) has its direction measured as if it were this long
_SHORT = 1e-6


class _Sample:
    """The residual vector and its Jacobian of one sample of :func:`closest_motion`, with the
    kinematics of the last ``q`` kept (``least_squares`` asks for both at the same point)."""

    def __init__(self, arm: FrankaArm, weights: Weights, rotation: np.ndarray | None):
        self.arm, self.rotation = arm, rotation
        self.root = {
            name: math.sqrt(getattr(weights, name))
            for name in ("position", "direction", "posture", "orientation")
        }
        self._q: np.ndarray | None = None

    def setup(self, target: np.ndarray, step: np.ndarray | None, previous, posture) -> None:
        """``target`` (3,), the demonstrated unit step into it (or None), the previous reached
        hand (3,) and the posture reference (7,)."""
        self.target, self.step, self.previous, self.posture = target, step, previous, posture

    def _kinematics(self, q: np.ndarray):
        if self._q is None or not np.array_equal(q, self._q):
            x, r = self.arm.fk(q)
            self._q, self._x, self._r, self._jac = q.copy(), x, r, self.arm.jacobian(q)
        return self._x, self._r, self._jac

    def residuals(self, q: np.ndarray) -> np.ndarray:
        x, r, _ = self._kinematics(q)
        root = self.root
        parts = [root["position"] * (x - self.target)]
        if self.step is not None:
            tangent = x - self.previous
            parts.append(root["direction"] * (tangent / max(np.linalg.norm(tangent), _SHORT)))
            parts[-1] = parts[-1] - root["direction"] * self.step
        parts.append(root["posture"] * (q - self.posture))
        if self.rotation is not None:
            parts.append(root["orientation"] * (r - self.rotation).T.ravel())
        return np.concatenate(parts)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        x, r, jac = self._kinematics(q)
        root = self.root
        rows = [root["position"] * jac[:3]]
        if self.step is not None:
            tangent = x - self.previous
            length = max(np.linalg.norm(tangent), _SHORT)
            unit = tangent / length
            rows.append(root["direction"] * (np.eye(3) - np.outer(unit, unit)) / length @ jac[:3])
        rows.append(root["posture"] * np.eye(7))
        if self.rotation is not None:  # column i moves as ṙ_i = ω × r_i = −[r_i]× ω
            turning = np.vstack([-_skew(r[:, i]) for i in range(3)])
            rows.append(root["orientation"] * turning @ jac[3:])
        return np.vstack(rows)


def _posture_references(arm: FrankaArm, posture_reference, count: int) -> np.ndarray:
    if posture_reference is None:
        return np.tile(arm.home, (count, 1))
    reference = np.asarray(posture_reference, dtype=float)
    if reference.shape == (7,):
        reference = np.tile(reference, (count, 1))
    if reference.shape != (count, 7) or not np.all(np.isfinite(reference)):
        raise ValueError(
            f"posture_reference must be Franka joint angles of shape (7,) or ({count}, 7), "
            f"got shape {reference.shape}"
        )
    return reference


def closest_motion(
    arm: FrankaArm,
    hand_targets,
    *,
    weights: Weights = Weights(),
    posture_reference=None,
    rotation=None,
    q0=None,
    max_nfev: int = 100,
) -> Correspondence:
    """The Franka joint path closest to the demonstrated hand path ``hand_targets`` (T, 3)
    (m) under the metric :class:`Weights`, within the joint limits (module docstring).

    Sample by sample, ``q_k = argmin c_k(q)`` over ``lower ≤ q ≤ upper`` (scipy
    ``least_squares``, trust-region reflective, analytic Jacobian), from ``q_{k−1}``; the first
    from ``q0`` (default ``arm.home``). ``posture_reference`` (7,) or (T, 7) is the posture
    θ* of the posture term (default ``arm.home``); ``rotation`` (3, 3) a hand rotation for the
    orientation term (e.g. :attr:`DrawingPlane.rotation`; needs ``weights.orientation > 0``).
    Collisions are ignored. A sample out of reach gets the closest compromise, and its
    residual is reported, not raised.
    """
    arm = _check_arm(arm)
    targets = np.asarray(hand_targets, dtype=float)
    if targets.ndim != 2 or targets.shape[1] != 3 or len(targets) == 0:
        raise ValueError(
            f"hand_targets must be a hand path of shape (T, 3) in metres, got {targets.shape}"
        )
    if not np.all(np.isfinite(targets)):
        raise ValueError("hand_targets must hold finite numbers")
    if not isinstance(weights, Weights):
        raise TypeError(f"weights must be a Weights(...), got {type(weights).__name__}")
    if rotation is not None:
        rotation = np.asarray(rotation, dtype=float)
        if rotation.shape != (3, 3) or not np.allclose(rotation.T @ rotation, np.eye(3), 0, 1e-6):
            raise ValueError(f"rotation must be a (3, 3) rotation matrix, got {rotation!r}")
    if weights.orientation > 0 and rotation is None:
        raise ValueError("weights.orientation > 0 needs a target rotation (rotation=...)")
    if not (isinstance(max_nfev, int) and max_nfev >= 1):
        raise ValueError(f"max_nfev must be a positive integer, got {max_nfev!r}")
    postures = _posture_references(arm, posture_reference, len(targets))
    q = np.clip(arm.check_q(arm.home if q0 is None else q0, "q0"), arm.lower, arm.upper)
    sample = _Sample(arm, weights, rotation)
    steps = np.diff(targets, axis=0)
    lengths = np.linalg.norm(steps, axis=1)
    count = len(targets)
    qs, hands, costs = np.zeros((count, 7)), np.zeros((count, 3)), np.zeros(count)
    orientation = np.full(count, np.nan)
    previous = None
    for k in range(count):
        step = None
        if k > 0 and weights.direction > 0 and lengths[k - 1] > 1e-9:
            step = steps[k - 1] / lengths[k - 1]
        sample.setup(targets[k], step, previous, postures[k])
        if k:
            # Start from one damped least-squares step towards the target: at q_{k-1} itself
            # the reached step is zero and its direction undefined, and the solver started
            # there strayed up to 160 mm from a reachable circle (measured).
            jac = arm.jacobian(q)[:3]
            move = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(3), targets[k] - previous)
            q = np.clip(q + move, arm.lower, arm.upper)
        result = least_squares(
            sample.residuals,
            q,
            jac=sample.jacobian,
            bounds=(arm.lower, arm.upper),
            method="trf",
            max_nfev=max_nfev if k else 10 * max_nfev,
        )
        q = result.x
        x, r = arm.fk(q)
        qs[k], hands[k], costs[k] = q, x, float(np.sum(sample.residuals(q) ** 2))
        if rotation is not None:
            orientation[k] = _rotation_angle(r, rotation)
        previous = x
    directions = np.concatenate([[np.nan], direction_error(hands, targets)])
    return Correspondence(
        targets=targets,
        q=qs,
        hand=hands,
        position_error=np.linalg.norm(hands - targets, axis=1),
        direction_error=directions,
        posture_error=np.linalg.norm(qs - postures, axis=1),
        orientation_error=orientation,
        cost=costs,
        weights=weights,
    )


def _pose_from(arm: FrankaArm, position, rotation, q0) -> tuple[float, np.ndarray]:
    """One pose solve from ``q0``: (its larger residual in m or rad, the angles)."""
    weights = Weights(position=1.0, direction=0.0, posture=1e-8, orientation=1.0)
    found = closest_motion(
        arm, position[None], weights=weights, rotation=rotation, q0=q0, max_nfev=10
    )
    return max(found.position_error[0], found.orientation_error[0]), found.q[0]


def _limit_margin(arm: FrankaArm, q: np.ndarray) -> float:
    """The smallest distance (rad) of ``q`` from a joint limit."""
    return float(np.minimum(q - arm.lower, arm.upper - q).min())


#: starting postures of :func:`reach_pose`'s search (joints 2, 4, 6 and 7; 1, 3 and 5 at 0)
_SEEDS = [
    np.array([0.0, q2, 0.0, q4, 0.0, q6, q7])
    for q2 in (-0.5, 0.5)
    for q4 in (-2.5, -1.8)
    for q6 in (1.0, 2.0, 3.0)
    for q7 in (-0.8, 0.8, 2.3)
]


def reach_pose(
    arm: FrankaArm,
    position,
    rotation,
    q0=None,
    tolerance: float = 1e-4,
    comfortable: float = 0.3,
) -> np.ndarray:
    """Joint angles (7,) within the limits that put the hand at ``position`` (3,) (m) with
    ``rotation`` (3, 3) — :func:`closest_motion` of one sample with position and orientation
    weighted alike — or a ``ValueError`` when the pose is out of reach (residual above
    ``tolerance`` m or rad).

    The solver starts from ``q0`` (default ``arm.home``); if that ends in a local minimum or
    closer than ``comfortable`` rad to a joint limit, it starts again from 36 fixed postures
    and keeps the solution farthest from the limits. From home the pen-forward rotation of
    :meth:`DrawingPlane.wall` stops at joint 6's limit 30–120 mm short; the first random
    start that reached it was 0.013 rad from joint 5's limit, and drawing from there strayed
    13 mm from the ideal path (measured).
    """
    position = _vector(position, 3, "position")
    rotation = np.asarray(rotation, dtype=float)
    start = arm.check_q(arm.home if q0 is None else q0, "q0")
    miss, q = _pose_from(arm, position, rotation, start)
    if miss <= tolerance and _limit_margin(arm, q) >= comfortable:
        return q
    found = [(miss, q)]
    for seed in _SEEDS:
        found.append(_pose_from(arm, position, rotation, seed))
    reached = [q for miss, q in found if miss <= tolerance]
    if reached:
        return max(reached, key=lambda q: _limit_margin(arm, q))
    best = min(found, key=lambda pair: pair[0])[1]
    x, r = arm.fk(best)
    raise ValueError(
        f"the pose at {np.round(position, 4).tolist()} m is out of the Franka's reach with "
        f"this hand rotation: closest {1e3 * np.linalg.norm(x - position):.1f} mm and "
        f"{np.degrees(_rotation_angle(r, rotation)):.1f}° away"
    )


# ------------------------------------------------------------ human demonstrator
@dataclass(frozen=True, eq=False)
class HumanArm:
    """A human-like demonstrator with other kinematics than the Franka: three links (upper
    arm, forearm, hand) from a ``shoulder`` point, four joints — shoulder yaw ``ψ`` about the
    vertical, then shoulder, elbow and wrist pitches ``φ_1..3`` in the vertical plane of
    ``ψ`` (positive raises). Link ``k`` points along
    ``(cos ψ cos Φ_k, sin ψ cos Φ_k, sin Φ_k)``, ``Φ_k = φ_1 + … + φ_k``.

    The default links (0.50, 0.45, 0.20) m reach 1.15 m from a shoulder at the Franka's
    shoulder (joint 2, 0.333 m high); the Franka's hand reaches at most 0.95 m from there
    (largest of 20 000 random configurations, measured), so the human's outstretched arm
    demonstrates what the Franka cannot do.
    """

    shoulder: Sequence[float] = (0.0, 0.0, 0.333)
    links: Sequence[float] = (0.50, 0.45, 0.20)

    #: joint names, in the order of the angles
    joint_names = ("shoulder_yaw", "shoulder_pitch", "elbow", "wrist")
    ndof = 4

    def __post_init__(self):
        shoulder = _vector(self.shoulder, 3, "HumanArm.shoulder")
        links = _vector(self.links, 3, "HumanArm.links")
        if not np.all(links > 0):
            raise ValueError(f"HumanArm.links must be 3 positive lengths (m), got {self.links!r}")
        object.__setattr__(self, "shoulder", _frozen(shoulder))
        object.__setattr__(self, "links", _frozen(links))

    @property
    def reach(self) -> float:
        """The largest distance (m) of the hand from the shoulder: the links' total length."""
        return float(self.links.sum())

    def joint_positions(self, angles) -> np.ndarray:
        """(..., 4, 3) the shoulder, elbow, wrist and hand positions (m) at ``angles``
        (..., 4) (rad: yaw, shoulder, elbow, wrist)."""
        angles = _points(angles, 4, "angles")
        yaw = angles[..., 0]
        pitch = np.cumsum(angles[..., 1:], axis=-1)  # Φ_1..3
        directions = np.stack(
            [
                np.cos(yaw)[..., None] * np.cos(pitch),
                np.sin(yaw)[..., None] * np.cos(pitch),
                np.sin(pitch),
            ],
            axis=-1,
        )
        offsets = np.cumsum(directions * self.links[:, None], axis=-2)
        start = np.broadcast_to(self.shoulder, offsets[..., :1, :].shape)
        return np.concatenate([start, self.shoulder + offsets], axis=-2)

    def fk(self, angles) -> np.ndarray:
        """(..., 3) the hand position (m) at ``angles`` (..., 4)."""
        return self.joint_positions(angles)[..., -1, :]


# ------------------------------------------------------------------ driving
@dataclass(frozen=True, eq=False)
class HandRun:
    """One run of a field on the arm (:func:`drive_hand`), sampled every control period.

    ``times`` (T,) s; ``q`` (T, 7) joint angles; ``hand`` (T, 3) hand (``ee`` site) positions
    (m); ``plane_xy`` (T, 2) the hand projected on the plane (mm); ``field_xy`` (T, 2) the
    ideal 2-D integration of the field from the same start at the same times (mm);
    ``commanded_xy`` (T, 2) the field's velocity at the projected hand (mm/s); ``off_plane``
    (T,) the signed distance of the hand from the plane (mm); ``orientation_error`` (T,) the
    angle (rad) of the hand from the plane's pen rotation; ``clearance`` (T,) the smallest
    distance (m) between the arm and the scene's obstacles (floor, table).
    """

    times: np.ndarray
    q: np.ndarray
    hand: np.ndarray
    plane_xy: np.ndarray
    field_xy: np.ndarray
    commanded_xy: np.ndarray
    off_plane: np.ndarray
    orientation_error: np.ndarray
    clearance: np.ndarray
    dt: float

    @property
    def start_xy(self) -> np.ndarray:
        return self.field_xy[0]

    @property
    def tracking_error(self) -> np.ndarray:
        """(T,) ``‖plane_xy − field_xy‖`` (mm): how far the arm's drawing is from the ideal
        path of the same field from the same start."""
        return np.linalg.norm(self.plane_xy - self.field_xy, axis=1)

    def summary(self) -> dict[str, float]:
        """The run's errors as plain numbers (mm, degrees)."""
        return {
            "max tracking error (mm)": float(self.tracking_error.max()),
            "final tracking error (mm)": float(self.tracking_error[-1]),
            "max |off plane| (mm)": float(np.abs(self.off_plane).max()),
            "max orientation error (deg)": float(np.degrees(self.orientation_error.max())),
            "final distance to the origin (mm)": float(np.linalg.norm(self.plane_xy[-1])),
            "min clearance (mm)": 1e3 * float(self.clearance.min()),
        }


def _velocity(field: Field, xy: np.ndarray) -> np.ndarray:
    """The field's (2,) velocity at the plane point ``xy`` (2,), checked."""
    out = np.asarray(field(xy[None]), dtype=float)
    if out.shape != (1, 2) or not np.all(np.isfinite(out)):
        raise ValueError(
            "field must map (n, 2) positions (mm) to (n, 2) finite velocities (mm/s); at "
            f"{np.round(xy, 2).tolist()} it returned shape {out.shape}: {out.ravel()[:4]!r}"
        )
    return out[0]


def _integrate(field: Field, start: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(T, 2) the field's flow from ``start`` at the evenly spaced ``times``: RK4 at the control
    period (:func:`labkit.imitation.integrate`). An adaptive RK45 at 1e-6 took minutes on a
    Lyapunov-corrected field, whose correction makes it stiff near the target."""
    if len(times) < 2:
        return start[None].copy()
    return integrate(field, start[None], float(times[1] - times[0]), len(times) - 1)[0]


def _damped_least_squares(
    jac: np.ndarray,
    twist: np.ndarray,
    damping: float,
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    margin: float = 0.02,
) -> np.ndarray:
    """``q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ ẋ``, solved again without the joints that are within
    ``margin`` rad of a limit and would move past it (their column of J removed)."""
    eye = damping**2 * np.eye(len(twist))
    qdot = jac.T @ np.linalg.solve(jac @ jac.T + eye, twist)
    blocked = ((q <= lower + margin) & (qdot < 0)) | ((q >= upper - margin) & (qdot > 0))
    if blocked.any():
        free = jac * ~blocked
        qdot = free.T @ np.linalg.solve(free @ free.T + eye, twist)
    return qdot


def drive_hand(
    arm: FrankaArm,
    field: Field,
    plane: DrawingPlane,
    start_xy,
    *,
    dt: float = 0.005,
    steps: int = 400,
    plane_gain: float = 20.0,
    orientation_gain: float = 10.0,
    damping: float = 0.02,
    settle: float = 0.5,
    q0=None,
    acceleration_limits=ACCELERATION_LIMITS,
) -> HandRun:
    """Run the 2-D ``field`` (mm -> mm/s, vectorised) on the simulated ``arm``'s hand on
    ``plane``, from the plane point ``start_xy`` (mm), for ``steps`` control periods of ``dt``
    seconds (module docstring for the control law).

    ``arm`` must be position-actuated (``labkit.load_arm(scene)``, the default): MuJoCo steps
    its servos at the model's time step (1 ms) through :func:`labkit.reactive.simulate`, with
    the command held between control instants, scaled to the joint velocity limits and, by
    default, rate-limited by the real Franka's ``acceleration_limits``. ``plane_gain`` (1/s)
    pulls the hand back onto the plane, ``orientation_gain`` (1/s) turns it to the pen rotation,
    ``damping`` is λ (m/s per rad/s) of the damped least squares. The arm starts at rest in a
    pose (:func:`reach_pose`, from ``q0`` or home) with the hand at ``start_xy`` and the pen
    rotation; its simulation state is advanced in place.
    """
    arm = _check_arm(arm)
    if not isinstance(plane, DrawingPlane):
        raise TypeError(f"plane must be a DrawingPlane, got {type(plane).__name__}")
    if not callable(field):
        raise TypeError(f"field must be callable (n, 2) mm -> (n, 2) mm/s, got {field!r}")
    start = _vector(start_xy, 2, "start_xy")
    dt = positive(dt, "dt", "seconds")
    physics = float(arm.model.opt.timestep)
    substeps = round(dt / physics)
    if substeps < 1 or abs(substeps * physics - dt) > 1e-9:
        raise ValueError(
            f"dt must be a whole number of the model's time steps ({physics:g} s), got {dt!r}"
        )
    if not (isinstance(steps, int | np.integer) and steps >= 1):
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    for name, value in (("plane_gain", plane_gain), ("orientation_gain", orientation_gain)):
        positive(value, name, "1/s")
    damping = positive(damping, "damping", "m/s per rad/s")
    settle = positive(settle, "settle", "seconds", zero=True)
    waiting = round(settle / dt)
    _velocity(field, start)  # a wrong field fails here, before anything moves
    x_start = plane.to_world(start)
    q_start = reach_pose(arm, x_start, plane.rotation, q0=q0)

    lower, upper, rotation = arm.lower, arm.upper, plane.rotation
    held = np.zeros(7)
    commands: list[np.ndarray] = []
    calls = 0

    def controller(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        nonlocal held, calls
        if calls % substeps == 0:
            x, r = arm.fk(q)
            if calls < waiting * substeps:  # settling: hold the start while the servos load
                linear = -plane_gain * (x - x_start)
            else:
                vxy = _velocity(field, plane.to_plane(x))
                commands.append(vxy)
                linear = plane.velocity_to_world(vxy)
                linear -= plane_gain * plane.off_plane(x) * plane.normal
            angular = orientation_gain * rotation_error(r, rotation)
            twist = np.concatenate([linear, angular])
            held = _damped_least_squares(arm.jacobian(q), twist, damping, q, lower, upper)
        calls += 1
        return held

    obstacles = [name for name in arm.obstacle_names() if name != "floor"] or ["floor"]
    run = simulate(
        arm,
        controller,
        (waiting + steps) * substeps * physics,
        x_start,
        q0=q_start,
        obstacles=obstacles,
        record_every=substeps,
        acceleration_limits=acceleration_limits,
    )
    kept = slice(waiting, None)  # from the field's start
    q, hand = run.q[kept], run.ee[kept]
    plane_xy = plane.to_plane(hand)
    commands.append(_velocity(field, plane_xy[-1]))
    times = np.arange(len(q)) * dt
    turns = np.array([_rotation_angle(arm.fk(row)[1], rotation) for row in q])
    return HandRun(
        times=times,
        q=q,
        hand=hand,
        plane_xy=plane_xy,
        field_xy=_integrate(field, start, times),
        commanded_xy=np.array(commands),
        off_plane=1e3 * plane.off_plane(hand),
        orientation_error=turns,
        clearance=run.clearance[kept],
        dt=dt,
    )


def perturbed_starts(start_xy, radius: float, count: int, phase: float = 0.0) -> np.ndarray:
    """(count, 2) starts evenly spaced on a circle of ``radius`` (mm) around ``start_xy`` (a
    demonstration's start), the first at angle ``phase`` (rad)."""
    start = _vector(start_xy, 2, "start_xy")
    radius = positive(radius, "radius", "mm")
    if not (isinstance(count, int | np.integer) and count >= 1):
        raise ValueError(f"count must be a positive integer, got {count!r}")
    angles = phase + 2 * np.pi * np.arange(count) / count
    return start + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def drive_hands(arm: FrankaArm, field: Field, plane: DrawingPlane, starts, **options) -> list:
    """:func:`drive_hand` from every start (N, 2) (mm) in turn, e.g. :func:`perturbed_starts`;
    ``options`` are its keywords. A list of :class:`HandRun`."""
    starts = np.asarray(starts, dtype=float)
    if starts.ndim != 2 or starts.shape[1] != 2:
        raise ValueError(f"starts must have shape (N, 2) (mm), got {starts.shape}")
    runs = []
    for start in starts:
        runs.append(drive_hand(arm, field, plane, start, **options))
        # later runs start near the first one's posture (one arm, one way of holding the pen)
        options.setdefault("q0", runs[0].q[0])
    return runs
