"""Headless frames and videos of MuJoCo scenes, shown with mediapy.

Everything here renders offscreen through ``mujoco.Renderer`` with the
backend chosen by :mod:`labkit.viz._gl` (EGL, then OSMesa, unless ``MUJOCO_GL`` is
set); :func:`backend` says which one is in use.

* :func:`render_frame` — one image of the current state.
* :func:`render_trajectory` — a video of a joint-space path or trajectory,
  kinematics only (``mj_forward`` per frame, no dynamics), optionally with
  the path of a site (e.g. the end effector ``"ee"``) drawn as it is traced.
* :func:`simulate_video` — steps the physics, with a controller, and grabs
  frames at the video rate.
* :func:`show_image`, :func:`show_video` — display in a notebook (Jupyter,
  Colab); outside one they print a one-line note and do nothing else;
  :func:`save_video` — ``.mp4`` (needs ``ffmpeg``) or ``.gif`` (Pillow only).
  These three live in :mod:`labkit.viz.media` and are part of this module's
  names, so that a notebook needs only ``render``.

Each function accepts a ``mujoco.MjModel`` or a labkit robot (anything with
``.model`` and ``.data``, e.g. :class:`labkit.FrankaArm`), whose ``data`` is
then the default state.

Cameras: a camera name of the model (``"front"``, ``"side"``, ``"top"`` in
the Franka scenes), its index, ``None``/``-1`` for a free camera framing the
whole model (following the base of a floating-base robot), or a
``mujoco.MjvCamera``.

Speed on a CPU (Mesa llvmpipe): shadows are the expensive part — the
Franka table scene at 320×240 renders at ~10 frames/s with shadows and ~44
without on one core (``benchmarks/render.py``) — so videos default to
``shadows=False``, which also turns reflections off. Renderers are costly to create and are kept in a small
cache, one per (model, width, height); :func:`close` frees them.
"""

from __future__ import annotations

import atexit
import os
import platform
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import mujoco
import numpy as np

from labkit.viz import _gl
from labkit.viz._gl import backend, backend_report
from labkit.viz.media import save_video, show_image, show_video

__all__ = [
    "Camera",
    "look_at",
    "run_video",
    "Controller",
    "TRACE_RGBA",
    "backend",
    "backend_report",
    "close",
    "render_frame",
    "render_trajectory",
    "save_video",
    "show_image",
    "show_video",
    "simulate_video",
]

#: a camera name, index (-1: free camera), None (free camera) or an MjvCamera
Camera = str | int | mujoco.MjvCamera | None
#: ``controller(model, data)`` sets ``data.ctrl`` (or returns the control vector)
Controller = Callable[[mujoco.MjModel, mujoco.MjData], Any]

#: colour of the traced site path
TRACE_RGBA = np.array([0.1, 0.75, 1.0, 1.0], dtype=np.float32)
_TRACE_RADIUS = 0.005  # metres
_MAX_RENDERERS = 4

_renderers: OrderedDict[tuple[int, int, int], mujoco.Renderer] = OrderedDict()


class _Robot(Protocol):
    model: mujoco.MjModel
    data: mujoco.MjData


# ---------------------------------------------------------------- renderers
def close() -> None:
    """Free every cached renderer (and its OpenGL context)."""
    while _renderers:
        _, renderer = _renderers.popitem()
        renderer.close()


def _renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A renderer for ``model`` at ``width`` × ``height``, reused across calls."""
    key = (id(model), width, height)
    renderer = _renderers.get(key)
    if renderer is not None and renderer.model is model:
        _renderers.move_to_end(key)
        return renderer
    if renderer is not None:  # a stale entry whose model id was reused
        _renderers.pop(key).close()
    _check_size(model, width, height)
    renderer = _new_renderer(model, width, height)
    if not _renderers:
        # Registered after the GL backend's own exit handlers (mujoco.egl registers one
        # when its display is first opened), so this runs first: contexts are freed
        # while the display still exists.
        atexit.unregister(close)
        atexit.register(close)
    _renderers[key] = renderer
    while len(_renderers) > _MAX_RENDERERS:
        _, oldest = _renderers.popitem(last=False)
        oldest.close()
    return renderer


def _new_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """Create a ``mujoco.Renderer``, turning an OpenGL failure into advice."""
    if _gl.backend() == "glfw" and not _has_display():
        raise _no_context("GLFW needs a display and none is set (DISPLAY, WAYLAND_DISPLAY)")
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as error:  # FatalError, ImportError, RuntimeError from the GL backend
        raise _no_context(f"{type(error).__name__}: {error}") from error


def _has_display() -> bool:
    if platform.system() != "Linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _no_context(reason: str) -> RuntimeError:
    report = backend_report()
    advice = "" if _gl.INSTALL_HINT in report else f" To fix it, {_gl.INSTALL_HINT}."
    return RuntimeError(
        "labkit.viz.render: MuJoCo could not create an OpenGL context for offscreen rendering: "
        f"{reason}. {report}.{advice}"
    )


def _check_size(model: mujoco.MjModel, width: int, height: int) -> None:
    if not (isinstance(width, int | np.integer) and isinstance(height, int | np.integer)):
        raise TypeError(f"width and height must be integers, got {width!r} and {height!r}")
    if width < 1 or height < 1:
        raise ValueError(f"width and height must be positive, got {width} × {height}")
    max_w, max_h = model.vis.global_.offwidth, model.vis.global_.offheight
    if width > max_w or height > max_h:
        raise ValueError(
            f"{width} × {height} is larger than the model's offscreen buffer {max_w} × {max_h}; "
            f'render smaller or raise <visual><global offwidth=".." offheight=".."/> in the MJCF'
        )


# ------------------------------------------------------------------ inputs
def _unpack(target: mujoco.MjModel | _Robot) -> tuple[mujoco.MjModel, mujoco.MjData | None]:
    """The model and (if a robot was given) its data."""
    if isinstance(target, mujoco.MjModel):
        return target, None
    model = getattr(target, "model", None)
    if isinstance(model, mujoco.MjModel):
        return model, getattr(target, "data", None)
    raise TypeError(
        "expected a mujoco.MjModel or a labkit robot with .model and .data "
        f"(e.g. labkit.load_arm()), got {type(target).__name__}"
    )


def _state(model: mujoco.MjModel, data: mujoco.MjData | None) -> mujoco.MjData:
    """``data``, or a fresh state of ``model`` (first keyframe if any) with derived quantities."""
    if data is not None:
        return data
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    return data


def _camera(model: mujoco.MjModel, camera: Camera) -> int | mujoco.MjvCamera:
    """Resolve ``camera`` to a camera index or an ``MjvCamera``, or raise ValueError."""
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


def _site_id(model: mujoco.MjModel, site: str) -> int:
    site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if site_id < 0:
        names = [model.site(i).name for i in range(model.nsite)]
        raise ValueError(f"unknown site {site!r}; the model's sites: {', '.join(names) or 'none'}")
    return site_id


# ------------------------------------------------------------------ drawing
def _draw(
    renderer: mujoco.Renderer,
    data: mujoco.MjData,
    camera: int | mujoco.MjvCamera,
    shadows: bool,
    scene_option: mujoco.MjvOption | None,
    trace: np.ndarray | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Render ``data`` from ``camera``, with a polyline ``trace`` (N, 3) if given."""
    renderer.update_scene(data, camera=camera, scene_option=scene_option)
    flags = renderer.scene.flags
    flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
    flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = shadows
    if trace is not None and len(trace) > 1:
        _add_polyline(renderer.scene, trace)
    return renderer.render(out=out)


def _add_polyline(scene: mujoco.MjvScene, points: np.ndarray) -> None:
    """Append capsules joining consecutive ``points`` to ``scene`` (as many as fit)."""
    free = scene.maxgeom - scene.ngeom
    if free < 1:
        return
    if len(points) - 1 > free:  # keep the whole path, coarser
        points = points[np.linspace(0, len(points) - 1, free + 1).round().astype(int)]
    identity = np.eye(3).ravel()
    for start, end in zip(points[:-1], points[1:], strict=True):
        if np.allclose(start, end):
            continue
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), identity, TRACE_RGBA
        )
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, _TRACE_RADIUS, start, end)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1


# ------------------------------------------------------------------ frames
def render_frame(
    model: mujoco.MjModel | _Robot,
    data: mujoco.MjData | None = None,
    camera: Camera = None,
    *,
    width: int = 640,
    height: int = 480,
    shadows: bool = True,
    scene_option: mujoco.MjvOption | None = None,
) -> np.ndarray:
    """One RGB image (height, width, 3) uint8 of the state ``data``.

    ``data`` defaults to the robot's ``data`` (when a robot is given) or to
    the model's first keyframe. ``shadows=False`` (also no reflections) is
    several times faster on a CPU. ``scene_option`` (a ``mujoco.MjvOption``)
    shows extras such as contact points or frames.
    """
    model, robot_data = _unpack(model)
    data = _state(model, data if data is not None else robot_data)
    renderer = _renderer(model, width, height)
    return _draw(renderer, data, _camera(model, camera), shadows, scene_option)


def _as_qpos(
    target: mujoco.MjModel | _Robot, model: mujoco.MjModel, qpos: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Validated (T, k) trajectory and the qpos addresses its columns go to."""
    qpos = np.asarray(qpos, dtype=float)
    if qpos.ndim == 1:
        qpos = qpos[None]
    adr = getattr(target, "qpos_adr", None)
    if qpos.ndim == 2 and qpos.shape[1] == model.nq:
        columns = np.arange(model.nq)
    elif qpos.ndim == 2 and adr is not None and qpos.shape[1] == len(adr):
        columns = np.asarray(adr)
    else:
        robot_shape = f" or (T, {len(adr)}) joint angles" if adr is not None else ""
        raise ValueError(
            f"qpos must have shape (T, {model.nq}) (full qpos){robot_shape}, got {qpos.shape}"
        )
    if len(qpos) == 0 or not np.all(np.isfinite(qpos)):
        raise ValueError("qpos must hold at least one row of finite numbers")
    return qpos, columns


def _as_mocap(model: mujoco.MjModel, mocap_pos, steps: int) -> np.ndarray | None:
    """``mocap_pos`` as (T, nmocap, 3), or None."""
    if mocap_pos is None:
        return None
    array = np.asarray(mocap_pos, dtype=float)
    if array.ndim == 2 and model.nmocap == 1:
        array = array[:, None]
    if array.shape != (steps, model.nmocap, 3):
        raise ValueError(
            f"mocap_pos must have shape ({steps}, {model.nmocap}, 3) — one position per mocap "
            f"body per qpos row (or ({steps}, 3) with one mocap body), got {array.shape}"
        )
    return array


def _resample(values: np.ndarray, dt: float, fps: float) -> np.ndarray:
    """Linearly interpolate rows sampled every ``dt`` seconds to ``fps`` frames per second."""
    if not dt > 0:
        raise ValueError(f"dt must be a positive number of seconds, got {dt}")
    duration = (len(values) - 1) * dt
    times = np.arange(int(np.floor(duration * fps + 1e-9)) + 1) / fps
    samples = np.arange(len(values)) * dt
    flat = values.reshape(len(values), -1)
    columns = [np.interp(times, samples, flat[:, j]) for j in range(flat.shape[1])]
    return np.stack(columns, axis=1).reshape(len(times), *values.shape[1:])


def render_trajectory(
    model: mujoco.MjModel | _Robot,
    qpos: np.ndarray | Sequence[Sequence[float]],
    *,
    data: mujoco.MjData | None = None,
    dt: float | None = None,
    fps: float = 30,
    camera: Camera = None,
    width: int = 480,
    height: int = 360,
    shadows: bool = False,
    trace_site: str | None = None,
    mocap_pos: np.ndarray | None = None,
    scene_option: mujoco.MjvOption | None = None,
) -> np.ndarray:
    """Frames (N, height, width, 3) uint8 showing the configurations ``qpos``.

    ``qpos`` is (T, nq) full configurations or, with a robot such as a
    :class:`labkit.FrankaArm`, (T, 7) joint angles (other coordinates —
    fingers, obstacles — are taken from ``data``, default the robot's
    ``data``, which is never modified). Kinematics only: each frame is
    ``mj_forward`` of one configuration.

    Without ``dt`` every row is one frame (N = T). With ``dt`` (seconds
    between rows) the rows are linearly interpolated to ``fps`` frames per
    second, so the video plays in real time (N = floor((T-1)·dt·fps) + 1);
    use that for timed trajectories, not for quaternion coordinates far apart.

    ``trace_site`` (e.g. ``"ee"``) draws the path that site has traced so far.
    ``mocap_pos`` (T, nmocap, 3) moves mocap bodies (moving obstacles) along.
    """
    model_, robot_data = _unpack(model)
    rows, columns = _as_qpos(model, model_, qpos)
    mocap = _as_mocap(model_, mocap_pos, len(rows))
    if dt is not None:
        rows = _resample(rows, dt, fps)
        mocap = None if mocap is None else _resample(mocap, dt, fps)
    state = _state(model_, data if data is not None else robot_data)
    query = mujoco.MjData(model_)
    query.qpos[:], query.mocap_pos[:], query.mocap_quat[:] = (
        state.qpos,
        state.mocap_pos,
        state.mocap_quat,
    )
    site = _site_id(model_, trace_site) if trace_site is not None else None
    renderer = _renderer(model_, width, height)
    cam = _camera(model_, camera)
    frames = np.empty((len(rows), height, width, 3), dtype=np.uint8)
    path = np.zeros((len(rows), 3))
    for i, row in enumerate(rows):
        query.qpos[columns] = row
        if mocap is not None:
            query.mocap_pos[:] = mocap[i]
        mujoco.mj_forward(model_, query)
        trace = None
        if site is not None:
            path[i] = query.site_xpos[site]
            trace = path[: i + 1]
        _draw(renderer, query, cam, shadows, scene_option, trace, out=frames[i])
    return frames


def simulate_video(
    model: mujoco.MjModel | _Robot,
    duration: float,
    *,
    data: mujoco.MjData | None = None,
    controller: Controller | None = None,
    fps: float = 30,
    camera: Camera = None,
    width: int = 480,
    height: int = 360,
    shadows: bool = False,
    trace_site: str | None = None,
    scene_option: mujoco.MjvOption | None = None,
) -> np.ndarray:
    """Simulate ``duration`` seconds and return frames (N, height, width, 3) uint8.

    Steps ``mj_step`` from ``data`` (default: the robot's ``data``, else the
    first keyframe), **advancing it in place** — pass a copy
    (``copy.copy(data)``) to keep the original. Before every physics step,
    ``controller(model, data)`` is called; it sets ``data.ctrl`` or returns
    the control vector. Frame k shows time ``k / fps`` after the start;
    N = round(duration · fps) frames, so the video lasts ``duration``.
    ``trace_site`` draws the path of that site so far (sampled per frame).
    """
    model_, robot_data = _unpack(model)
    if not (np.isfinite(duration) and duration > 0 and fps > 0):
        raise ValueError(f"duration and fps must be positive, got {duration} and {fps}")
    data = _state(model_, data if data is not None else robot_data)
    site = _site_id(model_, trace_site) if trace_site is not None else None
    renderer = _renderer(model_, width, height)
    cam = _camera(model_, camera)
    count = max(1, round(duration * fps))
    frames = np.empty((count, height, width, 3), dtype=np.uint8)
    path = np.zeros((count, 3))
    start, half_step = data.time, 0.5 * model_.opt.timestep
    for k in range(count):
        while data.time - start < k / fps - half_step:
            _control(controller, model_, data)
            mujoco.mj_step(model_, data)
        trace = None
        if site is not None:
            path[k] = data.site_xpos[site]
            trace = path[: k + 1]
        _draw(renderer, data, cam, shadows, scene_option, trace, out=frames[k])
    return frames


def _control(controller: Controller | None, model: mujoco.MjModel, data: mujoco.MjData) -> None:
    if controller is None:
        return
    ctrl = controller(model, data)
    if ctrl is not None:
        ctrl = np.asarray(ctrl, dtype=float)
        if ctrl.shape != (model.nu,):
            raise ValueError(
                f"the controller returned shape {ctrl.shape}; expected ({model.nu},) "
                "(one value per actuator) or None after setting data.ctrl"
            )
        data.ctrl[:] = ctrl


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


#: the Franka's workspace in front of it, seen from the front left
WORKSPACE_CAMERA = ((0.35, 0.0, 0.5), 1.7, 140.0, -20.0)


def run_video(
    target,
    run,
    fps: float = 12,
    seconds: float | None = None,
    camera: Camera = None,
    width: int = 320,
    height: int = 240,
) -> np.ndarray:
    """A video of a recorded closed-loop run (:class:`labkit.reactive.Run`) of ``target``:
    its joint path at ``fps`` frames per second, the end effector traced, a moving obstacle
    where it was, the first ``seconds`` only if given. The camera defaults to
    :data:`WORKSPACE_CAMERA`."""
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    every = max(1, round(1 / (fps * run.dt)))
    rows = slice(0, None if seconds is None else int(seconds / run.dt) + 1, every)
    mocap = None if run.obstacle is None else run.obstacle[rows]
    return render_trajectory(
        target,
        run.q[rows],
        camera=look_at(*WORKSPACE_CAMERA) if camera is None else camera,
        width=width,
        height=height,
        trace_site="ee",
        mocap_pos=mocap,
    )
