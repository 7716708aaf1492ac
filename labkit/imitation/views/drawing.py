"""Pictures of notebook 04 on the arm: the Franka drawing learned 2-D fields, and reaching.

* :func:`drawing_video` — a video of :class:`~labkit.imitation.drawing.HandRun` s on the arm,
  one after the other: the sheet of the :class:`~labkit.imitation.drawing.DrawingPlane`, the
  target, the pen's trace growing, earlier runs' traces kept in their colours, seen through
  a translucent hand;
* :func:`drawing_camera` — the default camera of that video: over the pen's side of the
  plane, looking at the drawing and the hand above it;
* :func:`reaching_poses` — the arm at a few configurations with the hand targets they were
  meant to reach (the correspondence problem's residuals).

Frames are drawn by the renderers of :mod:`labkit.viz.render` (cached, headless); the traces
are its polylines (:mod:`labkit.viz.renderers`) in the colours of matplotlib's ``tab10``.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from labkit.imitation.drawing import DrawingPlane, HandRun
from labkit.imitation.views.fields import COLOURS
from labkit.robots import FrankaArm
from labkit.viz import cameras
from labkit.viz.cameras import Camera, look_at
from labkit.viz.renderers import add_marker, add_polyline, renderer

__all__ = ["drawing_camera", "drawing_video", "reaching_poses"]

_IDEAL_RGBA = np.array([0.3, 0.3, 0.3, 0.8], dtype=np.float32)
_SHEET_RGBA = np.array([0.97, 0.97, 0.93, 1.0], dtype=np.float32)
_TARGET_RGBA = np.array([0.85, 0.1, 0.1, 1.0], dtype=np.float32)
_MARGIN = 25.0  # mm of sheet around what is drawn


def _as_runs(runs) -> list[HandRun]:
    runs = [runs] if isinstance(runs, HandRun) else list(runs)
    wrong = [type(run).__name__ for run in runs if not isinstance(run, HandRun)]
    if not runs or wrong:
        raise TypeError(
            "runs must be a HandRun or a non-empty sequence of them "
            f"(labkit.imitation.drawing.drive_hand), got {wrong or 'nothing'}"
        )
    return runs


def drawing_camera(
    plane: DrawingPlane, distance: float = 0.9, centre_xy=(0.0, 0.0), lift: float = 0.0
) -> mujoco.MjvCamera:
    """A camera ``distance`` metres from the plane point ``centre_xy`` (mm, default the
    origin) that sees the drawing past the arm; with ``lift`` (m) it looks at a point that far
    off the plane on the pen's side and half as far towards the robot, so that the hand and
    the forearm above the drawing are in the picture too.

    A plane whose pen side faces away from the robot (a table) is seen from in front of it and
    35° to the robot's left, 50° from above, looking back at the robot. A plane whose pen side
    faces the robot (a wall) is seen from the robot's right, between the plane's normal and
    the plane itself."""
    towards_robot = -np.append(plane.origin[:2], 0.0)
    towards_robot /= max(np.linalg.norm(towards_robot), 1e-9)
    if plane.normal @ towards_robot > 0.5:  # a wall facing the robot
        offset = 0.55 * plane.normal + 0.75 * np.array([0.0, -1.0, 0.0]) + 0.35 * plane.v
        forward = -offset / np.linalg.norm(offset)
        azimuth = np.degrees(np.arctan2(forward[1], forward[0]))
        elevation = np.degrees(np.arcsin(np.clip(forward[2], -1.0, 1.0)))
    else:
        azimuth = np.degrees(np.arctan2(towards_robot[1], towards_robot[0])) + 35.0
        elevation = -50.0
    point = plane.to_world(centre_xy) + lift * (plane.normal + 0.5 * towards_robot)
    return look_at(point, distance, float(azimuth), float(elevation))


def _lines(scene: mujoco.MjvScene, points: np.ndarray, rgba, width: float = 3.0) -> None:
    """GL lines ``width`` pixels wide, not capsules: a drawing has hundreds of segments."""
    add_polyline(scene, points, rgba, width, line=True)


def _sheet(scene, plane: DrawingPlane, lower: np.ndarray, upper: np.ndarray) -> None:
    """A thin box on the plane, just behind the pen, covering ``lower``..``upper`` (mm)."""
    centre = plane.to_world((lower + upper) / 2) - 0.003 * plane.normal
    half = np.append(plane.scale * (upper - lower) / 2, 0.001)
    frame = np.column_stack([plane.u, plane.v, plane.normal])
    add_marker(scene, mujoco.mjtGeom.mjGEOM_BOX, centre, half, frame, _SHEET_RGBA)


def _hand_geoms(model: mujoco.MjModel, body: int) -> np.ndarray:
    """Ids of the geoms of ``body`` and of every body below it (the hand and its fingers)."""
    below = {body}
    for child in range(body + 1, model.nbody):  # MuJoCo numbers parents before children
        if model.body_parentid[child] in below:
            below.add(child)
    return np.flatnonzero(np.isin(model.geom_bodyid, sorted(below)))


def _fade(scene: mujoco.MjvScene, geoms: np.ndarray, opacity: float) -> None:
    """Set the opacity of the scene's copies of the model's ``geoms``."""
    for index in range(scene.ngeom):
        geom = scene.geoms[index]
        if geom.objtype == mujoco.mjtObj.mjOBJ_GEOM and geom.objid in geoms:
            geom.rgba[3] = opacity


def drawing_video(
    arm: FrankaArm,
    runs: HandRun | Sequence[HandRun],
    plane: DrawingPlane,
    *,
    fps: float = 20,
    camera: Camera = None,
    width: int = 320,
    height: int = 240,
    ideal: bool = True,
    sheet: bool = True,
    shadows: bool = False,
    hand_opacity: float = 0.35,
) -> np.ndarray:
    """Frames (N, height, width, 3) uint8 of the ``runs`` of ``arm`` on ``plane`` one after
    the other at ``fps`` frames per second of run time: the arm at its recorded joint angles,
    the pen's trace so far in the run's colour, earlier runs' traces kept; with ``ideal`` the
    field's ideal path of each run in dark grey, with ``sheet`` a sheet on the plane under
    what is drawn; the target (the plane's origin) as a red dot. The hand and its fingers are
    drawn with ``hand_opacity`` (1: opaque): the hand is a capsule 18 cm long and 8 cm thick
    over the pen, notebook 04's drawing 4.5 × 3.8 cm, and an opaque hand hid most of it from
    every side tried.
    ``camera`` defaults to :func:`drawing_camera` framing the sheet and the hand. Kinematics
    only (the runs were simulated already); ``arm``'s state is not changed."""
    runs = _as_runs(runs)
    if not isinstance(plane, DrawingPlane):
        raise TypeError(f"plane must be a DrawingPlane, got {type(plane).__name__}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps!r}")
    if not 0.0 <= hand_opacity <= 1.0:
        raise ValueError(f"hand_opacity must be in [0, 1], got {hand_opacity!r}")
    model = arm.model
    hand = _hand_geoms(model, model.site_bodyid[arm.ee_site])
    cached = renderer(model, width, height)
    drawn = np.concatenate([np.concatenate([r.plane_xy, r.field_xy]) for r in runs])
    lower, upper = drawn.min(axis=0) - _MARGIN, drawn.max(axis=0) + _MARGIN
    if camera is None:  # the sheet, the hand and the forearm: 0.6 m for a 0.13 m sheet
        size = plane.scale * float(np.linalg.norm(upper - lower))
        distance = float(np.clip(4.7 * size, 0.5, 2.0))
        camera = drawing_camera(plane, distance, (lower + upper) / 2, lift=0.06)
    view = cameras.resolve(model, camera)
    query = mujoco.MjData(model)
    query.qpos[:], query.mocap_pos[:] = arm.data.qpos, arm.data.mocap_pos
    query.mocap_quat[:] = arm.data.mocap_quat
    eye = np.eye(3)
    traces = [run.hand[:: max(1, len(run.hand) // 150)] for run in runs]
    frames = []
    for index, run in enumerate(runs):
        every = max(1, round(1 / (fps * run.dt)))
        rows = list(range(0, len(run.q), every))
        if rows[-1] != len(run.q) - 1:
            rows.append(len(run.q) - 1)
        stride = max(1, len(run.hand) // 150)
        for row in rows:
            query.qpos[arm.qpos_adr] = run.q[row]
            mujoco.mj_forward(model, query)
            cached.update_scene(query, camera=view)
            scene = cached.scene
            scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
            scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = shadows
            if hand_opacity < 1.0:
                _fade(scene, hand, hand_opacity)
            if sheet:
                _sheet(scene, plane, lower, upper)
            add_marker(
                scene, mujoco.mjtGeom.mjGEOM_SPHERE, plane.origin, (0.006,) * 3, eye, _TARGET_RGBA
            )
            for earlier in range(index):
                _lines(scene, traces[earlier], COLOURS[earlier % len(COLOURS)])
            if ideal:
                _lines(scene, plane.to_world(run.field_xy[::stride]), _IDEAL_RGBA, 1.5)
            _lines(scene, np.vstack([run.hand[:row:stride], run.hand[row]]), COLOURS[index % 10])
            frames.append(cached.render())
    return np.stack(frames)


def reaching_poses(
    arm: FrankaArm,
    configurations,
    targets,
    *,
    camera: Camera = None,
    width: int = 320,
    height: int = 240,
) -> np.ndarray:
    """One image (height, width · k, 3) uint8: the arm at each of ``k`` ``configurations``
    (k, 7), left to right, with its hand ``target`` (k, 3) as a red ball and a line from the
    hand to it (the residual of the correspondence). ``camera`` defaults to the arm's
    workspace seen from the front left, back far enough to show targets 1.5 m ahead; ``arm``'s
    state is not changed."""
    qs = np.atleast_2d(np.asarray(configurations, dtype=float))
    goals = np.atleast_2d(np.asarray(targets, dtype=float))
    if qs.shape[1:] != (7,) or goals.shape != (len(qs), 3):
        raise ValueError(
            f"configurations must be (k, 7) and targets (k, 3) with the same k, got {qs.shape} "
            f"and {goals.shape}"
        )
    model = arm.model
    cached = renderer(model, width, height)
    if camera is None:  # the workspace from the front left, far enough back for 1.5 m ahead
        lookat, _, azimuth, elevation = cameras.WORKSPACE_CAMERA
        camera = look_at(np.add(lookat, (0.3, 0.0, -0.1)), 2.6, azimuth, elevation)
    view = cameras.resolve(model, camera)
    query = mujoco.MjData(model)
    query.qpos[:], query.mocap_pos[:] = arm.data.qpos, arm.data.mocap_pos
    query.mocap_quat[:] = arm.data.mocap_quat
    images = []
    for q, goal in zip(qs, goals, strict=True):
        query.qpos[arm.qpos_adr] = q
        mujoco.mj_forward(model, query)
        cached.update_scene(query, camera=view)
        scene = cached.scene
        add_marker(scene, mujoco.mjtGeom.mjGEOM_SPHERE, goal, (0.02,) * 3, np.eye(3), _TARGET_RGBA)
        _lines(scene, np.array([query.site_xpos[arm.ee_site], goal]), _TARGET_RGBA, 2.0)
        images.append(cached.render())
    return np.concatenate(images, axis=1)
