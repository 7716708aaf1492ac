"""The views of notebook 04 (imitation learning), one module per concept:

* :mod:`~labkit.imitation.views.fields` — in the plane: learned 2-D fields as streamlines, the
  LASA shapes and named paths;
* :mod:`~labkit.imitation.views.drawing` — on the arm: the Franka drawing a field, and the
  poses of the correspondence problem;
* :mod:`~labkit.imitation.views.cloning` — behaviour cloning and DAgger: drift, data
  efficiency, videos of the reaching task.

Their names are all here (``views.streamlines``, ``views.reaching_videos``). They need the
``lab`` extra (matplotlib, mediapy, ipywidgets), which the grader's install has not: ``import
labkit.imitation`` never imports them, a notebook does (``from labkit.imitation import
views``).
"""

from labkit.imitation.views.cloning import (
    plot_compounding_error,
    plot_data_efficiency,
    reaching_video,
    reaching_videos,
)
from labkit.imitation.views.drawing import drawing_camera, drawing_video, reaching_poses
from labkit.imitation.views.fields import COLOURS, plot_paths, plot_shapes, streamlines

__all__ = [
    "COLOURS",
    "drawing_camera",
    "drawing_video",
    "plot_compounding_error",
    "plot_data_efficiency",
    "plot_paths",
    "plot_shapes",
    "reaching_poses",
    "reaching_video",
    "reaching_videos",
    "streamlines",
]
