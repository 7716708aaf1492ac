"""MuJoCo renderers for :mod:`labkit.viz.render`: a small cache of them, and one scene drawn.

A ``mujoco.Renderer`` owns an OpenGL context and costs far more to create than a
frame costs to draw, so renderers are kept, one per (model, width, height), the
:data:`MAX_RENDERERS` most recently used. :func:`close` frees them (and runs at
exit, before the GL backend's own exit handlers).
"""

from __future__ import annotations

import atexit
import os
import platform
from collections import OrderedDict

import mujoco
import numpy as np

from labkit.validation import whole
from labkit.viz import backend as gl_backend
from labkit.viz.backend import backend_report

__all__ = [
    "MAX_RENDERERS",
    "TRACE_RGBA",
    "add_marker",
    "add_polyline",
    "close",
    "draw",
    "renderer",
]

#: renderers kept at once
MAX_RENDERERS = 4
#: colour of a traced site path
TRACE_RGBA = np.array([0.1, 0.75, 1.0, 1.0], dtype=np.float32)
_TRACE_RADIUS = 0.005  # metres

_renderers: OrderedDict[tuple[int, int, int], mujoco.Renderer] = OrderedDict()


def close() -> None:
    """Free every cached renderer (and its OpenGL context)."""
    while _renderers:
        _, cached = _renderers.popitem()
        cached.close()


def renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A renderer for ``model`` at ``width`` × ``height``, reused across calls."""
    key = (id(model), width, height)
    cached = _renderers.get(key)
    if cached is not None and cached.model is model:
        _renderers.move_to_end(key)
        return cached
    if cached is not None:  # a stale entry whose model id was reused
        _renderers.pop(key).close()
    _check_size(model, width, height)
    made = _new_renderer(model, width, height)
    if not _renderers:
        # Registered after the GL backend's own exit handlers (mujoco.egl registers one
        # when its display is first opened), so this runs first: contexts are freed
        # while the display still exists.
        atexit.unregister(close)
        atexit.register(close)
    _renderers[key] = made
    while len(_renderers) > MAX_RENDERERS:
        _, oldest = _renderers.popitem(last=False)
        oldest.close()
    return made


def _new_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """Create a ``mujoco.Renderer``, turning an OpenGL failure into advice."""
    if gl_backend.backend() == "glfw" and not _has_display():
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
    advice = "" if gl_backend.INSTALL_HINT in report else f" To fix it, {gl_backend.INSTALL_HINT}."
    return RuntimeError(
        "labkit.viz.render: MuJoCo could not create an OpenGL context for offscreen rendering: "
        f"{reason}. {report}.{advice}"
    )


def _check_size(model: mujoco.MjModel, width: int, height: int) -> None:
    whole(width, "width")
    whole(height, "height")
    max_w, max_h = model.vis.global_.offwidth, model.vis.global_.offheight
    if width > max_w or height > max_h:
        raise ValueError(
            f"{width} × {height} is larger than the model's offscreen buffer {max_w} × {max_h}; "
            f'render smaller or raise <visual><global offwidth=".." offheight=".."/> in the MJCF'
        )


def draw(
    renderer: mujoco.Renderer,
    data: mujoco.MjData,
    camera: int | mujoco.MjvCamera,
    shadows: bool,
    scene_option: mujoco.MjvOption | None,
    trace: np.ndarray | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Render ``data`` from ``camera``, with a polyline ``trace`` (N, 3) if given.

    ``shadows`` switches reflections too: both are the expensive part on a CPU.
    """
    renderer.update_scene(data, camera=camera, scene_option=scene_option)
    flags = renderer.scene.flags
    flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
    flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = shadows
    if trace is not None and len(trace) > 1:
        add_polyline(renderer.scene, trace, TRACE_RGBA, _TRACE_RADIUS)
    return renderer.render(out=out)


def add_polyline(
    scene: mujoco.MjvScene, points: np.ndarray, rgba, size: float, *, line: bool = False
) -> None:
    """Append segments joining consecutive ``points`` (N, 3) to ``scene``, as many as fit (the
    whole path, thinned evenly): capsules of radius ``size`` metres, or with ``line`` GL lines
    ``size`` pixels wide.

    Lines cost far less on a CPU (llvmpipe): each capsule ~1.5 ms a frame, 600 of them a
    second; 600 lines ~10 ms (measured). A capsule needs a direction, so a segment of length 0
    is left out of the capsules."""
    free = scene.maxgeom - scene.ngeom
    if len(points) < 2 or free < 1:
        return
    if len(points) - 1 > free:  # keep the whole path, coarser
        points = points[np.linspace(0, len(points) - 1, free + 1).round().astype(int)]
    kind = mujoco.mjtGeom.mjGEOM_LINE if line else mujoco.mjtGeom.mjGEOM_CAPSULE
    identity = np.eye(3).ravel()
    for start, end in zip(points[:-1], points[1:], strict=True):
        if not line and np.allclose(start, end):
            continue
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), identity, rgba)
        mujoco.mjv_connector(geom, kind, size, start, end)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1


def add_marker(scene: mujoco.MjvScene, kind: int, position, size, rotation, rgba) -> None:
    """Append one decoration geom (``kind``, e.g. ``mjGEOM_SPHERE``) to ``scene``, if it fits."""
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom,
        kind,
        np.asarray(size, dtype=float),
        np.asarray(position, dtype=float),
        np.asarray(rotation, dtype=float).ravel(),
        rgba,
    )
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    scene.ngeom += 1
