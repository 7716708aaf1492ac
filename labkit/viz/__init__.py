"""Viewing, one floor below the topics: the drawing primitives that the topics' views use.

Headless rendering and videos (:mod:`~labkit.viz.render`, with its renderer cache in
:mod:`~labkit.viz.renderers` and cameras in :mod:`~labkit.viz.cameras`), images and videos
shown or saved (:mod:`~labkit.viz.media`), plots of 2-D worlds, trees and paths
(:mod:`~labkit.viz.plot`), views of the arm (:mod:`~labkit.viz.arm_views`: pose sliders, the
gravity-hold video), sliders that stay out of unattended runs (:mod:`~labkit.viz.widgets`) and
notebooks as web pages (:mod:`~labkit.viz.export`). :mod:`~labkit.viz.backend` picks the OpenGL
backend before MuJoCo loads.

A topic's own figures and videos live in its package, ``labkit.<topic>.views``
(:mod:`labkit.planning.views`, :mod:`labkit.reactive.views`, :mod:`labkit.trajopt.views`,
:mod:`labkit.imitation.views`, :mod:`labkit.rl.views`, :mod:`labkit.cito.views`), which only a
notebook imports. Nothing here imports a topic (``tests/test_layers.py``)."""
