"""The correspondence problem on the Franka: the joint path closest to a demonstrated hand path.

* :func:`closest_motion` is the correspondence problem: the Franka joint path that comes
  closest to a demonstrated hand path under a metric — a weighted sum of position error,
  direction error of the path's tangent, posture error and orientation error, one bounded
  least-squares problem per sample (scipy ``least_squares``, bounds = joint limits) warm-started
  from the previous one. A demonstration by a body with other kinematics (:class:`HumanArm`,
  longer links) or a shape scaled beyond the reach (:func:`~labkit.imitation.drawing.scaled`)
  has no exact solution: the residual says by how much, sample by sample.
* :func:`reach_pose`: the same for one hand pose, the start of a drawing (``drive_hand``).

The metrics of "what to imitate" between two motions (same target, direction, speed, posture)
are plain array functions in :mod:`labkit.imitation.what_to_imitate`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from labkit.imitation.what_to_imitate import direction_error
from labkit.robots.arm import FrankaArm
from labkit.validation import as_array, frozen, instance, whole

__all__ = ["Correspondence", "HumanArm", "Weights", "closest_motion", "reach_pose"]


# ----------------------------------------------------------------- rotation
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
        self.arm, self.weights, self.rotation = arm, weights, rotation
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


def _checked(hand_targets, weights, rotation, max_nfev) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`closest_motion`'s ``hand_targets`` (T, 3) and ``rotation`` (or None), checked."""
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
    whole(max_nfev, "max_nfev")
    return targets, rotation


def _unit_steps(targets: np.ndarray, weights: Weights) -> list[np.ndarray | None]:
    """The demonstrated unit step into each sample (None at k = 0, at pauses, or unweighted)."""
    steps = np.diff(targets, axis=0)
    lengths = np.linalg.norm(steps, axis=1)
    directed = weights.direction > 0
    units = [s / n if directed and n > 1e-9 else None for s, n in zip(steps, lengths, strict=True)]
    return [None, *units]


def _step_towards(arm: FrankaArm, q: np.ndarray, target: np.ndarray, previous) -> np.ndarray:
    """``q`` after one damped least-squares step of the hand from ``previous`` to ``target``."""
    # Start from one damped least-squares step towards the target: at q_{k-1} itself
    # the reached step is zero and its direction undefined, and the solver started
    # there strayed up to 160 mm from a reachable circle (measured).
    jac = arm.jacobian(q)[:3]
    move = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(3), target - previous)
    return np.clip(q + move, arm.lower, arm.upper)


def _follow(sample: _Sample, targets, postures, q, max_nfev: int) -> tuple[np.ndarray, ...]:
    """:func:`closest_motion`'s solves from ``q``, each warm-started from the last: (T, 7) angles,
    (T, 3) hands, (T,) costs, (T,) orientation errors (``nan`` without a target rotation)."""
    arm = sample.arm
    units = _unit_steps(targets, sample.weights)
    count = len(targets)
    qs, hands, costs = np.zeros((count, 7)), np.zeros((count, 3)), np.zeros(count)
    orientation = np.full(count, np.nan)
    previous = None
    for k in range(count):
        sample.setup(targets[k], units[k], previous, postures[k])
        if k:
            q = _step_towards(arm, q, targets[k], previous)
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
        if sample.rotation is not None:
            orientation[k] = _rotation_angle(r, sample.rotation)
        previous = x
    return qs, hands, costs, orientation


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
    orientation term (e.g. :attr:`~labkit.imitation.drawing.DrawingPlane.rotation`; needs
    ``weights.orientation > 0``). Collisions are ignored. A sample out of reach gets the
    closest compromise, and its residual is reported, not raised.
    """
    arm = instance(arm, FrankaArm, "arm", "labkit.load_arm()")
    targets, rotation = _checked(hand_targets, weights, rotation, max_nfev)
    postures = _posture_references(arm, posture_reference, len(targets))
    q = np.clip(arm.check_q(arm.home if q0 is None else q0, "q0"), arm.lower, arm.upper)
    sample = _Sample(arm, weights, rotation)
    qs, hands, costs, orientation = _follow(sample, targets, postures, q, max_nfev)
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
    :meth:`~labkit.imitation.drawing.DrawingPlane.wall` stops at joint 6's limit 30–120 mm
    short; the first random start that reached it was 0.013 rad from joint 5's limit, and
    drawing from there strayed 13 mm from the ideal path (measured).
    """
    position = as_array(position, "position", (3,))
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
        shoulder = as_array(self.shoulder, "HumanArm.shoulder", (3,))
        links = as_array(self.links, "HumanArm.links", (3,))
        if not np.all(links > 0):
            raise ValueError(f"HumanArm.links must be 3 positive lengths (m), got {self.links!r}")
        object.__setattr__(self, "shoulder", frozen(shoulder))
        object.__setattr__(self, "links", frozen(links))

    @property
    def reach(self) -> float:
        """The largest distance (m) of the hand from the shoulder: the links' total length."""
        return float(self.links.sum())

    def joint_positions(self, angles) -> np.ndarray:
        """(..., 4, 3) the shoulder, elbow, wrist and hand positions (m) at ``angles``
        (..., 4) (rad: yaw, shoulder, elbow, wrist)."""
        angles = as_array(angles, "angles", (..., 4))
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
