"""A single-rigid-body plan run on the full 12-joint quadruped in MuJoCo: is it physical?

A :class:`~labkit.cito.plan.Plan` says where the body's CoM c, orientation θ and feet r_i
go and which forces f_i the ground puts on the feet; the quadruped has legs with mass,
80 N·m motors and contacts that MuJoCo resolves on its own. :func:`track` runs the plan on
it, with one controller of three parts evaluated every physics step (2 ms):

1. **Feet by inverse kinematics, joints by PD.** The SRB's centre is the robot's CoM, not
   its base origin, and the CoM moves with the legs; so the desired base origin is
   p_d = c_d − R_d b, b = Rᵀ(c − p) where the CoM sits in base axes now. Each leg's angles
   q_d follow in closed form from its foot target R_dᵀ(r_d − p_d) in the base frame (HAA
   about x, then a planar HFE–KFE pair; lengths read from the model), q̇_d from the leg's
   Jacobian, and τ_PD = K_p (q_d − q) + K_d (q̇_d − q̇).
2. **The planned forces fed forward.** A foot the plan has in contact (f^N > 1 N) pushes
   the ground with −f_i (f_i is the ground's force on the foot):
   τ_ff = g_j(q, q̇) − Σ_i J_{j,i}ᵀ f_i, g_j the joint rows of MuJoCo's bias forces — the
   equilibrium of :meth:`~labkit.robots.quadruped.Quadruped.stand_torques`.
3. **Base feedback.** A virtual wrench on the CoM,

       F = Σ f_i + m (k_c (c_d − c) + d_c (ċ_d − ċ)),
       τ = Σ (r_i,d − c_d) × f_i + I_W (k_R e_R + d_R (ω_d − ω)),   e_R = log(R_d Rᵀ),

   is shared near the planned forces, min ‖A f − (F, τ)‖² + λ ‖f − f_plan‖², among the feet
   that touch the ground in MuJoCo and that the plan has in stance or keeps within 1 cm of
   the ground: a small QP (SLSQP) with the friction pyramid (μ/√2, inside the cone),
   f^N ≥ 0 and each leg's torque limits, −τ_max ≤ τ₀ − Jᵀ f ≤ τ_max (``torque_aware``;
   least squares otherwise, and where the QP fails); then each force is put back in the
   friction cone (f^N ≥ 0, ‖f^T‖ ≤ μ f^N): a motor cannot make the ground pull. A planned
   stance foot still in the air gets no force (its share goes to the others) and a foot in
   the air nothing but its PD. Measured over 17 walk plans (1 m, 2.5-4 s, N = 20-40):
   8 followed to the end with the QP, 5 with least squares.

The body's c and θ follow cubic Hermite curves through the knots' positions and velocities;
forces are held over their interval, as the plan's time stepping says. The feet follow the
plan's contact schedule (``_FootPath``): planted where the plan puts them while they push, a
minimum-jerk swing between (lifted at least ``swing`` m); a planned stance foot that has not
yet touched keeps going down (0.3 m/s, at most 4 cm) until it does. Measured on the 1 m walk
in 3 s: Hermite curves through the foot knots reached the ground one interval late (time
stepping puts the touch at x(k + 1)) and the robot lost a stance foot at each switch; over
the 17 plans, 0 walked with Hermite feet and least squares (1 with the QP), 8 on the
schedule with the QP.
The robot starts at the plan's first state (joints by the same IK, the base shifted until
the CoM is the plan's). The run stops early when the robot falls (CoM below half its
planned height, or the base tilted more than 60°).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import minimize

from labkit.cito.model import euler_rates, rotation, rotation_to_euler
from labkit.cito.plan import LEGS, Plan
from labkit.cito.task import Task
from labkit.robots.quadruped import Quadruped, load_quadruped
from labkit.robots.scenes import Box, Capsule

__all__ = [
    "LegKinematics",
    "Tracking",
    "TrackingGains",
    "plan_poses",
    "plan_torques",
    "scene_robot",
    "track",
]

#: a fall: the base's z axis more than 60° from vertical ...
_UPRIGHT = 0.5
#: ... or the CoM lower than this fraction of its planned height
_LOW = 0.5
#: a foot the plan keeps this close (m) to the ground may take a share of the base feedback
_GROUNDED = 0.01
#: a planned stance foot that has not touched keeps going down at this speed (m/s) ...
_REACH_SPEED = 0.3
#: ... for at most this far (m) below its planned place
_REACH = 0.04


@dataclass(frozen=True)
class TrackingGains:
    """Gains of :func:`track`'s controller (see the module docstring).

    ``joint_kp`` (N·m/rad), ``joint_kd`` (N·m·s/rad): joint PD of swing legs;
    ``stance_kp``, ``stance_kd``: the same for legs the plan has in contact (the planned
    forces carry the load there; on the crawl below, 50/2 gave 1.6 / 1.4 cm);
    ``com_kp`` (1/s²), ``com_kd`` (1/s): CoM feedback as an acceleration; ``orientation_kp``,
    ``orientation_kd``: the same for the orientation (rad/s² per rad); ``regularisation``
    λ: how close the shared forces stay to the planned ones; ``friction`` μ of the cone the
    forces are kept in; ``feedforward`` and ``feedback`` switch parts 2 and 3 off to see
    what each does; ``torque_aware`` shares the base wrench by the QP with the motors'
    torque limits (off: least squares, then clipping).
    """

    joint_kp: float = 150.0
    joint_kd: float = 4.0
    stance_kp: float = 150.0
    stance_kd: float = 4.0
    # ω_n = 5 rad/s, ζ = 1. Measured on the test's static crawl (4.6 s, 4 steps, 0.15 m)
    # built from the torque robot's stand / the servo robot's (feet 1 cm apart): CoM error
    # RMS 2.6 / 1.1 cm with these; at 50/14 a fall / 2.2 cm; at 100/20 a fall / 4.4 cm
    # (knees at their limit); without feedback 6.8 / 5.5 cm
    com_kp: float = 25.0
    com_kd: float = 10.0
    orientation_kp: float = 25.0
    orientation_kd: float = 10.0
    regularisation: float = 1e-3
    friction: float = 0.8
    feedforward: bool = True
    feedback: bool = True
    torque_aware: bool = True

    def __post_init__(self):
        for name in (
            "joint_kp",
            "joint_kd",
            "stance_kp",
            "stance_kd",
            "com_kp",
            "com_kd",
            "orientation_kp",
            "orientation_kd",
            "regularisation",
            "friction",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise TypeError(f"{name} must be a number, got {value!r}")
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and ≥ 0, got {value!r}")
            object.__setattr__(self, name, float(value))


# ------------------------------------------------------------------ inverse kinematics
class LegKinematics:
    """Closed-form inverse kinematics of the quadruped's legs, lengths read from ``model``.

    A leg is HAA (about the base x axis) at the hip h, the HFE axis (about y) offset by
    o = (o_x, o_y, 0), the knee KFE (about y) l₁ below it and the foot centre l₂ below the
    knee. With d = p − h (base frame) the HAA rotation leaves the y–z distance
    d_y² + d_z² = o_y² + Z² unchanged, which gives the sagittal height Z < 0 and
    α = atan2(d_z, d_y) − atan2(Z, o_y); in the leg's plane (X, Z) = (d_x − o_x, Z) is a
    two-link arm: cos γ = (X² + Z² − l₁² − l₂²)/(2 l₁ l₂), γ's sign the knee's (front
    knees ≤ 0, hind ≥ 0), β = atan2(−X, −Z) − atan2(l₂ sin γ, l₁ + l₂ cos γ). Targets out of
    reach come back as the nearest stretched or folded leg; angles clipped to the joint
    ranges. Exact (no iteration), so that every 2 ms step can afford it.
    """

    def __init__(self, robot: Quadruped):
        model = robot.model
        self.hips = np.zeros((4, 3))
        self.offsets = np.zeros((4, 3))
        self.thigh = np.zeros(4)
        self.shank = np.zeros(4)
        self.knee_sign = np.zeros(4)
        self.lower = robot.model.jnt_range[robot.model.dof_jntid[robot.dof_adr], 0].copy()
        self.upper = robot.model.jnt_range[robot.model.dof_jntid[robot.dof_adr], 1].copy()
        for k, leg in enumerate(LEGS):
            joints = [model.joint(f"{leg}_{name}") for name in ("HAA", "HFE", "KFE")]
            axes = [tuple(np.round(model.jnt_axis[j.id], 9)) for j in joints]
            if axes != [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0)]:
                raise ValueError(
                    f"leg {leg}: expected joint axes x, y, y (HAA, HFE, KFE), got {axes}"
                )
            self.hips[k] = model.body(f"{leg}_hip").pos
            self.offsets[k] = model.body(f"{leg}_thigh").pos
            shank = model.body(f"{leg}_shank").pos
            foot = model.site(f"{leg}_foot").pos
            if not (np.allclose(shank[:2], 0) and np.allclose(foot[:2], 0)):
                raise ValueError(f"leg {leg}: expected the knee and foot straight below")
            self.thigh[k], self.shank[k] = -shank[2], -foot[2]
            self.knee_sign[k] = -1.0 if self.upper[3 * k + 2] <= 0 else 1.0

    def inverse(self, feet: np.ndarray) -> np.ndarray:
        """Joint angles (12,) that put the feet at ``feet`` (4, 3), given in the base frame."""
        d = np.asarray(feet, dtype=float).reshape(4, 3) - self.hips
        oy = self.offsets[:, 1]
        z = -np.sqrt(np.maximum(d[:, 1] ** 2 + d[:, 2] ** 2 - oy**2, 1e-8))
        haa = np.arctan2(d[:, 2], d[:, 1]) - np.arctan2(z, oy)
        haa = (haa + np.pi) % (2 * np.pi) - np.pi
        x = d[:, 0] - self.offsets[:, 0]
        l1, l2 = self.thigh, self.shank
        cos_knee = np.clip((x**2 + z**2 - l1**2 - l2**2) / (2 * l1 * l2), -1.0, 1.0)
        kfe = self.knee_sign * np.arccos(cos_knee)
        hfe = np.arctan2(-x, -z) - np.arctan2(l2 * np.sin(kfe), l1 + l2 * np.cos(kfe))
        q = np.column_stack([haa, hfe, kfe]).ravel()
        return np.clip(q, self.lower, self.upper)


# ------------------------------------------------------------------ the plan in time
def _min_jerk(s: float) -> tuple[float, float]:
    """The minimum-jerk blend 10 s³ − 15 s⁴ + 6 s⁵ on [0, 1] and its derivative in s."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


class _FootPath:
    """One foot's reference from the plan's contact schedule, not through its knots.

    Time stepping (the plan's): the force f_i(k) acts over [k dt, (k + 1) dt] and the foot
    touches at x(k + 1). On the robot a foot must stand on the ground while it pushes, so a
    stance run of intervals a … b has the foot planted at r_i(a + 1) over [a dt, (b + 1) dt];
    a swing between two stance runs goes from the lift-off point p₀ to the next touch-down
    point p₁, in x and y on a minimum-jerk curve; in z the change of height p₁z − p₀z on a
    minimum-jerk curve within the half of the swing nearer the higher end (the first half up
    a step, the second down one; on level ground none), plus a bump 64 h s³ (1 − s)³ (h at
    mid-swing), h the plan's highest foot knot above ``max(p₀z, p₁z)``, at least ``lift``.
    Measured on the 1 m walk (N = 30, dt 0.1 s): the Hermite curve through the knots reached
    the ground one interval late and the robot lost the stance foot at each switch. Why the
    apex over the higher end: on the 3 s step onto a 10 cm block the first front swing (22 cm
    forward and 10 cm up in one 0.125 s interval) on a minimum-jerk curve in z as in x, plus a
    4 cm bump, met the block's side 1 cm below its top and stayed there; rising in the first
    half, it is at the top's height where it crosses the edge, but the leg, 13 cm behind its
    reference when that swing ends, still meets the edge: swings that short are beyond the
    joint PD. (A rise to an apex and a descent from it, each a minimum-jerk half, made the
    level 3 s walk fall at 2.5 s: a faster lift-off and landing than the bump's.)
    """

    def __init__(self, plan: Plan, contacts: np.ndarray, foot: int, lift: float):
        dt, n = plan.dt, plan.knots
        positions = plan.states[:, 12 + 3 * foot : 15 + 3 * foot]
        self.segments = []  # (t0, t1, p0, p1, height) with height None: planted at p0
        k = 0
        while k < n:
            stance = bool(contacts[k])
            end = k
            while end + 1 < n and bool(contacts[end + 1]) == stance:
                end += 1
            if stance:
                place = positions[k + 1].copy()
                self.segments.append((k * dt, (end + 1) * dt, place, place, None))
            else:
                start = positions[k].copy() if not self.segments else self.segments[-1][3]
                # the next stance's place, x(end + 2); a swing that ends the plan: x(N)
                land = positions[min(end + 2, n)].copy()
                above = positions[k + 1 : end + 2, 2] - max(start[2], land[2])
                height = max(float(lift), float(np.max(above, initial=0.0)))
                self.segments.append((k * dt, (end + 1) * dt, start, land, height))
            k = end + 1
        self.end = self.segments[-1][3]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and velocity (3,) at time t; after the plan the last point, still."""
        for t0, t1, p0, p1, height in self.segments:
            if t < t1:
                if height is None:
                    return p0, np.zeros(3)
                length = t1 - t0
                s = (t - t0) / length
                blend, rate = _min_jerk(s)
                position = p0 + (p1 - p0) * blend
                velocity = (p1 - p0) * rate / length
                # z: the change of height within the half nearer the higher end, and a bump
                rise = p1[2] - p0[2]
                half = 2 * s if rise > 0 else 2 * s - 1
                blend, rate = _min_jerk(half)
                rate *= 2.0 if 0 < half < 1 else 0.0
                s = min(max(s, 0.0), 1.0)
                position[2] = p0[2] + rise * blend + height * 64 * s**3 * (1 - s) ** 3
                bump = height * 192 * (s**2 * (1 - s) ** 3 - s**3 * (1 - s) ** 2)
                velocity[2] = (rise * rate + bump) / length
                return position, velocity
        return self.end, np.zeros(3)


def _angle_rates_to_omega(euler: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """ω (world) = E(θ) θ̇ for Z-Y-X angles: ψ̇ e_z + ϑ̇ R_z e_y + φ̇ R_z R_y e_x (the inverse
    of :func:`~labkit.cito.model.euler_rates`, in closed form)."""
    yaw, pitch = euler[0], euler[1]
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    return (
        rates[0] * np.array([0.0, 0.0, 1.0])
        + rates[1] * np.array([-sy, cy, 0.0])
        + rates[2] * np.array([cy * cp, sy * cp, -sp])
    )


@dataclass(frozen=True)
class _Target:
    """The plan at one instant: CoM ``com`` and ``com_velocity``, ``euler`` and ``omega``
    (world), ``feet`` and ``feet_velocity`` (4, 3), the interval's ``forces`` (4, 3) and
    ``stance`` (4,) bool."""

    com: np.ndarray
    com_velocity: np.ndarray
    euler: np.ndarray
    omega: np.ndarray
    feet: np.ndarray
    feet_velocity: np.ndarray
    forces: np.ndarray
    stance: np.ndarray


class _Reference:
    """The plan at any time t: Hermite curves through the knots for the body, forces held per
    interval, the feet by :class:`_FootPath` (or Hermite curves too, ``swing=None``); after
    the plan's end its last positions at rest."""

    def __init__(self, plan: Plan, threshold: float, swing: float | None = 0.04):
        self.plan = plan
        times = plan.times
        rates = np.array(
            [euler_rates(e) @ w for e, w in zip(plan.euler, plan.angular_velocity, strict=True)]
        )
        self.com = CubicHermiteSpline(times, plan.com, plan.com_velocity)
        self.euler = CubicHermiteSpline(times, plan.euler, rates)
        self.contacts = plan.contacts(threshold)
        if swing is None:
            spline = CubicHermiteSpline(
                times, plan.states[:, 12:24], plan.states[:, 24:36].reshape(-1, 12)
            )
            self.paths = None
            self._spline = spline
        else:
            self.paths = [_FootPath(plan, self.contacts[:, i], i, swing) for i in range(4)]
        self.end = plan.duration

    def interval(self, t: float) -> int:
        return int(min(max(np.floor(t / self.plan.dt + 1e-9), 0), self.plan.knots - 1))

    def feet(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self.paths is None:
            t = min(t, self.end)
            moving = t < self.end
            return self._spline(t).reshape(4, 3), self._spline(t, 1).reshape(4, 3) * moving
        pairs = [path.at(t) for path in self.paths]
        return np.array([p for p, _ in pairs]), np.array([v for _, v in pairs])

    def at(self, t: float) -> _Target:
        """The :class:`_Target` at time t; after the plan's end its last pose, at rest."""
        k = self.interval(t)
        feet, feet_velocity = self.feet(t)
        moving = t < self.end
        t = min(t, self.end)
        euler = self.euler(t)
        omega = _angle_rates_to_omega(euler, self.euler(t, 1))
        return _Target(
            com=self.com(t),
            com_velocity=self.com(t, 1) * moving,
            euler=euler,
            omega=omega * moving,
            feet=feet,
            feet_velocity=feet_velocity,
            forces=self.plan.forces[k],
            stance=self.contacts[k],
        )


# ------------------------------------------------------------------ the result
@dataclass(frozen=True, eq=False)
class Tracking:
    """What :func:`track` measured, sampled every physics step.

    ``times`` (T,) s; ``com``/``com_planned`` (T, 3) the robot's and the plan's CoM;
    ``euler``/``euler_planned`` (T, 3) base orientation (yaw, pitch, roll); ``feet``/
    ``feet_planned`` (T, 4, 3) foot centres; ``contacts``/``contacts_planned`` (T, 4) feet
    touching the ground in MuJoCo / carrying force in the plan; ``torques`` (T, 12) the
    commanded joint torques (after the ±limit clip); ``qpos`` (T, nq) for videos.
    Errors: ``com_rms``, ``com_max`` (m), ``orientation_max`` (rad, the angle of
    R_d Rᵀ), ``foot_rms`` (m), ``final_com_error`` (m, ‖c − c_plan(N)‖ at the last sample).
    Verdict: ``fell`` (and ``fall_time``), ``reached`` (the plan's final CoM within
    ``tolerance`` m at the end, not fallen), ``duration`` the time asked for.
    """

    times: np.ndarray
    com: np.ndarray
    com_planned: np.ndarray
    euler: np.ndarray
    euler_planned: np.ndarray
    feet: np.ndarray
    feet_planned: np.ndarray
    contacts: np.ndarray
    contacts_planned: np.ndarray
    torques: np.ndarray
    qpos: np.ndarray
    com_rms: float
    com_max: float
    orientation_max: float
    foot_rms: float
    final_com_error: float
    fell: bool
    fall_time: float | None
    reached: bool
    tolerance: float
    duration: float
    torque_limit: float

    @property
    def success(self) -> bool:
        """The robot stayed up and ended at the plan's final CoM."""
        return self.reached and not self.fell

    @property
    def contact_agreement(self) -> float:
        """Fraction of (sample, foot) pairs where MuJoCo's contact is the plan's."""
        return float(np.mean(self.contacts == self.contacts_planned))

    @property
    def saturation(self) -> float:
        """Fraction of samples with some joint torque at its limit."""
        at_limit = np.abs(self.torques) >= self.torque_limit - 1e-9
        return float(np.mean(np.any(at_limit, axis=1)))

    @property
    def verdict(self) -> str:
        if self.fell:
            return f"fell at t = {self.fall_time:.2f} s"
        if not self.reached:
            return (
                f"stayed up but ended {self.final_com_error:.3f} m from the plan's final CoM "
                f"(tolerance {self.tolerance:g} m)"
            )
        return (
            f"reached the plan's final CoM within {self.final_com_error:.3f} m "
            f"(tolerance {self.tolerance:g} m)"
        )

    def __repr__(self) -> str:
        return (
            f"Tracking({self.times[-1]:.2f} s of {self.duration:.2f} s: {self.verdict};\n"
            f"  CoM error RMS {100 * self.com_rms:.1f} cm, max {100 * self.com_max:.1f} cm; "
            f"orientation max {np.degrees(self.orientation_max):.1f}°; "
            f"feet RMS {100 * self.foot_rms:.1f} cm;\n"
            f"  contacts as planned {100 * self.contact_agreement:.0f} % of foot-samples, "
            f"torque at the limit {100 * self.saturation:.0f} % of samples)"
        )


# ------------------------------------------------------------------ the run
def _check_robot(robot) -> Quadruped:
    if robot is None:
        return load_quadruped(scene="flat", actuation="torque")
    if not isinstance(robot, Quadruped):
        raise TypeError(
            f"robot must be a labkit Quadruped (labkit.load_quadruped(actuation='torque')), "
            f"got {type(robot).__name__}"
        )
    if robot.actuation != "torque":
        raise ValueError(
            "track writes joint torques: load the robot with "
            "labkit.load_quadruped(actuation='torque'), not the position servos"
        )
    return robot


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rotation_error(desired: np.ndarray, actual: np.ndarray) -> np.ndarray:
    """e_R (3,) in world axes: the axis-angle vector of R_d Rᵀ."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (desired @ actual.T).ravel())
    error = np.zeros(3)
    mujoco.mju_quat2Vel(error, quat, 1.0)
    return error


def _friction_cone(forces: np.ndarray, mu: float) -> np.ndarray:
    """Each row (f_x, f_y, f_z) with f_z ≥ 0 and ‖(f_x, f_y)‖ ≤ μ f_z (tangential scaled)."""
    out = forces.copy()
    out[:, 2] = np.maximum(out[:, 2], 0.0)
    tangential = np.linalg.norm(out[:, :2], axis=1)
    limit = mu * out[:, 2]
    scale = np.where(tangential > limit, limit / np.maximum(tangential, 1e-12), 1.0)
    out[:, :2] *= scale[:, None]
    return out


def _share(a, wrench, prior, weight, start, blocks, tau, limits, mu) -> np.ndarray:
    """The base wrench shared as a small QP (SLSQP):

        min ‖A f − w‖² + λ ‖f − f_plan‖²   s.t.  f in the friction pyramid (μ), f^N ≥ 0,
                                                 −τ_max ≤ τ₀ − Jᵀ f ≤ τ_max per leg,

    τ₀ the leg's torques before the forces (bias and PD), so that the forces asked for are
    ones the motors can give. Where SLSQP fails (τ₀ alone past the limit) the least-squares
    ``start`` is kept."""
    size = start.size
    rows = []
    for j in range(size // 3):
        for axis in (0, 1):
            for sign in (1.0, -1.0):
                row = np.zeros(size)
                row[3 * j + 2], row[3 * j + axis] = mu, -sign
                rows.append(row)
    pyramid = np.array(rows)
    jt = np.zeros((size, size))
    for j, block in enumerate(blocks):
        jt[3 * j : 3 * j + 3, 3 * j : 3 * j + 3] = block.T
    g = np.vstack([pyramid, jt, -jt])
    h = np.concatenate([np.zeros(len(rows)), limits - tau, limits + tau])
    if np.all(g @ start + h >= 0):  # the unconstrained optimum is feasible: it is the QP's
        return start
    hessian = 2 * (a.T @ a + weight * np.eye(size))
    linear = -2 * (a.T @ wrench + weight * prior)
    x0 = start.copy()
    x0[2::3] = np.maximum(x0[2::3], 0.0)
    result = minimize(
        lambda f: 0.5 * f @ hessian @ f + linear @ f,
        x0,
        jac=lambda f: hessian @ f + linear,
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": lambda f: g @ f + h, "jac": lambda f: g}],
        options={"maxiter": 50, "ftol": 1e-8},
    )
    return result.x if result.success else start


class _Tracker:
    """The controller of the module docstring, bound to one robot and one plan."""

    def __init__(
        self,
        robot: Quadruped,
        plan: Plan,
        gains: TrackingGains,
        threshold: float,
        swing: float | None = 0.04,
    ):
        self.robot, self.model, self.data = robot, robot.model, robot.data
        self.plan, self.gains = plan, gains
        self.reference = _Reference(plan, threshold, swing)
        self.late = np.zeros(4)  # s a planned stance foot has been waiting for the ground
        self.landed = np.ones(4, dtype=bool)  # touched since its stance began
        self.legs = LegKinematics(robot)
        self.base = robot.base_id
        joint = self.model.body_jntadr[self.base]
        self.base_qpos = int(self.model.jnt_qposadr[joint])
        self.base_dof = int(self.model.jnt_dofadr[joint])
        self.qpos_adr, self.dof_adr = robot.qpos_adr, robot.dof_adr
        self.actuators = robot.actuator_ids
        self.limits = robot.torque_limits
        self.mass = robot.total_mass
        self.jac = np.zeros((12, self.model.nv))
        self.inertia = np.eye(3)  # I_B, set by start()
        self.foot_radius = float(robot.model.geom_size[robot.foot_geoms[0], 0])

    # ---------------------------------------------------------- state
    def _base_rotation(self) -> np.ndarray:
        return self.data.xmat[self.base].reshape(3, 3).copy()

    def _foot_jacobians(self) -> np.ndarray:
        for k, site in enumerate(self.robot.foot_sites):
            mujoco.mj_jacSite(self.model, self.data, self.jac[3 * k : 3 * k + 3], None, int(site))
        return self.jac

    def _leg(self, jac: np.ndarray, k: int) -> np.ndarray:
        """Leg k's (3, 3) block of the feet's Jacobian ``jac``: foot k against its joints."""
        return jac[3 * k : 3 * k + 3][:, self.dof_adr[3 * k : 3 * k + 3]]

    def _minus_jt_f(self, tau: np.ndarray, jac: np.ndarray, forces: np.ndarray, legs) -> None:
        """τ_j −= J_jᵀ f_k for each leg k in ``legs``: its foot pushes the ground with −f_k."""
        for k in legs:
            tau[3 * k : 3 * k + 3] -= self._leg(jac, k).T @ forces[k]

    # ---------------------------------------------------------- start
    def pose(self, com: np.ndarray, euler: np.ndarray, feet: np.ndarray) -> None:
        """Put the robot's qpos where its CoM is ``com``, its base at ``euler`` and its feet
        at ``feet`` (4, 3) (the legs by IK), from the stand; kinematics computed."""
        model, data = self.model, self.data
        mujoco.mj_resetDataKeyframe(model, data, self.robot.stand_key)
        rot = rotation(euler)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rot.ravel())
        data.qpos[self.base_qpos + 3 : self.base_qpos + 7] = quat
        mujoco.mj_fwdPosition(model, data)  # subtree_com needs the kinematics and mj_comPos
        offset = data.subtree_com[self.base] - data.qpos[self.base_qpos : self.base_qpos + 3]
        base = com - offset
        for _ in range(6):  # the CoM moves with the legs: a few fixed-point rounds (1e-9 m)
            data.qpos[self.base_qpos : self.base_qpos + 3] = base
            data.qpos[self.qpos_adr] = self.legs.inverse((feet - base) @ rot)
            mujoco.mj_fwdPosition(model, data)
            base = base + com - data.subtree_com[self.base]
        data.qpos[self.base_qpos : self.base_qpos + 3] = base
        mujoco.mj_fwdPosition(model, data)

    def start(self, knot: int = 0) -> None:
        """Put the robot at the plan's state ``knot``, its feet moving as planned."""
        model, data = self.model, self.data
        x0 = self.plan.states[knot]
        rot = rotation(x0[3:6])
        self.pose(x0[0:3], x0[3:6], x0[12:24].reshape(4, 3))
        data.qvel[:] = 0.0
        data.qvel[self.base_dof : self.base_dof + 3] = x0[6:9]
        data.qvel[self.base_dof + 3 : self.base_dof + 6] = rot.T @ x0[9:12]
        mujoco.mj_forward(model, data)
        # joint rates that give the planned foot velocities: J_j q̇_j = ṙ − J_b v_b per leg
        jac = self._foot_jacobians()
        base_dofs = slice(self.base_dof, self.base_dof + 6)
        wanted = x0[24:36] - jac[:, base_dofs] @ data.qvel[base_dofs]
        for k in range(4):
            data.qvel[self.dof_adr[3 * k : 3 * k + 3]] = np.linalg.lstsq(
                self._leg(jac, k), wanted[3 * k : 3 * k + 3], rcond=1e-6
            )[0]
        data.time = 0.0
        mujoco.mj_forward(model, data)
        self.inertia = self.robot.base_inertia()  # body axes, at the start; I_W = R I_B Rᵀ

    # ---------------------------------------------------------- control
    def control(self, t: float):
        """Torques (12,) at time t from the state mj_step1 left in ``data``; also the
        reference (for the record)."""
        model, data, gains = self.model, self.data, self.gains
        target = self.reference.at(t)
        c_d, v_d, euler_d, omega_d = target.com, target.com_velocity, target.euler, target.omega
        feet_d, feet_v_d, f_plan, stance = (
            target.feet, target.feet_velocity, target.forces, target.stance
        )  # fmt: skip
        rot_d = rotation(euler_d)
        rot = self._base_rotation()
        base = data.qpos[self.base_qpos : self.base_qpos + 3]
        com = data.subtree_com[self.base].copy()
        mujoco.mj_subtreeVel(model, data)
        com_vel = data.subtree_linvel[self.base].copy()
        omega = rot @ data.qvel[self.base_dof + 3 : self.base_dof + 6]

        # touch-down: a planned stance foot that has not yet touched the ground since its
        # stance began keeps moving down (not one that loses the ground later: measured on
        # the crawl, pushing those down raised the CoM error RMS from 1.9 to 8.8 cm)
        touching = self.robot.foot_contacts()
        self.landed = stance & (self.landed | touching)
        waiting = stance & ~self.landed
        self.late = np.where(waiting, self.late + model.opt.timestep, 0.0)
        feet_d = feet_d.copy()
        feet_d[:, 2] -= np.minimum(_REACH_SPEED * self.late, _REACH)
        feet_v_d = feet_v_d.copy()
        feet_v_d[waiting, 2] -= _REACH_SPEED * (_REACH_SPEED * self.late[waiting] < _REACH)

        # 1. IK and joint PD: the base where it puts the CoM at c_d with the current b
        offset = com - base
        base_d = c_d - rot_d @ (rot.T @ offset)
        base_v_d = v_d - np.cross(omega_d, rot_d @ (rot.T @ offset))
        q_d = self.legs.inverse((feet_d - base_d) @ rot_d)
        relative_v = (feet_v_d - base_v_d - np.cross(omega_d, feet_d - base_d)) @ rot_d
        jac = self._foot_jacobians()
        qd_d = np.zeros(12)
        for k in range(4):
            block = rot.T @ self._leg(jac, k)  # base-frame leg Jacobian
            qd_d[3 * k : 3 * k + 3] = np.linalg.solve(
                block.T @ block + 1e-4 * np.eye(3), block.T @ relative_v[k]
            )
        kp = np.where(np.repeat(stance, 3), gains.stance_kp, gains.joint_kp)
        kd = np.where(np.repeat(stance, 3), gains.stance_kd, gains.joint_kd)
        q, qd = data.qpos[self.qpos_adr], data.qvel[self.dof_adr]
        tau = data.qfrc_bias[self.dof_adr] + kp * (q_d - q) + kd * (qd_d - qd)

        # 2 and 3. the planned forces, with the base feedback shared among the feet that
        # the plan has in stance and that touch the ground (measured on the crawl: pushing a
        # foot that lands late toward the ground with its share of the wrench tipped the
        # robot over at touch-down)
        feet = data.site_xpos[self.robot.foot_sites]
        planned = f_plan * stance[:, None]
        grounded = stance | (feet_d[:, 2] < self.foot_radius + _GROUNDED)
        loaded = grounded & touching
        forces = np.zeros((4, 3))
        if gains.feedforward and np.any(loaded):
            forces[loaded] = planned[loaded]
        if gains.feedback and np.any(loaded):
            inertia_w = rot @ self.inertia @ rot.T
            wrench = np.concatenate(
                [
                    planned.sum(axis=0) * gains.feedforward
                    + self.mass * (gains.com_kp * (c_d - com) + gains.com_kd * (v_d - com_vel)),
                    np.cross(feet_d - c_d, planned).sum(axis=0) * gains.feedforward
                    + inertia_w
                    @ (
                        gains.orientation_kp * _rotation_error(rot_d, rot)
                        + gains.orientation_kd * (omega_d - omega)
                    ),
                ]
            )
            legs = np.flatnonzero(loaded)
            a = np.zeros((6, 3 * len(legs)))
            for j, k in enumerate(legs):
                a[:3, 3 * j : 3 * j + 3] = np.eye(3)
                a[3:, 3 * j : 3 * j + 3] = _skew(feet[k] - com)
            prior, weight = forces[legs].ravel(), gains.regularisation
            solved = np.linalg.solve(
                a.T @ a + weight * np.eye(3 * len(legs)), a.T @ wrench + weight * prior
            )
            if gains.torque_aware:
                blocks = [self._leg(jac, k) for k in legs]
                solved = _share(a, wrench, prior, weight, solved, blocks,
                                np.concatenate([tau[3 * k : 3 * k + 3] for k in legs]),
                                np.concatenate([self.limits[3 * k : 3 * k + 3] for k in legs]),
                                gains.friction / np.sqrt(2))  # fmt: skip
            forces[legs] = solved.reshape(-1, 3)
        forces = _friction_cone(forces, gains.friction)
        self._minus_jt_f(tau, jac, forces, np.flatnonzero(loaded))
        tau = np.clip(tau, -self.limits, self.limits)
        return tau, (c_d, euler_d, feet_d, stance)


def plan_poses(
    plan: Plan,
    times,
    robot: Quadruped | None = None,
    *,
    contact_threshold: float = 1.0,
    swing: float | None = 0.04,
) -> np.ndarray:
    """The robot's ``qpos`` (T, nq) posed where the plan says at each of ``times`` (s): the CoM
    and the base's orientation on the plan's curves, the feet on the reference :func:`track`
    follows (the plan's schedule, ``swing``), the legs by inverse kinematics. Kinematics only,
    to look at what a plan asks of the robot (no physics: :func:`track` says whether it can).
    ``robot`` (default ``labkit.load_quadruped(actuation="torque")``) is not changed."""
    if not isinstance(plan, Plan):
        raise TypeError(f"plan must be a labkit.cito.Plan, got {type(plan).__name__}")
    if robot is None:
        robot = load_quadruped(actuation="torque")
    if not isinstance(robot, Quadruped):
        raise TypeError(f"robot must be a labkit Quadruped, got {type(robot).__name__}")
    times = np.asarray(times, dtype=float).reshape(-1)
    if not np.all(np.isfinite(times)):
        raise ValueError("times must be finite seconds")
    posed = Quadruped(robot.model)
    poser = _Tracker(posed, plan, TrackingGains(), float(contact_threshold), swing)
    qpos = np.empty((len(times), robot.model.nq))
    for row, t in enumerate(times):
        target = poser.reference.at(float(t))
        poser.pose(target.com, target.euler, target.feet)
        qpos[row] = posed.data.qpos
    return qpos


def plan_torques(plan: Plan, robot: Quadruped | None = None) -> np.ndarray:
    """Joint torques (N, 12) that the plan's forces need at each knot, quasi-statically:
    τ(k) = g_j(q(k)) − Σ_i J_{j,i}(q(k))ᵀ f_i(k), the robot posed at x(k) by the tracker's IK
    (leg inertia and speed left out). Compared with the motors' limit (80 N·m) it says
    before any simulation whether the planned forces are within the robot's reach.
    ``robot``'s ``data`` is overwritten."""
    if not isinstance(plan, Plan):
        raise TypeError(f"plan must be a labkit.cito.Plan, got {type(plan).__name__}")
    robot = _check_robot(robot)
    tracker = _Tracker(robot, plan, TrackingGains(), 1.0)
    model, data = robot.model, robot.data
    out = np.zeros((plan.knots, 12))
    for k in range(plan.knots):
        tracker.start(k)
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        jac = tracker._foot_jacobians()
        tau = data.qfrc_bias[tracker.dof_adr].copy()
        tracker._minus_jt_f(tau, jac, plan.forces[k], range(4))
        out[k] = tau
    robot.reset()
    return out


def scene_robot(task: Task) -> Quadruped:
    """The torque-driven quadruped (``load_quadruped(actuation="torque")``) on ``task``'s
    ground: its block as a MuJoCo box (sharp edges where the plan's terrain rises over
    ``terrain.edge``, 2 cm) and each obstacle cylinder as a vertical capsule of its radius
    up to 1.5 m, so that :func:`track` follows a step-up or a navigation plan where it was
    planned."""
    if not isinstance(task, Task):
        raise TypeError(f"task must be a labkit.cito.Task, got {type(task).__name__}")
    obstacles = []
    if task.terrain.block is not None:
        x0, x1, y0, y1, top = task.terrain.block
        obstacles.append(
            Box(
                pos=((x0 + x1) / 2, (y0 + y1) / 2, top / 2),
                size=((x1 - x0) / 2, (y1 - y0) / 2, top / 2),
                name="block",
                rgba=(0.6, 0.6, 0.65, 1.0),
            )
        )
    for i, (x, y, radius) in enumerate(task.obstacles):
        obstacles.append(
            Capsule(start=(x, y, 0.0), end=(x, y, 1.5), radius=radius, name=f"cylinder_{i}")
        )
    return load_quadruped(obstacles=obstacles, actuation="torque")


def track(
    plan: Plan,
    robot: Quadruped | None = None,
    *,
    gains: TrackingGains | None = None,
    duration: float | None = None,
    tolerance: float = 0.1,
    contact_threshold: float = 1.0,
    swing: float | None = 0.04,
) -> Tracking:
    """Run ``plan`` on ``robot`` (default ``labkit.load_quadruped(actuation="torque")`` on
    flat ground; :func:`scene_robot` for a task's block and obstacles) with the controller of
    the module docstring for ``duration`` s (default the plan's; longer holds the final pose)
    and say how well it followed.

    The robot's ``data`` is overwritten: it starts at the plan's first state. A foot is in
    the plan's stance when it carries more than ``contact_threshold`` N. ``tolerance`` (m):
    how near the plan's final CoM the robot must end to have ``reached`` it. ``swing``: the
    feet follow the plan's contact schedule (planted while they push, a minimum-jerk swing at
    least ``swing`` m high between; see ``_FootPath``); ``None`` for Hermite curves through
    the plan's foot knots instead.
    """
    if not isinstance(plan, Plan):
        raise TypeError(
            f"plan must be a labkit.cito.Plan (states (N + 1, 36), inputs (N, 24)), "
            f"got {type(plan).__name__}"
        )
    robot = _check_robot(robot)
    gains = TrackingGains() if gains is None else gains
    if not isinstance(gains, TrackingGains):
        raise TypeError(f"gains must be a TrackingGains, got {type(gains).__name__}")
    duration = plan.duration if duration is None else float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be a positive distance in m, got {tolerance!r}")

    if swing is not None and not (np.isfinite(swing) and swing >= 0):
        raise ValueError(f"swing must be a lift height ≥ 0 in m or None, got {swing!r}")
    tracker = _Tracker(robot, plan, gains, float(contact_threshold), swing)
    tracker.start()
    model, data = robot.model, robot.data
    steps = int(round(duration / model.opt.timestep))
    rows = {
        key: [] for key in ("t", "c", "cp", "e", "ep", "f", "fp", "touch", "stance", "tau", "q")
    }
    fell, fall_time = False, None
    for _ in range(steps + 1):
        mujoco.mj_step1(model, data)
        t = float(data.time)
        tau, (c_d, euler_d, feet_d, stance) = tracker.control(t)
        rot = tracker._base_rotation()
        com = data.subtree_com[tracker.base].copy()
        rows["t"].append(t)
        rows["c"].append(com)
        rows["cp"].append(c_d)
        rows["e"].append(rotation_to_euler(rot))
        rows["ep"].append(euler_d)
        rows["f"].append(data.site_xpos[robot.foot_sites].copy())
        rows["fp"].append(feet_d)
        rows["touch"].append(robot.foot_contacts())
        rows["stance"].append(stance.copy())
        rows["tau"].append(tau)
        rows["q"].append(data.qpos.copy())
        if rot[2, 2] < _UPRIGHT or com[2] < _LOW * c_d[2]:
            fell, fall_time = True, t
            break
        if len(rows["t"]) > steps:
            break
        data.ctrl[tracker.actuators] = tau
        mujoco.mj_step2(model, data)

    array = {key: np.array(value) for key, value in rows.items()}
    for value in array.values():
        value.flags.writeable = False
    com_error = np.linalg.norm(array["c"] - array["cp"], axis=1)
    angles = np.array(
        [
            np.linalg.norm(_rotation_error(rotation(ep), rotation(e)))
            for e, ep in zip(array["e"], array["ep"], strict=True)
        ]
    )
    final = float(np.linalg.norm(array["c"][-1] - plan.com[-1]))
    return Tracking(
        times=array["t"],
        com=array["c"],
        com_planned=array["cp"],
        euler=array["e"],
        euler_planned=array["ep"],
        feet=array["f"],
        feet_planned=array["fp"],
        contacts=array["touch"],
        contacts_planned=array["stance"],
        torques=array["tau"],
        qpos=array["q"],
        com_rms=float(np.sqrt(np.mean(com_error**2))),
        com_max=float(com_error.max()),
        orientation_max=float(angles.max()),
        foot_rms=float(np.sqrt(np.mean(np.sum((array["f"] - array["fp"]) ** 2, axis=2)))),
        final_com_error=final,
        fell=fell,
        fall_time=fall_time,
        reached=bool(not fell and final <= tolerance),
        tolerance=float(tolerance),
        duration=duration,
        torque_limit=float(robot.torque_limits.max()),
    )
