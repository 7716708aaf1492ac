"""Frames per second of a Franka video, shadows on vs off.

Renders the same joint-space sweep of the arm in the cluttered table scene
with :func:`labkit.viz.render.render_trajectory` at 320×240 (``front`` camera),
once with shadows and reflections on and once with them off (the video
default), and prints frames/s for each and their ratio. The renderer is
created (and the OpenGL context initialised) before timing starts; its
one-off creation time is printed separately, as the reason renderers are
reused. On the 2-core CI machines (Mesa llvmpipe, no GPU) this printed
~16 vs ~62 frames/s (3.8x); pinned to one core ~10 vs ~44 (4.3x). A Menagerie
Panda with meshes measured ~2 vs ~13 frames/s.

Usage: python benchmarks/render.py [--frames 30] [--width 320] [--height 240]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import labkit
from labkit.viz import render

__all__ = ["frames_per_second", "main"]


def frames_per_second(arm: labkit.FrankaArm, qs: np.ndarray, **options) -> float:
    """Rendered frames per second of the trajectory ``qs`` (one frame per row)."""
    start = time.perf_counter()
    frames = render.render_trajectory(arm, qs, **options)
    return len(frames) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30, help="frames per measurement")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    args = parser.parse_args()

    arm = labkit.load_arm("table_clutter")
    qs = np.tile(arm.home, (args.frames, 1))
    qs[:, 0] = np.linspace(-0.8, 0.8, args.frames)
    size = dict(camera="front", width=args.width, height=args.height)

    start = time.perf_counter()
    render.render_frame(arm, shadows=False, **size)  # creates and caches the renderer
    created = time.perf_counter() - start

    on = frames_per_second(arm, qs, shadows=True, **size)
    off = frames_per_second(arm, qs, shadows=False, **size)
    print(f"backend: {render.backend()}; {args.frames} frames at {args.width}x{args.height}")
    print(f"first frame (renderer + GL context creation): {created:.2f} s")
    print(f"shadows on : {on:6.1f} frames/s")
    print(f"shadows off: {off:6.1f} frames/s")
    print(f"ratio off/on: {off / on:.1f}x")
    render.close()


if __name__ == "__main__":
    main()
