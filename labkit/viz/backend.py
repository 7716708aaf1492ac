"""Choose MuJoCo's headless OpenGL backend before ``mujoco`` loads its GL module.

How MuJoCo picks a backend (mujoco 3.x/4.x, ``mujoco/rendering/classic/gl_context.py``):
``import mujoco`` imports that module, which reads the ``MUJOCO_GL``
environment variable **once, at import time**, and binds the module attribute
``GLContext`` to ``mujoco.egl.GLContext`` (``egl``), ``mujoco.osmesa.GLContext``
(``osmesa``) or ``mujoco.glfw.GLContext`` (unset, ``glfw``; on macOS ``cgl``
first). ``mujoco.Renderer`` looks that attribute up each time a renderer is
created. Unset ``MUJOCO_GL`` thus means GLFW on Linux, which needs a display
and fails on a headless machine (a server, CI, Docker, a remote kernel).

What this module does, once, when ``labkit`` is imported (it is imported
first by ``labkit/__init__.py``):

* ``MUJOCO_GL`` set by the user: respected as it is, never second-guessed.
* unset, on Linux: probe cheaply which headless backend can load — EGL
  (``libEGL.so.1`` with a driver offering ``EGL_EXT_platform_device``, and a
  GL library), then OSMesa (``libOSMesa``) — by loading the libraries with
  :mod:`ctypes` and asking EGL for its client extensions. No GL context is
  created (that costs 0.1–1 s); the probe takes about 10 ms. The choice is
  written to ``os.environ["MUJOCO_GL"]``, so that ``mujoco``, ``dm_control``
  and child processes (notebook kernels, pytest workers) all agree.
  ``PYOPENGL_PLATFORM`` set to ``egl``/``osmesa`` (and ``MUJOCO_GL`` unset)
  counts as the user's choice, since MuJoCo's EGL/OSMesa modules refuse to
  load under a different PyOpenGL platform.
* unset, on macOS or Windows: left alone; MuJoCo's defaults (CGL, GLFW/WGL)
  work there, and ``egl``/``osmesa`` are not valid values on those systems.

When ``mujoco`` was imported *before* ``labkit`` (``import mujoco`` then
``import labkit``), MuJoCo has already bound ``GLContext`` to what
``MUJOCO_GL`` said at that moment. If that differs from the backend chosen
here (typically: ``MUJOCO_GL`` was unset, so GLFW was bound, and EGL was
chosen now; or the user set ``MUJOCO_GL`` after importing mujoco), this module
rebinds ``mujoco.rendering.classic.gl_context.GLContext`` (and
``mujoco.GLContext``) to the chosen backend's class, so every
``mujoco.Renderer`` created afterwards — labkit's or the user's — uses it.
Renderers created before that keep their context. ``dm_control`` reads
``MUJOCO_GL`` at its own import and is not rebound: import ``labkit`` before
``dm_control`` (or set ``MUJOCO_GL``) to render with dm_control headless.
If PyOpenGL was already initialised for another platform, the rebind can
fail; :func:`backend_report` then says so and suggests restarting Python.

Known sharp edges, left as they are: ``MUJOCO_GL=osmesa`` without
``libOSMesa`` makes ``import mujoco`` itself fail with an ``AttributeError``
inside PyOpenGL (labkit warns with the package to install just before); and
on a Linux desktop EGL is chosen too, while dm_control's interactive viewer
wants ``MUJOCO_GL=glfw`` — set it explicitly for that.

:func:`backend` tells which backend ``mujoco.Renderer`` will use;
:func:`backend_report` explains why, and what to install when nothing works.
"""

from __future__ import annotations

import ctypes
import os
import platform
import sys
import warnings
from collections.abc import Callable, Mapping

__all__ = [
    "HEADLESS_BACKENDS",
    "INSTALL_HINT",
    "backend",
    "backend_report",
    "choose_backend",
    "egl_available",
    "osmesa_available",
]

#: headless backends labkit may choose, in order of preference
HEADLESS_BACKENDS = ("egl", "osmesa")

#: what to do when no backend works (used in error messages)
INSTALL_HINT = (
    "install EGL (preferred; GPU or Mesa software rendering): "
    "`sudo apt-get install libegl1 libgl1` (Debian/Ubuntu), "
    "or OSMesa (software only): `sudo apt-get install libosmesa6`; "
    "or set MUJOCO_GL (egl, osmesa, or glfw with a display) before starting Python"
)

_EGL_NAMES = ("libEGL.so.1", "libEGL.so")
_GL_NAMES = ("libOpenGL.so.0", "libOpenGL.so", "libGL.so.1", "libGL.so")
_OSMESA_NAMES = ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")
_EGL_EXTENSIONS = 0x3055  # EGL_EXTENSIONS, queried on EGL_NO_DISPLAY: client extensions

# The outcome of the selection at import time (see _select()).
_chosen: str | None = None  # the backend labkit wants mujoco to use
_source = ""  # who chose it
_problem: str | None = None  # why rendering cannot work, if known


def _load_first(names: tuple[str, ...]) -> ctypes.CDLL | None:
    """The first of the shared libraries ``names`` that loads, or None."""
    for name in names:
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    return None


def egl_available() -> bool:
    """Whether headless EGL rendering can plausibly work (libraries and driver present).

    Loads ``libEGL`` and a GL library and checks that the EGL driver offers
    ``EGL_EXT_platform_device``, which MuJoCo's EGL backend needs. Creates no
    display and no context.
    """
    egl = _load_first(_EGL_NAMES)
    if egl is None or _load_first(_GL_NAMES) is None:
        return False
    try:
        query = egl.eglQueryString
    except AttributeError:
        return False
    query.restype = ctypes.c_char_p
    query.argtypes = [ctypes.c_void_p, ctypes.c_int]
    extensions = query(None, _EGL_EXTENSIONS) or b""
    return b"EGL_EXT_platform_device" in extensions.split()


def osmesa_available() -> bool:
    """Whether ``libOSMesa`` (software OpenGL) can be loaded."""
    library = _load_first(_OSMESA_NAMES)
    return library is not None and hasattr(library, "OSMesaCreateContextExt")


def choose_backend(
    environ: Mapping[str, str],
    system: str,
    probes: Mapping[str, Callable[[], bool]],
) -> tuple[str | None, str, str | None]:
    """Decide the backend: ``(name or None, who chose it, problem or None)``.

    A pure function of its arguments (the environment, ``platform.system()``
    and availability probes keyed by backend name), so it can be tested
    without touching the machine. ``name`` None means "leave MUJOCO_GL unset
    and let MuJoCo use its default".
    """
    requested = environ.get("MUJOCO_GL", "").strip().lower()
    if requested:
        problem = None
        if requested in HEADLESS_BACKENDS and system == "Linux" and not probes[requested]():
            package = "libegl1 libgl1" if requested == "egl" else "libosmesa6"
            problem = (
                f"MUJOCO_GL={requested} is set but its libraries cannot be loaded "
                f"(`sudo apt-get install {package}`), or unset MUJOCO_GL to let labkit choose"
            )
        return requested, "MUJOCO_GL set by the user", problem
    if system != "Linux":
        return None, f"MuJoCo's default on {system}", None
    pyopengl = environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if pyopengl in HEADLESS_BACKENDS:
        return pyopengl, "PYOPENGL_PLATFORM set by the user", None
    for name in HEADLESS_BACKENDS:
        if probes[name]():
            return name, "chosen by labkit, MUJOCO_GL was unset", None
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return (
            None,
            "MuJoCo's default (glfw; a display is set, EGL and OSMesa were not found)",
            None,
        )
    return (
        None,
        "MuJoCo's default: no headless backend found",
        f"to render headless, {INSTALL_HINT}",
    )


def _gl_context_module():
    """MuJoCo's GL context module if ``mujoco`` is already imported, else None."""
    return sys.modules.get("mujoco.rendering.classic.gl_context")


def _context_class(name: str) -> type:
    """MuJoCo's GLContext class of backend ``name`` (imports PyOpenGL for egl/osmesa)."""
    if name == "egl":
        from mujoco.egl import GLContext
    elif name == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        raise ValueError(f"labkit can only rebind to egl or osmesa, not {name!r}")
    return GLContext


def _rebind_if_needed(name: str) -> str | None:
    """Point an already imported mujoco at backend ``name``; a problem string on failure."""
    module = _gl_context_module()
    if module is None or name not in HEADLESS_BACKENDS:
        return None
    bound = getattr(module, "_MUJOCO_GL", None)
    if bound == name:
        return None
    try:
        cls = _context_class(name)
    except Exception as error:  # ImportError, OSError, PyOpenGL platform errors
        return (
            f"mujoco was imported before labkit with MUJOCO_GL={bound!r} and switching it to "
            f"{name!r} failed ({type(error).__name__}: {error}); restart Python and import labkit "
            f"first, or set MUJOCO_GL={name} before starting Python"
        )
    module.GLContext = cls
    module._MUJOCO_GL = name
    mujoco = sys.modules.get("mujoco")
    if mujoco is not None and hasattr(mujoco, "GLContext"):
        mujoco.GLContext = cls
    return None


def _select() -> None:
    """Run once at import: choose, export to the environment, rebind mujoco if loaded."""
    global _chosen, _source, _problem
    probes = {"egl": egl_available, "osmesa": osmesa_available}
    _chosen, _source, _problem = choose_backend(os.environ, platform.system(), probes)
    if _chosen is not None and "MUJOCO_GL" not in os.environ:
        os.environ["MUJOCO_GL"] = _chosen
    if _chosen is not None:
        _problem = _rebind_if_needed(_chosen) or _problem
    if _problem and _chosen in HEADLESS_BACKENDS:
        # MuJoCo's own message for this case is an AttributeError deep inside PyOpenGL.
        warnings.warn(f"labkit: {_problem}", RuntimeWarning, stacklevel=3)


def backend() -> str:
    """The OpenGL backend ``mujoco.Renderer`` will use.

    One of ``"egl"``, ``"osmesa"``, ``"glfw"``, ``"cgl"``, ``"wgl"``,
    ``"disabled"`` (``MUJOCO_GL=disable``) or ``"none"`` (no backend could be
    loaded: see :func:`backend_report`). Before ``mujoco`` is imported it is
    the backend labkit has asked for.
    """
    module = _gl_context_module()
    if module is None:
        return _chosen or "none"
    cls = getattr(module, "GLContext", None)
    if cls is None:
        return "disabled"
    owner = getattr(cls, "__module__", "")
    if owner.startswith("mujoco."):
        return owner.split(".")[1]
    return "none"


def backend_report() -> str:
    """One paragraph: the backend in use, who chose it, and any known problem."""
    name = backend()
    text = f"OpenGL backend: {name} ({_source}; MUJOCO_GL={os.environ.get('MUJOCO_GL', '<unset>')})"
    if _problem:
        text += f". {_problem[0].upper()}{_problem[1:]}"
    elif name == "none":
        text += f". MuJoCo could not load it; {INSTALL_HINT}"
    return text


_select()
