"""The views of notebook 03 (trajectory optimisation), one module per concept:

* :mod:`~labkit.trajopt.views.trajectories` — the polynomial trajectories: joint-space
  profiles, time scaling and Cartesian lines;
* :mod:`~labkit.trajopt.views.planar` — the 2-D optimisation's figures and its explorer;
* :mod:`~labkit.trajopt.views.optimisers` — the Franka optimisers' comparison table, figures
  and videos.

Their names are all here (``views.plot_profiles``, ``views.compare``). They need the ``lab``
extra (matplotlib, mediapy, ipywidgets), which the grader's install has not: ``import
labkit.trajopt`` never imports them, a notebook does (``from labkit.trajopt import views``).
"""

from labkit.trajopt.views.optimisers import (
    Comparison,
    OptimiserRun,
    compare,
    plot_joint_trajectories,
    plot_limit_usage,
    plot_objectives,
    run_videos,
    side_by_side,
    timed,
)
from labkit.trajopt.views.planar import (
    PlanarSolutions,
    planar_explorer,
    plot_planar,
    plot_planar_setting,
    solve_planar,
)
from labkit.trajopt.views.trajectories import (
    LimitRatios,
    limit_ratios,
    plot_cartesian_line,
    plot_profiles,
    plot_time_scaling,
)

__all__ = [
    "Comparison",
    "LimitRatios",
    "OptimiserRun",
    "PlanarSolutions",
    "compare",
    "limit_ratios",
    "planar_explorer",
    "plot_cartesian_line",
    "plot_joint_trajectories",
    "plot_limit_usage",
    "plot_objectives",
    "plot_planar",
    "plot_planar_setting",
    "plot_profiles",
    "plot_time_scaling",
    "run_videos",
    "side_by_side",
    "solve_planar",
    "timed",
]
