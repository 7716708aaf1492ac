"""Sliders in a live notebook, one static picture when a notebook runs unattended.

``ipywidgets.interact`` in a notebook executed headlessly (``pytest --nbmake``,
``jupyter nbconvert --execute``) stalled 4 runs of 6 right after the cell (a
race between nbclient and the widget messages; no browser ever draws them).
:func:`sliders` calls the function once with the sliders' start values there,
and shows real sliders only where a Jupyter front end drew the notebook.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

__all__ = ["live_frontend", "sliders"]

_UNATTENDED = ("nbconvert", "nbclient", "nbmake", "pytest", "papermill")


def _launcher() -> str:
    """The command line of the process that started this kernel ('' when unknown)."""
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            with open(f"/proc/{parent}/cmdline", "rb") as stream:
                return stream.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            return ""
    try:
        import psutil
    except ImportError:
        return ""
    try:
        return " ".join(psutil.Process(parent).cmdline())
    except (psutil.Error, OSError):
        return ""


def live_frontend() -> bool:
    """Whether widgets can be drawn: an IPython kernel started by a Jupyter server
    (JupyterLab, Notebook, VS Code), not by nbclient for nbmake or nbconvert."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    if shell is None or type(shell).__name__ != "ZMQInteractiveShell":
        return False
    if os.environ.get("LABKIT_UNATTENDED") == "1" or not os.environ.get("JPY_SESSION_NAME"):
        return False  # nbclient (nbmake) starts kernels without a session name
    launcher = _launcher()
    return not any(word in launcher for word in _UNATTENDED)


def sliders(function: Callable[..., object], **controls: tuple[float, float, float]) -> None:
    """Call ``function`` under one slider per keyword, ``name=(minimum, maximum, start)``;
    redrawn when a slider is let go. Unattended, call it once with the start values."""
    for name, control in controls.items():
        if len(control) != 3 or not control[0] <= control[2] <= control[1]:
            raise ValueError(
                f"slider {name!r} must be (minimum, maximum, start) with minimum <= start <= "
                f"maximum, got {control!r}"
            )
    if not live_frontend():
        function(**{name: control[2] for name, control in controls.items()})
        return
    import ipywidgets as widgets

    widgets.interact(
        function,
        **{
            name: widgets.FloatSlider(
                value=start,
                min=low,
                max=high,
                step=(high - low) / 100,
                continuous_update=False,
            )
            for name, (low, high, start) in controls.items()
        },
    )
