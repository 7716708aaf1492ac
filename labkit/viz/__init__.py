"""Viewing: headless rendering and videos (:mod:`~labkit.viz.render`), plots of 2-D worlds,
trees and paths (:mod:`~labkit.viz.plot`), and sliders that stay out of unattended runs
(:mod:`~labkit.viz.widgets`). :mod:`~labkit.viz._gl` picks the OpenGL backend before MuJoCo
loads."""
