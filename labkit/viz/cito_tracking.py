"""Pictures of notebook 06's physical check: a plan tracked on the full quadruped.

* :func:`plot_tracking` — planned against tracked CoM and feet over time, the CoM error, and
  the contact schedule of the plan against MuJoCo's contacts (a gait diagram of both), under
  a title in words (:func:`tracking_title`: "walk, 2 s: fell at 1.38 s");
* :func:`plot_torque_demand` — the joint torques the plan's forces need at each knot
  (:func:`~labkit.cito.tracking.plan_torques`) against the motors' limit, with the number of
  feet the plan has on the ground: where a plan asks more than the robot has;
* :func:`tracking_video` — the tracked motion with the plan drawn over it: the planned CoM
  as a sphere and the planned feet as dots (green while the plan has the foot in contact,
  grey in swing), so that where the robot falls behind the plan shows in the picture;
* :func:`plan_video` — the plan itself on the robot, posed without physics
  (:func:`~labkit.cito.tracking.plan_poses`), its feet marked the same way: what the
  optimiser found, before asking whether the robot can do it.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import mujoco
import numpy as np
from matplotlib.figure import Figure

from labkit.cito.plan import LEGS, Plan
from labkit.cito.tracking import Tracking, plan_poses
from labkit.robots.quadruped import Quadruped, load_quadruped
from labkit.viz import cameras
from labkit.viz._renderers import add_marker, renderer
from labkit.viz.cameras import Camera

__all__ = ["plan_video", "plot_torque_demand", "plot_tracking", "tracking_title", "tracking_video"]

_PLANNED_COM_RGBA = np.array([0.1, 0.4, 0.9, 0.6], dtype=np.float32)
_STANCE_RGBA = np.array([0.1, 0.75, 0.2, 0.9], dtype=np.float32)
_SWING_RGBA = np.array([0.6, 0.6, 0.6, 0.9], dtype=np.float32)
_SPHERE, _UPRIGHT = mujoco.mjtGeom.mjGEOM_SPHERE, np.eye(3)


def _check(tracking) -> Tracking:
    if not isinstance(tracking, Tracking):
        raise TypeError(
            f"tracking must be the Tracking that labkit.cito.track returns, "
            f"got {type(tracking).__name__}"
        )
    return tracking


def tracking_title(tracking: Tracking, name: str | None = None) -> str:
    """A short title in words for ``tracking``: ``name`` (e.g. "walk") and the plan's
    duration, then what happened — "walk, 2 s: fell at 1.38 s", "walk, 3 s: reached, 4.3 cm
    from the plan's final CoM", or "stayed up, 12.0 cm from …" when it missed the tolerance."""
    tracking = _check(tracking)
    head = f"{tracking.duration:g} s plan" if name is None else f"{name}, {tracking.duration:g} s"
    if tracking.fell:
        return f"{head}: fell at {tracking.fall_time:.2f} s"
    how = "reached" if tracking.reached else "stayed up"
    return f"{head}: {how}, {100 * tracking.final_com_error:.1f} cm from the plan's final CoM"


def plot_tracking(
    tracking: Tracking, figure: Figure | None = None, *, name: str | None = None
) -> Figure:
    """Four panels against time: CoM x, y, z (tracked solid, planned dashed), the feet's
    heights (same), the CoM error ‖c − c_plan‖, and the contact schedules (plan: blue bars
    above, MuJoCo: black bars below, one row per leg); a red line where the robot fell. The
    title is :func:`tracking_title` (``name`` names the task)."""
    tracking = _check(tracking)
    figure = plt.figure(figsize=(10, 6.5)) if figure is None else figure
    axes = figure.subplots(2, 2, sharex=True)
    t = tracking.times
    com_ax, feet_ax, error_ax, gait_ax = axes.ravel()
    for j, (axis, colour) in enumerate(zip("xyz", ("C0", "C1", "C2"), strict=True)):
        com_ax.plot(t, tracking.com[:, j], color=colour, label=f"c_{axis}")
        com_ax.plot(t, tracking.com_planned[:, j], color=colour, linestyle="--")
    com_ax.set_ylabel("CoM (m)")
    com_ax.set_title("CoM: tracked (solid), planned (dashed)")
    com_ax.legend(loc="best", fontsize="small")
    for k, leg in enumerate(LEGS):
        colour = f"C{k}"
        feet_ax.plot(t, tracking.feet[:, k, 2], color=colour, label=leg)
        feet_ax.plot(t, tracking.feet_planned[:, k, 2], color=colour, linestyle="--")
    feet_ax.set_ylabel("foot height (m)")
    feet_ax.set_title("feet: tracked (solid), planned (dashed)")
    feet_ax.legend(loc="best", fontsize="small", ncol=2)
    error = np.linalg.norm(tracking.com - tracking.com_planned, axis=1)
    error_ax.plot(t, 100 * error, color="k")
    error_ax.set_ylabel("CoM error (cm)")
    error_ax.set_xlabel("time (s)")
    error_ax.set_title(
        f"CoM error: RMS {100 * tracking.com_rms:.1f} cm, max {100 * tracking.com_max:.1f} cm"
    )
    if tracking.fell:
        for ax in (com_ax, feet_ax, error_ax, gait_ax):
            ax.axvline(tracking.fall_time, color="r", linewidth=1)
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.002
    for k in range(len(LEGS)):
        for flags, offset, colour in (
            (tracking.contacts_planned[:, k], -0.2, "C0"),
            (tracking.contacts[:, k], 0.2, "k"),
        ):
            starts = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(int)])) == 1)
            ends = np.flatnonzero(np.diff(np.concatenate([flags.astype(int), [0]])) == -1)
            spans = [(t[a], t[b] - t[a] + step) for a, b in zip(starts, ends, strict=True)]
            gait_ax.broken_barh(spans, (k + offset - 0.18, 0.36), color=colour, alpha=0.8)
    gait_ax.set_yticks(range(len(LEGS)), LEGS)
    gait_ax.set_ylim(-0.6, len(LEGS) - 0.4)
    gait_ax.invert_yaxis()
    gait_ax.set_xlabel("time (s)")
    gait_ax.set_title("contacts: plan (blue, upper), MuJoCo (black, lower)")
    figure.suptitle(tracking_title(tracking, name), fontsize="medium")
    figure.tight_layout()
    return figure


def plot_torque_demand(plan: Plan, torques: np.ndarray, limit: float = 80.0, ax=None):
    """The largest |τ| over the 12 joints at each knot (bars; red above ``limit`` N·m) of
    ``torques`` (N, 12) from :func:`~labkit.cito.tracking.plan_torques`, with the number of
    feet in the plan's contact (line, right axis). Returns the axes."""
    if not isinstance(plan, Plan):
        raise TypeError(f"plan must be a labkit.cito.Plan, got {type(plan).__name__}")
    torques = np.asarray(torques, dtype=float)
    if torques.shape != (plan.knots, 12):
        raise ValueError(
            f"torques must be (N, 12) = ({plan.knots}, 12), one row per interval, "
            f"got shape {torques.shape}"
        )
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 3))
    peak = np.abs(torques).max(axis=1)
    times = plan.times[:-1]
    colours = np.where(peak > limit, "C3", "C0")
    ax.bar(times, peak, width=0.8 * plan.dt, align="edge", color=colours)
    ax.axhline(limit, color="k", linestyle="--", linewidth=1, label=f"limit {limit:g} N·m")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("max |τ| (N·m)")
    ax.legend(loc="upper left", fontsize="small")
    feet = ax.twinx()
    feet.step(times, plan.contacts().sum(axis=1), where="post", color="C2")
    feet.set_ylim(-0.2, 4.5)
    feet.set_ylabel("feet in contact", color="C2")
    over = int(np.sum(peak > limit))
    ax.set_title(f"torque the plan's forces need: {over} of {plan.knots} intervals over the limit")
    ax.figure.tight_layout()
    return ax


def tracking_video(
    tracking: Tracking,
    robot: Quadruped | None = None,
    *,
    fps: float = 30,
    camera: Camera = "track",
    width: int = 480,
    height: int = 360,
    plan: bool = True,
    shadows: bool = False,
) -> np.ndarray:
    """Frames (F, height, width, 3) uint8 of the tracked motion in real time, seen by the
    model's ``"track"`` camera (it follows the CoM) unless ``camera`` says otherwise; with
    ``plan`` the planned CoM (blue sphere) and feet (green in stance, grey in swing) drawn
    over it. ``robot`` (default ``labkit.load_quadruped(actuation="torque")``) gives the
    scene and is not changed. Kinematics only: the run was simulated by :func:`track`."""
    tracking = _check(tracking)
    robot = load_quadruped(actuation="torque") if robot is None else robot
    if not isinstance(robot, Quadruped):
        raise TypeError(f"robot must be a labkit Quadruped, got {type(robot).__name__}")
    if tracking.qpos.shape[1] != robot.model.nq:
        raise ValueError(
            f"the tracking's qpos has {tracking.qpos.shape[1]} coordinates, the robot's scene "
            f"{robot.model.nq}: pass the robot it was tracked on"
        )
    duration = tracking.times[-1] - tracking.times[0]
    frame_times = tracking.times[0] + _frame_times(duration, fps)
    rows = np.searchsorted(tracking.times, frame_times - 1e-9).clip(0, len(tracking.times) - 1)
    markers = (tracking.com_planned[rows], tracking.feet_planned[rows])
    return _frames(robot.model, tracking.qpos[rows], markers if plan else None,
                   tracking.contacts_planned[rows], camera, width, height, shadows)  # fmt: skip


def plan_video(
    plan: Plan,
    robot: Quadruped | None = None,
    *,
    fps: float = 30,
    camera: Camera = "track",
    width: int = 480,
    height: int = 360,
    shadows: bool = False,
) -> np.ndarray:
    """Frames (F, height, width, 3) uint8 of ``plan`` in real time on ``robot`` (default
    ``labkit.load_quadruped(actuation="torque")``; ``labkit.cito.scene_robot(task)`` for a
    task's block and obstacles), posed at each frame without physics
    (:func:`~labkit.cito.tracking.plan_poses`), the feet marked green while the plan has them
    push and grey in swing."""
    if not isinstance(plan, Plan):
        raise TypeError(f"plan must be a labkit.cito.Plan, got {type(plan).__name__}")
    robot = load_quadruped(actuation="torque") if robot is None else robot
    if not isinstance(robot, Quadruped):
        raise TypeError(f"robot must be a labkit Quadruped, got {type(robot).__name__}")
    times = _frame_times(plan.duration, fps)
    # the interval each frame falls in (the last one after the plan's end), and its stance
    intervals = np.minimum(np.floor(times / plan.dt + 1e-9).astype(int), plan.knots - 1)
    stance = plan.contacts(1.0)[intervals]
    # the posed feet are the reference's: marked where the robot's foot sites are
    return _frames(robot.model, plan_poses(plan, times, robot), (None, robot.foot_sites),
                   stance, camera, width, height, shadows)  # fmt: skip


def _frame_times(duration: float, fps: float) -> np.ndarray:
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps!r}")
    return np.arange(int(np.floor(duration * fps + 1e-9)) + 1) / fps


def _frames(model, qpos, markers, stance, camera, width, height, shadows) -> np.ndarray:
    """Render each row of ``qpos``; ``markers`` = (CoM rows or None, feet rows (F, 4, 3) or the
    foot sites' ids to mark where they are) drawn over it, the feet green where ``stance``
    (F, 4) and grey elsewhere."""
    query = mujoco.MjData(model)
    cached = renderer(model, width, height)
    view = cameras.resolve(model, camera)
    frames = np.empty((len(qpos), height, width, 3), dtype=np.uint8)
    for index, row in enumerate(qpos):
        query.qpos[:] = row
        mujoco.mj_forward(model, query)
        cached.update_scene(query, camera=view)
        scene = cached.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = shadows
        if markers is not None:
            com, feet = markers
            if com is not None:
                add_marker(scene, _SPHERE, com[index], (0.04,) * 3, _UPRIGHT, _PLANNED_COM_RGBA)
            places = query.site_xpos[feet] if np.ndim(feet) == 1 else feet[index]
            for k in range(len(LEGS)):
                rgba = _STANCE_RGBA if stance[index, k] else _SWING_RGBA
                add_marker(scene, _SPHERE, places[k], (0.035,) * 3, _UPRIGHT, rgba)
        cached.render(out=frames[index])
    return frames
