"""Viewing: headless rendering and videos (:mod:`~labkit.viz.render`, with its renderer cache
in :mod:`~labkit.viz._renderers` and cameras in :mod:`~labkit.viz.cameras`), plots of 2-D
worlds, trees and paths (:mod:`~labkit.viz.plot`), planner comparisons
(:mod:`~labkit.viz.compare`), the RRT explorer (:mod:`~labkit.viz.explore`), views of the arm
(:mod:`~labkit.viz.arm_views`: pose sliders, the gravity-hold video, query pictures), the
figures of notebook 03 — profiles, time scaling and Cartesian lines
(:mod:`~labkit.viz.trajectories`), the 2-D optimisation and its explorer
(:mod:`~labkit.viz.planar_optimisation`) — the Franka optimisers' comparison table and
figures (:mod:`~labkit.viz.optimisers`), and sliders that stay out of unattended runs
(:mod:`~labkit.viz.widgets`).
:mod:`~labkit.viz.backend` picks the OpenGL backend before MuJoCo loads."""
