"""Cameras for :mod:`labkit.viz.render`: a model's named cameras, a free camera that frames the
model, and :func:`look_at` for a chosen view.

A :data:`Camera` is a camera name of the model (``"front"``, ``"side"``, ``"top"``
in the Franka scenes), its index, ``None``/``-1`` for a free camera framing the
whole model (following the base of a floating-base robot), or a
``mujoco.MjvCamera``.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["WORKSPACE_CAMERA", "Camera", "look_at", "resolve"]

#: a camera name, index (-1: free camera), None (free camera) or an MjvCamera
Camera = str | int | mujoco.MjvCamera | None

#: the Franka's workspace in front of it, seen from the front left:
#: ``look_at(*WORKSPACE_CAMERA)`` (look-at point, distance, azimuth, elevation)
WORKSPACE_CAMERA = ((0.35, 0.0, 0.5), 1.7, 140.0, -20.0)


def look_at(lookat, distance: float, azimuth: float, elevation: float) -> mujoco.MjvCamera:
    """A free camera looking at the point ``lookat`` from ``distance`` metres, at ``azimuth``
    and ``elevation`` degrees (MuJoCo's convention: elevation < 0 looks down)."""
    point = np.asarray(lookat, dtype=float)
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise ValueError(f"lookat must be 3 finite numbers, got {lookat!r}")
    if not distance > 0:
        raise ValueError(f"distance must be positive, got {distance!r}")
    camera = mujoco.MjvCamera()
    camera.lookat[:] = point
    camera.distance, camera.azimuth, camera.elevation = float(distance), azimuth, elevation
    return camera


def resolve(model: mujoco.MjModel, camera: Camera) -> int | mujoco.MjvCamera:
    """``camera`` as a camera index or an ``MjvCamera`` of ``model``, or a ValueError that
    lists the model's cameras."""
    if camera is None or (isinstance(camera, int | np.integer) and camera == -1):
        return _free_camera(model)
    if isinstance(camera, mujoco.MjvCamera):
        return camera
    names = [model.camera(i).name for i in range(model.ncam)]
    listing = ", ".join(repr(n) for n in names) if names else "none"
    if isinstance(camera, str):
        if camera not in names:
            raise ValueError(
                f"unknown camera {camera!r}; the model's cameras: {listing} "
                "(or None for a free camera)"
            )
        return names.index(camera)
    if isinstance(camera, int | np.integer) and not isinstance(camera, bool):
        if not 0 <= camera < model.ncam:
            raise ValueError(
                f"camera index {camera} out of range: the model has {model.ncam} cameras "
                f"({listing}); use -1 or None for a free camera"
            )
        return int(camera)
    raise TypeError(
        f"camera must be a camera name, an index, None or a mujoco.MjvCamera, got {camera!r}"
    )


def _free_camera(model: mujoco.MjModel) -> mujoco.MjvCamera:
    """MuJoCo's default free camera (whole model in view, the model's azimuth/elevation).

    For a floating-base robot it instead follows the robot's root body, at a
    distance that frames the robot rather than the whole terrain.
    """
    camera = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, camera)
    free_joints = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    if free_joints.size:
        root = int(model.jnt_bodyid[free_joints[0]])
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = root
        camera.distance = 3.5 * _subtree_radius(model, root)
    return camera


def _subtree_radius(model: mujoco.MjModel, root: int) -> float:
    """Radius of a sphere around body ``root`` holding all geoms of its subtree (at qpos0)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    in_subtree = np.array([_descends_from(model, int(b), root) for b in model.geom_bodyid])
    if not in_subtree.any():
        return 0.5
    offsets = np.linalg.norm(data.geom_xpos[in_subtree] - data.xpos[root], axis=1)
    return float(max(0.1, np.max(offsets + model.geom_rbound[in_subtree])))


def _descends_from(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0 and body != root:
        body = int(model.body_parentid[body])
    return body == root
