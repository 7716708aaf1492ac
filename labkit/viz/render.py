"""Headless frames and videos of MuJoCo scenes, shown with mediapy.

Everything here renders offscreen through ``mujoco.Renderer`` with the
backend chosen by :mod:`labkit.viz.backend` (EGL, then OSMesa, unless ``MUJOCO_GL`` is
set); :func:`backend` says which one is in use.

* :func:`render_frame` — one image of the current state.
* :func:`render_trajectory` — a video of a joint-space path or trajectory,
  kinematics only (``mj_forward`` per frame, no dynamics), optionally with
  the path of a site (e.g. the end effector ``"ee"``) drawn as it is traced.
* :func:`simulate_video` — steps the physics, with a controller, and grabs
  frames at the video rate.
* :func:`run_video` — a video of a recorded closed-loop run (:mod:`labkit.reactive`).
* :func:`show_image`, :func:`show_video` — display in a notebook (Jupyter,
  Colab); outside one they print a one-line note and do nothing else;
  :func:`show_videos` — several videos side by side, each under its caption;
  :func:`save_video` — ``.mp4`` (needs ``ffmpeg``) or ``.gif`` (Pillow only).
  These four live in :mod:`labkit.viz.media`, and :func:`look_at` in
  :mod:`labkit.viz.cameras`; they are part of this module's names, so that a
  notebook needs only ``render``.

Each function accepts a ``mujoco.MjModel`` or a labkit robot (anything with
``.model`` and ``.data``, e.g. :class:`labkit.FrankaArm`), whose ``data`` is
then the default state.

Cameras (:mod:`labkit.viz.cameras`): a camera name of the model (``"front"``,
``"side"``, ``"top"`` in the Franka scenes), its index, ``None``/``-1`` for a
free camera framing the whole model (following the base of a floating-base
robot), or a ``mujoco.MjvCamera``.

Speed on a CPU (Mesa llvmpipe): shadows are the expensive part — the
Franka table scene at 320×240 renders at ~10 frames/s with shadows and ~44
without on one core (``benchmarks/render.py``) — so videos default to
``shadows=False``, which also turns reflections off. Renderers are costly to
create and are kept in a small cache (:mod:`labkit.viz.renderers`), one per
(model, width, height); :func:`close` frees them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import mujoco
import numpy as np

from labkit.viz import cameras
from labkit.viz.backend import backend, backend_report
from labkit.viz.cameras import WORKSPACE_CAMERA, Camera, look_at
from labkit.viz.media import save_video, show_image, show_video, show_videos
from labkit.viz.renderers import TRACE_RGBA, close, draw, renderer
from labkit.viz.renderers import _renderers as _renderers  # the cache, for tests

__all__ = [
    "Camera",
    "Controller",
    "TRACE_RGBA",
    "WORKSPACE_CAMERA",
    "backend",
    "backend_report",
    "close",
    "look_at",
    "render_frame",
    "render_trajectory",
    "run_video",
    "save_video",
    "show_image",
    "show_video",
    "show_videos",
    "simulate_video",
]

#: ``controller(model, data)`` sets ``data.ctrl`` (or returns the control vector)
Controller = Callable[[mujoco.MjModel, mujoco.MjData], Any]


class _Robot(Protocol):
    model: mujoco.MjModel
    data: mujoco.MjData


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


def _site_id(model: mujoco.MjModel, site: str) -> int:
    site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if site_id < 0:
        names = [model.site(i).name for i in range(model.nsite)]
        raise ValueError(f"unknown site {site!r}; the model's sites: {', '.join(names) or 'none'}")
    return site_id


# ------------------------------------------------------------------ filming
@dataclass(frozen=True)
class _Shot:
    """How frames are taken: from which camera, at what size, with shadows or not, the path
    of which site traced, with which extras (``mujoco.MjvOption``)."""

    camera: Camera
    width: int
    height: int
    shadows: bool
    trace_site: str | None = None
    scene_option: mujoco.MjvOption | None = None


def _film(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    count: int,
    advance: Callable[[int], None],
    shot: _Shot,
) -> np.ndarray:
    """Frames (count, height, width, 3) uint8: for ``k = 0 … count-1``, ``advance(k)`` puts
    ``data`` in state ``k`` (positions forwarded), which is drawn with the traced site's path
    up to it. The one frame loop of stills, kinematic videos and simulations."""
    site = None if shot.trace_site is None else _site_id(model, shot.trace_site)
    cached = renderer(model, shot.width, shot.height)
    camera = cameras.resolve(model, shot.camera)
    frames = np.empty((count, shot.height, shot.width, 3), dtype=np.uint8)
    path = np.zeros((count, 3))
    for k in range(count):
        advance(k)
        trace = None
        if site is not None:
            path[k] = data.site_xpos[site]
            trace = path[: k + 1]
        draw(cached, data, camera, shot.shadows, shot.scene_option, trace, out=frames[k])
    return frames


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
    shot = _Shot(camera, width, height, shadows, scene_option=scene_option)
    return _film(model, data, 1, lambda k: None, shot)[0]


# ------------------------------------------------------------- kinematics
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

    def pose(k: int) -> None:
        query.qpos[columns] = rows[k]
        if mocap is not None:
            query.mocap_pos[:] = mocap[k]
        mujoco.mj_forward(model_, query)

    shot = _Shot(camera, width, height, shadows, trace_site, scene_option)
    return _film(model_, query, len(rows), pose, shot)


# ------------------------------------------------------------- simulation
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
    start, half_step = data.time, 0.5 * model_.opt.timestep

    def step_to(k: int) -> None:
        while data.time - start < k / fps - half_step:
            _control(controller, model_, data)
            mujoco.mj_step(model_, data)

    shot = _Shot(camera, width, height, shadows, trace_site, scene_option)
    return _film(model_, data, max(1, round(duration * fps)), step_to, shot)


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


# ------------------------------------------------------------ recorded runs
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
    :data:`~labkit.viz.cameras.WORKSPACE_CAMERA`."""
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
