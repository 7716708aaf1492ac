"""The views of notebook 06 (contact-implicit optimisation): the optimiser's plans, then the
physical check. They need the ``lab`` extra: ``import labkit.cito`` never imports them, a
notebook does (``from labkit.cito import views``).

Pictures of notebook 06's optimiser: what a plan does, against time.

* :func:`gait_diagram` — the contact schedule: one row per foot, a bar over each interval in
  which the foot carries load (the discovered gait);
* :func:`plot_forces` — each foot's normal force f^N (N) per interval, as steps;
* :func:`plot_motion` — the CoM (x, y, z) and the feet's heights against time;
* :func:`plan_figure` — the three above, stacked, for one plan;
* :func:`top_view` — the CoM's path and the footholds seen from above, with the task's
  obstacles and block;
* :func:`spline_figure` — the CoM and one foot's normal force against cubic least-squares
  splines of a few pieces: why splines suit the smooth CoM and not the forces, which jump.

Pictures of notebook 06's physical check: a plan tracked on the full quadruped.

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
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from scipy.interpolate import make_lsq_spline

from labkit.cito.plan import LEGS, Plan
from labkit.cito.task import BODY_CLEARANCE, Task
from labkit.cito.tracking import Tracking, plan_poses
from labkit.robots.quadruped import Quadruped, load_quadruped
from labkit.validation import whole
from labkit.viz import cameras
from labkit.viz.cameras import Camera
from labkit.viz.renderers import add_marker, renderer

__all__ = [
    "gait_diagram",
    "plan_figure",
    "plan_video",
    "plot_forces",
    "plot_motion",
    "plot_torque_demand",
    "plot_tracking",
    "spline_figure",
    "top_view",
    "tracking_title",
    "tracking_video",
]


# ------------------------------------------------------------------ the plan
def _check_plan(plan) -> Plan:
    if not isinstance(plan, Plan):
        raise TypeError(f"plan must be a labkit.cito.Plan, got {type(plan).__name__}")
    return plan


def gait_diagram(plan: Plan, ax: Axes | None = None, threshold: float = 5.0) -> Axes:
    """Bars where foot i carries more than ``threshold`` N over [k dt, (k + 1) dt]; the
    top row is LF, then RF, LH, RH (the plan's order)."""
    plan = _check_plan(plan)
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 1.8))
    contacts = plan.contacts(threshold)
    for row in range(len(LEGS)):
        spans = [(k * plan.dt, plan.dt) for k in np.flatnonzero(contacts[:, row])]
        ax.broken_barh(spans, (len(LEGS) - 1 - row - 0.4, 0.8), color=f"C{row}")
    ax.set_yticks(range(len(LEGS)), list(reversed(LEGS)))
    ax.set_xlim(0.0, plan.duration)
    ax.set_xlabel("time (s)")
    ax.set_title(f"contact schedule (f^N > {threshold:g} N)")
    return ax


def plot_forces(plan: Plan, ax: Axes | None = None) -> Axes:
    """f_i^N(k) (N) as steps over the intervals, one line per foot, and the weight shared by
    four feet for scale."""
    plan = _check_plan(plan)
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 2.5))
    edges = plan.times
    for i, leg in enumerate(LEGS):
        normal = plan.forces[:, i, 2]
        ax.stairs(normal, edges, label=leg, color=f"C{i}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("normal force (N)")
    ax.legend(ncol=4, fontsize="small")
    return ax


def plot_motion(plan: Plan, axes=None):
    """Two panels: the CoM's x, y, z (m), and each foot's height (m) against time."""
    plan = _check_plan(plan)
    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 2.8))
    left, right = axes
    for j, name in enumerate("xyz"):
        left.plot(plan.times, plan.com[:, j], marker=".", label=f"c_{name}")
    left.set_xlabel("time (s)")
    left.set_ylabel("CoM (m)")
    left.legend(fontsize="small")
    for i, leg in enumerate(LEGS):
        right.plot(plan.times, plan.feet[:, i, 2], marker=".", label=leg, color=f"C{i}")
    right.set_xlabel("time (s)")
    right.set_ylabel("foot height (m)")
    right.legend(ncol=2, fontsize="small")
    return axes


def plan_figure(plan: Plan, title: str = "", threshold: float = 5.0):
    """A figure with :func:`gait_diagram`, :func:`plot_forces` and :func:`plot_motion`."""
    plan = _check_plan(plan)
    figure = plt.figure(figsize=(10, 7), layout="constrained")
    grid = figure.add_gridspec(3, 2, height_ratios=[1.0, 1.4, 1.4])
    gait_diagram(plan, figure.add_subplot(grid[0, :]), threshold)
    plot_forces(plan, figure.add_subplot(grid[1, :]))
    plot_motion(plan, (figure.add_subplot(grid[2, 0]), figure.add_subplot(grid[2, 1])))
    if title:
        figure.suptitle(title)
    return figure


def top_view(plan: Plan, task: Task | None = None, ax: Axes | None = None, threshold: float = 5.0):
    """The plan from above: the CoM's path (a line, an arrow for the heading every few knots)
    and every foothold — a foot's position at the end of an interval in which it carries more
    than ``threshold`` N — as dots in the leg's colour; with ``task``, its obstacles (the
    cylinder, and dashed the distance the CoM keeps) and its block's edge."""
    plan = _check_plan(plan)
    if task is not None and not isinstance(task, Task):
        raise TypeError(f"task must be a labkit.cito.Task or None, got {type(task).__name__}")
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(plan.com[:, 0], plan.com[:, 1], color="k", lw=1.5, label="CoM")
    every = max(1, plan.knots // 10)
    yaw = plan.euler[::every, 0]
    ax.quiver(plan.com[::every, 0], plan.com[::every, 1], np.cos(yaw), np.sin(yaw),
              angles="xy", scale=25, width=0.004, color="k")  # fmt: skip
    loaded = plan.contacts(threshold)
    for i, leg in enumerate(LEGS):
        held = plan.feet[1:, i][loaded[:, i]]
        ax.plot(held[:, 0], held[:, 1], "o", ms=4, color=f"C{i}", label=leg)
    if task is not None:
        for x, y, radius in task.obstacles:
            ax.add_patch(plt.Circle((x, y), radius, color="0.5"))
            ax.add_patch(plt.Circle((x, y), radius + BODY_CLEARANCE, fill=False, ls="--",
                                    color="0.5"))  # fmt: skip
        block = task.terrain.block
        if block is not None:
            ax.axvspan(block[0], block[1], color="0.85", zorder=0, label="block")
    points = np.concatenate([plan.com[:, :2], plan.feet[:, :, :2].reshape(-1, 2)])
    ax.set_xlim(points[:, 0].min() - 0.2, points[:, 0].max() + 0.2)
    ax.set_ylim(points[:, 1].min() - 0.2, points[:, 1].max() + 0.2)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(ncol=3, fontsize="small", loc="best")
    return ax


def _lsq_spline(times: np.ndarray, values: np.ndarray, pieces: int):
    """The cubic least-squares spline of ``pieces`` equal pieces through (times, values)."""
    inner = np.linspace(times[0], times[-1], pieces + 1)
    knots = np.concatenate([[times[0]] * 3, inner, [times[-1]] * 3])
    return make_lsq_spline(times, values, knots, k=3)


def spline_figure(plan: Plan, pieces: int = 6, foot: int = 0):
    """Two panels: the CoM's x and z (m) at the knots with a cubic least-squares spline of
    ``pieces`` equal pieces (``pieces + 3`` numbers per coordinate), and foot ``foot``'s normal
    force f^N (N, per interval) with the same kind of spline through the intervals' middles.
    The titles give each fit's worst error at the knots."""
    plan = _check_plan(plan)
    pieces = whole(pieces, "pieces")
    if plan.knots < pieces + 3:
        raise ValueError(f"a plan of {plan.knots} intervals fits at most {plan.knots - 3} pieces")
    if foot not in range(len(LEGS)):
        raise ValueError(f"foot must be 0 … 3 ({', '.join(LEGS)}), got {foot!r}")
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3), layout="constrained")
    times, fine = plan.times, np.linspace(plan.times[0], plan.times[-1], 400)
    worst = 0.0
    for j, name in ((0, "x"), (2, "z")):
        spline = _lsq_spline(times, plan.com[:, j], pieces)
        worst = max(worst, float(np.abs(spline(times) - plan.com[:, j]).max()))
        left.plot(times, plan.com[:, j], "o", color=f"C{j}", label=f"c_{name}, knots")
        left.plot(fine, spline(fine), "--", color=f"C{j}", label=f"c_{name}, spline")
    left.set(xlabel="time (s)", ylabel="CoM (m)")
    left.set_title(f"CoM: {pieces + 3} numbers a coordinate, worst {1000 * worst:.0f} mm")
    left.legend(fontsize="small", ncol=2)
    middles = (times[:-1] + times[1:]) / 2
    normal = plan.forces[:, foot, 2]
    spline = _lsq_spline(middles, normal, pieces)
    right.stairs(normal, times, color="C3", label=f"{LEGS[foot]} f^N, plan")
    right.plot(fine, spline(fine), "--", color="k", label="spline")
    right.axhline(0.0, color="0.6", lw=0.8)
    right.set(xlabel="time (s)", ylabel="normal force (N)")
    worst = float(np.abs(spline(middles) - normal).max())
    right.set_title(f"{LEGS[foot]}'s force: worst {worst:.0f} N, and pulls where it is < 0")
    right.legend(fontsize="small")
    return figure


# ------------------------------------------------------------ the physical check
_PLANNED_COM_RGBA = np.array([0.1, 0.4, 0.9, 0.6], dtype=np.float32)
_STANCE_RGBA = np.array([0.1, 0.75, 0.2, 0.9], dtype=np.float32)
_SWING_RGBA = np.array([0.6, 0.6, 0.6, 0.9], dtype=np.float32)
_SPHERE, _UPRIGHT = mujoco.mjtGeom.mjGEOM_SPHERE, np.eye(3)


def _check_tracking(tracking) -> Tracking:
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
    tracking = _check_tracking(tracking)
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
    tracking = _check_tracking(tracking)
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
    tracking = _check_tracking(tracking)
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
