"""2-D motions drawn by the Franka's hand on a plane, and runs from perturbed starts.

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

The arm starts at rest at a pose of :func:`~labkit.imitation.correspondence.reach_pose`; the
Franka joint path closest to a demonstrated hand path is
:func:`~labkit.imitation.correspondence.closest_motion`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from labkit.imitation.correspondence import _rotation_angle, reach_pose
from labkit.imitation.dynamical_system import integrate
from labkit.reactive.loop import ACCELERATION_LIMITS, simulate
from labkit.robots.arm import FrankaArm
from labkit.validation import as_array, frozen, instance, positive, whole

__all__ = [
    "DrawingPlane",
    "Field",
    "HandRun",
    "drive_hand",
    "drive_hands",
    "perturbed_starts",
    "rotation_error",
    "scaled",
]

#: a learned dynamical system: (n, 2) positions (mm) -> (n, 2) velocities (mm/s), vectorised
Field = Callable[[np.ndarray], np.ndarray]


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
        origin = as_array(self.origin, "DrawingPlane.origin", (3,))
        u = as_array(self.u, "DrawingPlane.u", (3,))
        v = as_array(self.v, "DrawingPlane.v", (3,))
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
            object.__setattr__(self, name, frozen(value))
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "_normal", frozen(normal))
        object.__setattr__(self, "_rotation", frozen(rotation))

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
        xy = as_array(xy, "xy", (..., 2))
        return self.origin + self.scale * (xy[..., :1] * self.u + xy[..., 1:] * self.v)

    def to_plane(self, p) -> np.ndarray:
        """(..., 2) plane coordinates (mm) of points ``p`` (..., 3) (m), projected on the
        plane along its normal."""
        p = as_array(p, "p", (..., 3))
        return (p - self.origin) @ np.stack([self.u, self.v], axis=1) / self.scale

    def off_plane(self, p) -> np.ndarray:
        """(...,) signed distances (m) of points ``p`` (..., 3) from the plane, positive on
        the pen's side."""
        p = as_array(p, "p", (..., 3))
        return (p - self.origin) @ self.normal

    def velocity_to_world(self, vxy) -> np.ndarray:
        """(..., 3) hand velocities (m/s) of plane velocities ``vxy`` (..., 2) (mm/s)."""
        vxy = as_array(vxy, "vxy", (..., 2))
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


def _checked(arm, field, plane, start_xy, dt, steps) -> tuple[FrankaArm, np.ndarray, float, int]:
    """:func:`drive_hand`'s ``arm``, start (2,) (mm) and ``dt`` (s), checked with ``field``,
    ``plane`` and ``steps``, and the number of the model's time steps in ``dt``."""
    arm = instance(arm, FrankaArm, "arm", "labkit.load_arm()")
    if not isinstance(plane, DrawingPlane):
        raise TypeError(f"plane must be a DrawingPlane, got {type(plane).__name__}")
    if not callable(field):
        raise TypeError(f"field must be callable (n, 2) mm -> (n, 2) mm/s, got {field!r}")
    start = as_array(start_xy, "start_xy", (2,))
    dt = positive(dt, "dt", "seconds")
    physics = float(arm.model.opt.timestep)
    substeps = round(dt / physics)
    if substeps < 1 or abs(substeps * physics - dt) > 1e-9:
        raise ValueError(
            f"dt must be a whole number of the model's time steps ({physics:g} s), got {dt!r}"
        )
    whole(steps, "steps")
    return arm, start, dt, substeps


class _Pen:
    """:func:`drive_hand`'s controller, called by :func:`~labkit.reactive.simulate` at every
    model time step: every ``substeps`` calls it reads the joint angles and turns the twist of
    the module docstring into joint velocities, held until the next; the field's velocities
    are kept in ``commands``."""

    def __init__(self, arm, field, plane, x_start, substeps, waiting, gains, damping):
        self.arm, self.field, self.plane, self.x_start = arm, field, plane, x_start
        self.substeps, self.settling, self.damping = substeps, waiting * substeps, damping
        self.plane_gain, self.orientation_gain = gains
        self.lower, self.upper, self.rotation = arm.lower, arm.upper, plane.rotation
        self.held = np.zeros(7)
        self.commands: list[np.ndarray] = []
        self.calls = 0

    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        if self.calls % self.substeps == 0:
            self.held = self._joint_velocities(q)
        self.calls += 1
        return self.held

    def _joint_velocities(self, q: np.ndarray) -> np.ndarray:
        arm, plane, plane_gain = self.arm, self.plane, self.plane_gain
        x, r = arm.fk(q)
        if self.calls < self.settling:  # settling: hold the start while the servos load
            linear = -plane_gain * (x - self.x_start)
        else:
            vxy = _velocity(self.field, plane.to_plane(x))
            self.commands.append(vxy)
            linear = plane.velocity_to_world(vxy)
            linear -= plane_gain * plane.off_plane(x) * plane.normal
        angular = self.orientation_gain * rotation_error(r, self.rotation)
        twist = np.concatenate([linear, angular])
        jac = arm.jacobian(q)
        return _damped_least_squares(jac, twist, self.damping, q, self.lower, self.upper)


def _hand_run(arm, field, plane, start, run, waiting: int, dt: float, commands) -> HandRun:
    """The :class:`HandRun` of the simulation ``run`` from the field's start, after ``waiting``
    control periods of settling; ``commands`` are the field's velocities along it."""
    rotation = plane.rotation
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
    pose (:func:`~labkit.imitation.correspondence.reach_pose`, from ``q0`` or home) with the
    hand at ``start_xy`` and the pen rotation; its simulation state is advanced in place.
    """
    arm, start, dt, substeps = _checked(arm, field, plane, start_xy, dt, steps)
    for name, value in (("plane_gain", plane_gain), ("orientation_gain", orientation_gain)):
        positive(value, name, "1/s")
    damping = positive(damping, "damping", "m/s per rad/s")
    settle = positive(settle, "settle", "seconds", zero=True)
    waiting = round(settle / dt)
    _velocity(field, start)  # a wrong field fails here, before anything moves
    x_start = plane.to_world(start)
    q_start = reach_pose(arm, x_start, plane.rotation, q0=q0)

    gains = (plane_gain, orientation_gain)
    control = _Pen(arm, field, plane, x_start, substeps, waiting, gains, damping)
    physics = float(arm.model.opt.timestep)
    obstacles = [name for name in arm.obstacle_names() if name != "floor"] or ["floor"]
    run = simulate(
        arm,
        control,
        (waiting + steps) * substeps * physics,
        x_start,
        q0=q_start,
        obstacles=obstacles,
        record_every=substeps,
        acceleration_limits=acceleration_limits,
    )
    return _hand_run(arm, field, plane, start, run, waiting, dt, control.commands)


def perturbed_starts(start_xy, radius: float, count: int, phase: float = 0.0) -> np.ndarray:
    """(count, 2) starts evenly spaced on a circle of ``radius`` (mm) around ``start_xy`` (a
    demonstration's start), the first at angle ``phase`` (rad)."""
    start = as_array(start_xy, "start_xy", (2,))
    radius = positive(radius, "radius", "mm")
    count = whole(count, "count")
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
