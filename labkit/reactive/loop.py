"""The 1 kHz closed loop of reactive control and its metrics.

* :class:`SinusoidPath` — a known obstacle path ``c + a sin(2π t / T + φ)`` and
  its velocity, for the moving (mocap) obstacle.
* :func:`simulate` — MuJoCo at its 1 kHz time step, the controller called every
  step with ``(t, q, q̇)``; a velocity command is integrated into the position
  servos' reference, a torque command is applied directly. The loop measures
  the clearance itself, with its own ``MjData``, so nothing the controller
  returns is trusted.
* :class:`Run` — what the loop recorded, and the metrics: success (the goal
  reached within a tolerance and a time), minimum clearance over the run, time
  to goal, stall detection (a local minimum: the end effector stopped away
  from the goal).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import compress

import mujoco
import numpy as np

from labkit.reactive.proximity import _Prefilter, _select, robot_link_geoms
from labkit.robots.arm import FrankaArm
from labkit.validation import whole

__all__ = [
    "ACCELERATION_LIMITS",
    "MODES",
    "ClearanceMonitor",
    "Run",
    "SinusoidPath",
    "clearance_along",
    "detect_stall",
    "simulate",
]

#: the command a controller returns: joint velocities (rad/s) or joint torques (N m)
MODES = ("velocity", "torque")

#: the Franka's joint acceleration limits (rad/s², Franka Control Interface documentation);
#: the real robot rejects velocity commands that change faster
ACCELERATION_LIMITS = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])


# --------------------------------------------------------------- obstacle path
@dataclass(frozen=True)
class SinusoidPath:
    """The path ``p(t) = center + amplitude · sin(2π t / period + phase)`` of a moving obstacle.

    Its velocity is ``ṗ(t) = amplitude · (2π / period) · cos(2π t / period + phase)``.
    """

    center: Sequence[float]
    amplitude: Sequence[float]
    period: float
    phase: float = 0.0

    def __post_init__(self):
        for name in ("center", "amplitude"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValueError(f"SinusoidPath.{name} must be 3 finite numbers, got {value!r}")
            object.__setattr__(self, name, value)
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"SinusoidPath.period must be positive seconds, got {self.period!r}")

    def position(self, t: float) -> np.ndarray:
        return self.center + self.amplitude * math.sin(2 * math.pi * t / self.period + self.phase)

    def velocity(self, t: float) -> np.ndarray:
        omega = 2 * math.pi / self.period
        return self.amplitude * omega * math.cos(omega * t + self.phase)


# ------------------------------------------------------------------ clearance
class ClearanceMonitor:
    """The smallest signed distance between the moving robot geoms and chosen obstacles.

    It reads positions from a simulation ``MjData`` but runs the kinematics on
    its own copy, and measures every pair with ``mj_geomDistance`` (pairs that
    are farther apart than ``distmax`` by their bounds are skipped). A
    clearance of ``distmax`` means "at least ``distmax``".
    """

    def __init__(
        self, arm: FrankaArm, obstacles: Sequence[str] | str | None = None, distmax: float = 0.2
    ):
        if not (math.isfinite(distmax) and distmax > 0):
            raise ValueError(f"distmax must be a positive distance, got {distmax!r}")
        pool = {arm.model.geom(int(g)).name: int(g) for g in arm.obstacle_geoms}
        if obstacles is None:
            ids = [g for name, g in pool.items() if name != "floor"]
        else:
            ids = _select(obstacles, pool, "obstacles")
        if not ids:
            raise ValueError("no obstacles to measure the clearance to")
        robot_ids = [arm.model.geom(name).id for name in robot_link_geoms(arm)]
        model = arm.model
        self.robot = np.array([r for r in robot_ids for _ in ids], dtype=int)
        self.obstacle = np.array([o for _ in robot_ids for o in ids], dtype=int)
        self._items = list(zip(self.robot.tolist(), self.obstacle.tolist(), strict=True))
        self.model, self.data, self.distmax = model, mujoco.MjData(model), float(distmax)
        self._near = _Prefilter(model, self.data, self.robot, self.obstacle)
        self.names = [model.geom(g).name for g in range(model.ngeom)]
        self._fromto = np.zeros(6)
        self.closest: tuple[str, str] = ("", "")

    def __call__(self, sim: mujoco.MjData) -> float:
        """Clearance (m) of the state ``sim`` (negative: penetration depth)."""
        data, model = self.data, self.model
        data.qpos[:] = sim.qpos
        if model.nmocap:
            data.mocap_pos[:] = sim.mocap_pos
            data.mocap_quat[:] = sim.mocap_quat
        mujoco.mj_kinematics(model, data)
        near = self._near(data, self.distmax)
        best, closest = self.distmax, None
        geom_distance, distmax, fromto = mujoco.mj_geomDistance, self.distmax, self._fromto
        for r, o in compress(self._items, near):
            d = geom_distance(model, data, r, o, distmax, fromto)
            if d < best:
                best, closest = d, (r, o)
        self.closest = ("", "") if closest is None else tuple(self.names[g] for g in closest)
        return float(best)


# ---------------------------------------------------------------------- runs
def detect_stall(
    positions: np.ndarray, dt: float, window: float = 0.5, speed: float = 0.01
) -> bool:
    """Whether the last ``window`` seconds of ``positions`` (T, 3) moved slower than ``speed``.

    The end effector travelled less than ``speed · window`` metres (net
    displacement) over the window: the field has (nearly) come to rest. Away
    from the goal that is a stall in a local minimum.
    """
    positions = np.asarray(positions, dtype=float)
    count = int(round(window / dt))
    if count < 1 or len(positions) <= count:
        return False
    return bool(np.linalg.norm(positions[-1] - positions[-1 - count]) < speed * window)


@dataclass
class Run:
    """One closed-loop run, sampled every ``dt`` seconds, and its metrics.

    ``clearance[k]`` is the grader-side minimum signed distance between the
    robot and the obstacles at ``t[k]``; ``goal_error[k] = ‖x_ee(t_k) - x_goal‖``.
    """

    t: np.ndarray
    q: np.ndarray
    ee: np.ndarray
    clearance: np.ndarray
    goal: np.ndarray
    tolerance: float
    dt: float
    closest: list[tuple[str, str]] = field(default_factory=list)
    obstacle: np.ndarray | None = None  # (T, 3) moving-obstacle positions, when there is one

    @property
    def goal_error(self) -> np.ndarray:
        return np.linalg.norm(self.ee - self.goal, axis=1)

    @property
    def time_to_goal(self) -> float:
        """First time the end effector is within ``tolerance`` of the goal (``nan`` if never)."""
        inside = np.flatnonzero(self.goal_error <= self.tolerance)
        return float(self.t[inside[0]]) if len(inside) else math.nan

    @property
    def reached(self) -> bool:
        """The goal was reached, and the end effector is within tolerance at the end."""
        return bool(np.isfinite(self.time_to_goal) and self.goal_error[-1] <= self.tolerance)

    @property
    def min_clearance(self) -> float:
        return float(self.clearance.min())

    @property
    def min_clearance_time(self) -> float:
        return float(self.t[int(np.argmin(self.clearance))])

    @property
    def stalled(self) -> bool:
        """Came to rest away from the goal (a local minimum), see :func:`detect_stall`."""
        return (not self.reached) and detect_stall(self.ee, self.dt)

    def summary(self) -> dict:
        """The metrics as plain numbers (for tables and feedback)."""
        return {
            "reached": self.reached,
            "time_to_goal": self.time_to_goal,
            "final_error": float(self.goal_error[-1]),
            "min_clearance": self.min_clearance,
            "stalled": self.stalled,
        }


def simulate(
    arm: FrankaArm,
    controller: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    duration: float,
    goal,
    *,
    mode: str = "velocity",
    q0=None,
    obstacles: Sequence[str] | str | None = None,
    tolerance: float = 0.02,
    path: SinusoidPath | None = None,
    moving_obstacle: str = "moving_obstacle",
    record_every: int = 1,
    on_step: Callable[[float, np.ndarray], None] | None = None,
    acceleration_limits=None,
) -> Run:
    """Run ``controller`` in closed loop on the simulated ``arm`` for ``duration`` seconds.

    Every MuJoCo step (``arm.model.opt.timestep``, 1 ms) the controller is
    called as ``controller(t, q, q̇)`` and returns a (7,) command:

    * ``mode="velocity"`` (position-actuated arm): joint velocities ``q̇_cmd``,
      scaled down as a whole to the velocity limits and integrated into the servo reference,
      ``q_ref ← clip(q_ref + q̇_cmd Δt, lower, upper)``; the servos get
      ``q_ref + (k_v / k_p) q̇_cmd``, which cancels the lag their damping
      would cause. With ``acceleration_limits`` (rad/s², e.g.
      :data:`ACCELERATION_LIMITS`, the real Franka's) the change of ``q̇_cmd``
      from one step to the next is scaled down as a whole to ``a_max Δt``, as
      the robot's own rate limiter does: the arm cannot change its velocity at
      once (default: no limit, an ideal velocity source);
    * ``mode="torque"`` (torque-actuated arm): joint torques, clipped to the
      torque limits. Gravity compensation is the controller's job.

    The arm starts at rest at ``q0`` (default ``arm.home``). With ``path``,
    the mocap body ``moving_obstacle`` follows ``path.position(t)``. The
    clearance to ``obstacles`` (default: all but the floor) is measured by a
    :class:`ClearanceMonitor` every ``record_every`` steps. ``on_step(t,
    command)`` sees each converted command (e.g. to check it). ``arm.data``
    is advanced in place.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; valid modes: {', '.join(MODES)}")
    position_servos = arm.model.actuator_biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE
    if position_servos != (mode == "velocity"):
        actuation = "position" if mode == "velocity" else "torque"
        raise ValueError(
            f"mode {mode!r} needs an arm loaded with actuation={actuation!r} "
            f"(labkit.load_arm(scene, actuation={actuation!r}))"
        )
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive seconds, got {duration!r}")
    goal = np.asarray(goal, dtype=float)
    if goal.shape != (3,) or not np.all(np.isfinite(goal)):
        raise ValueError(f"goal must be an end-effector position (3 numbers), got {goal!r}")
    record_every = whole(record_every, "record_every")
    if acceleration_limits is not None:
        if mode != "velocity":
            raise ValueError("acceleration_limits apply to velocity commands (mode='velocity')")
        acceleration_limits = np.broadcast_to(np.asarray(acceleration_limits, dtype=float), (7,))
        if not np.all(np.isfinite(acceleration_limits) & (acceleration_limits > 0)):
            raise ValueError(
                f"acceleration_limits must be positive rad/s², got {acceleration_limits!r}"
            )
    model, data = arm.model, arm.data
    mocap = -1
    if path is not None:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, moving_obstacle)
        mocap = int(model.body_mocapid[body]) if body >= 0 else -1
        if mocap < 0:
            raise ValueError(f"the scene has no moving (mocap) obstacle {moving_obstacle!r}")
        data.mocap_pos[mocap] = path.position(0.0)
    arm.set_q(arm.home if q0 is None else q0)
    data.time = 0.0
    monitor = ClearanceMonitor(arm, obstacles)
    dt = model.opt.timestep
    steps = int(round(duration / dt))
    qa, va = arm._qslice, arm.dof_adr
    lower, upper, vmax, tmax = arm.lower, arm.upper, arm.velocity_limits, arm.torque_limits
    reference = data.qpos[qa].copy()
    previous = np.zeros(7)  # the last velocity command (the arm starts at rest)
    max_change = None if acceleration_limits is None else acceleration_limits * model.opt.timestep
    # A position servo tau = kp (ctrl - q) - kv q̇ trails a moving reference by (kv / kp) q̇;
    # feeding that forward makes it track the commanded velocity without lag.
    lag = (
        -model.actuator_biasprm[:7, 2] / model.actuator_gainprm[:7, 0] if mode == "velocity" else 0
    )
    ee_site = arm.ee_site
    rows = steps // record_every + 1
    t_log, q_log, ee_log = np.zeros(rows), np.zeros((rows, 7)), np.zeros((rows, 3))
    clearance, closest = np.zeros(rows), []
    obstacle_log = np.zeros((rows, 3)) if mocap >= 0 else None

    def record(row: int) -> None:
        t_log[row] = data.time
        q_log[row] = data.qpos[qa]
        # site_xpos after mj_step belongs to the state before the step: recompute from qpos.
        clearance[row] = monitor(data)
        ee_log[row] = monitor.data.site_xpos[ee_site]
        closest.append(monitor.closest)
        if obstacle_log is not None:
            obstacle_log[row] = data.mocap_pos[mocap]

    record(0)
    for step in range(1, steps + 1):
        t = data.time
        if mocap >= 0:
            data.mocap_pos[mocap] = path.position(t)
        command = np.asarray(controller(t, data.qpos[qa].copy(), data.qvel[va].copy()), float)
        if command.shape != (7,):
            raise ValueError(f"the controller must return a (7,) command, got {command.shape}")
        if on_step is not None:
            on_step(t, command)
        if mode == "velocity":
            # Scale the whole vector (not joint by joint): clipping would turn its direction.
            qdot = command / max(1.0, float(np.max(np.abs(command) / vmax)))
            if max_change is not None:
                change = qdot - previous
                qdot = previous + change / max(1.0, float(np.max(np.abs(change) / max_change)))
                previous = qdot
            reference = np.clip(reference + qdot * dt, lower, upper)
            data.ctrl[:7] = reference + lag * qdot
        else:
            data.ctrl[:7] = np.clip(command, -tmax, tmax)
        mujoco.mj_step(model, data)
        if step % record_every == 0:
            record(step // record_every)
    return Run(
        t=t_log,
        q=q_log,
        ee=ee_log,
        clearance=clearance,
        goal=goal,
        tolerance=float(tolerance),
        dt=dt * record_every,
        closest=closest,
        obstacle=obstacle_log,
    )


def clearance_along(
    arm: FrankaArm, run: Run, obstacles: Sequence[str], distmax: float = 1.0, every: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """Times and clearances (m, up to ``distmax``) between ``arm`` and ``obstacles`` at every
    ``every``-th step of ``run``, moving obstacles where the run recorded them. It moves the
    simulation state of ``arm``: pass the arm the run was simulated with, or a copy."""
    every = whole(every, "every")
    monitor = ClearanceMonitor(arm, list(obstacles), distmax=distmax)
    moving = []
    if run.obstacle is not None:  # the moving obstacles among them (mocap bodies of that name)
        for name in obstacles:
            body = mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_BODY, name)
            if body >= 0 and arm.model.body_mocapid[body] >= 0:
                moving.append(name)
    gaps = []
    for index in range(0, len(run.q), every):
        arm.set_q(run.q[index])
        for name in moving:
            arm.set_obstacle_position(name, run.obstacle[index])
        gaps.append(monitor(arm.data))
    return run.t[::every], np.array(gaps)
