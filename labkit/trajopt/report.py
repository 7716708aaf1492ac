"""The numbers that compare Franka trajectories: peak torques, path length, jerk, clearance.

:func:`trajectory_report` measures what the notebook's comparison table shows, for knots
``q_0 … q_N`` under the discrete model of :mod:`labkit.trajopt.problem` (torques ``τ_k``
by ``mj_inverse`` on the central differences, ``dt`` apart)::

    peak torque ratio     max_j max_k |τ_k,j| / τ_max,j        (≤ 1: within the limits)
    path length           Σ_k ‖q_{k+1} − q_k‖                  (joint space, rad)
    jerk                  Σ_k ‖(q̈_{k+1} − q̈_k) / dt‖² dt       (rad²/s⁵)
    min clearance         min over the samples of the signed distance between the arm's
                          moving links and the environment's geoms (m; < 0: a penetration)

and the same ratios for the interval velocities and the torque rates
(:class:`TrajectoryReport` says each). The clearance is MuJoCo's ``mj_geomDistance``,
capped at ``distmax``, at the samples of :func:`~labkit.trajopt.verify.sample_trajectory`:
the configurations the grader's collision check looks at, ``resolution`` per interval.

Why these: the check says what is wrong; the report says by how much a trajectory stays
clear, of its limits and of the obstacles, and how long and smooth it is — what the
notebook compares the optimisers by, next to the check of each. ``link0`` and ``link1``
are left out of the clearance: their distance to everything is the same in every
configuration, a constant that says nothing about the trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from labkit.trajopt.problem import TrajectoryProblem, finite_differences, interval_velocities
from labkit.trajopt.verify import sample_trajectory

__all__ = ["TrajectoryReport", "trajectory_report"]

#: bodies whose distance to everything is the same in every configuration (link0 is fixed,
#: link1's capsule lies on joint 1's axis), left out of the clearance
_FIXED_DISTANCE_BODIES = ("link0", "link1")


@dataclass(frozen=True, eq=False)
class TrajectoryReport:
    """The numbers that compare trajectories (:func:`trajectory_report`).

    - ``peak_torques`` (7,): ``max_k |τ_k,j|`` per joint, N·m;
    - ``peak_torque_ratio``: ``max_j peak_torques[j] / torque_limits[j]`` (≤ 1 is within
      the limits); ``peak_velocity_ratio`` and ``peak_torque_rate_ratio`` likewise for the
      interval velocities and the torque rates;
    - ``path_length``: ``Σ_k ‖q_{k+1} − q_k‖`` in joint space, rad;
    - ``jerk``: the integrated squared jerk ``Σ_k ‖(q̈_{k+1} − q̈_k) / dt‖² dt`` over the
      N intervals, rad²/s⁵ (``q̈`` the knot accelerations of the model, so equal to the
      sum of squared third differences of the padded knots divided by ``dt⁵``);
    - ``min_clearance``: the least signed distance, m, between the arm's moving links
      (link2 … the fingers) and the environment's geoms, floor included, over the
      collision check's samples (negative: a penetration depth), by MuJoCo's
      ``mj_geomDistance``; ``closest`` names that pair and ``closest_time`` when.
    """

    peak_torques: np.ndarray
    peak_torque_ratio: float
    peak_velocity_ratio: float
    peak_torque_rate_ratio: float
    path_length: float
    jerk: float
    min_clearance: float
    closest: str
    closest_time: float
    duration: float

    def row(self) -> dict[str, float | str]:
        """The report as one row of a comparison table (names with units)."""
        return {
            "duration (s)": self.duration,
            "path length (rad)": self.path_length,
            "jerk (rad²/s⁵)": self.jerk,
            "peak |τ| / limit": self.peak_torque_ratio,
            "peak |v| / limit": self.peak_velocity_ratio,
            "peak |τ̇| / limit": self.peak_torque_rate_ratio,
            "min clearance (mm)": 1000 * self.min_clearance,
            "closest pair": self.closest,
        }


def _clearances(arm, configurations: np.ndarray, distmax: float) -> tuple[np.ndarray, list[str]]:
    """Least signed distance (M,) of each configuration between moving robot geoms and
    obstacle geoms (capped at ``distmax``), and the pair's name for each."""
    model = arm.model
    fixed = {model.body(name).id for name in _FIXED_DISTANCE_BODIES}
    robot = [int(g) for g in arm.robot_geoms if model.geom_bodyid[g] not in fixed]
    obstacles = [int(g) for g in arm.obstacle_geoms]
    names = {g: model.geom(g).name for g in (*robot, *obstacles)}
    data = mujoco.MjData(model)
    data.qpos[:] = arm.data.qpos  # the fingers as they are in the simulation
    if model.nmocap:
        data.mocap_pos[:] = arm.data.mocap_pos
        data.mocap_quat[:] = arm.data.mocap_quat
    fromto = np.zeros(6)
    least = np.full(len(configurations), distmax)
    pair_names = ["none within distmax"] * len(configurations)
    geom_distance = mujoco.mj_geomDistance
    for i, configuration in enumerate(configurations):
        data.qpos[arm.qpos_adr] = configuration
        mujoco.mj_kinematics(model, data)
        for r in robot:
            for o in obstacles:
                distance = geom_distance(model, data, r, o, distmax, fromto)
                if distance < least[i]:
                    least[i] = distance
                    pair_names[i] = f"{names[r]}–{names[o]}"
    return least, pair_names


def trajectory_report(
    problem: TrajectoryProblem, positions, resolution: int = 10, distmax: float = 1.0
) -> TrajectoryReport:
    """The :class:`TrajectoryReport` of knots ``positions`` (shape ``(knots + 1, 7)``).

    The clearance is measured at the samples of :func:`verify_trajectory`'s collision
    check (``resolution`` per interval) and capped at ``distmax`` metres.
    """
    knots = problem.check_positions(positions)
    if not (math.isfinite(distmax) and distmax > 0):
        raise ValueError(f"distmax must be a positive distance in metres, got {distmax!r}")
    dt = problem.dt
    velocities, accelerations = finite_differences(knots, dt)
    torques = problem.arm.inverse_dynamics_batch(knots, velocities, accelerations)
    peaks = np.abs(torques).max(axis=0)
    rates = np.abs(np.diff(torques, axis=0)) / dt
    jerks = np.diff(accelerations, axis=0) / dt
    samples = sample_trajectory(problem, knots, resolution)
    clearance, pairs = _clearances(problem.arm, samples.configurations, float(distmax))
    i = int(np.argmin(clearance))
    peaks.setflags(write=False)
    return TrajectoryReport(
        peak_torques=peaks,
        peak_torque_ratio=float(np.max(peaks / problem.torque_limits)),
        peak_velocity_ratio=float(
            np.max(np.abs(interval_velocities(knots, dt)) / problem.velocity_limits)
        ),
        peak_torque_rate_ratio=float(np.max(rates.max(axis=0) / problem.torque_rate_limits)),
        path_length=float(np.linalg.norm(np.diff(knots, axis=0), axis=1).sum()),
        jerk=float(np.sum(jerks**2) * dt),
        min_clearance=float(clearance[i]),
        closest=pairs[i],
        closest_time=float(samples.times[i]),
        duration=problem.duration,
    )
