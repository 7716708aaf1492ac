"""Views of the Franka arm (notebook 00): its joints under sliders, and a video of it held (or
not) by joint torques. Any topic's notebook may show an arm with them; they know no topic (the
pictures of planning queries are in :mod:`labkit.planning.views`).

* :func:`pose_sliders` — one slider per joint (within its limits); the picture and the
  end-effector position follow. Unattended (nbconvert, nbmake) it shows the home pose
  once (see :mod:`labkit.viz.widgets`).
* :func:`hold_video` — a torque-controlled arm started at rest at home with
  ``ctrl = τ(q)`` at every physics step: the video and how far the joints drifted.
  Zero torques let it fall; gravity compensation holds it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from labkit.robots import FrankaArm
from labkit.viz import render, widgets
from labkit.viz.cameras import Camera

__all__ = ["Hold", "hold_video", "pose_sliders"]


def pose_sliders(
    arm: FrankaArm, camera: Camera = "front", width: int = 400, height: int = 300
) -> None:
    """Sliders for the joints of ``arm`` (ranges: the joint limits; start: home). Each pose
    is set on ``arm`` (:meth:`~labkit.FrankaArm.set_q`), its end-effector position and
    whether it collides are printed, and it is rendered from ``camera``."""

    def show(**angles: float) -> None:
        q = np.array([angles[name] for name in arm.joint_names])
        arm.set_q(q)
        position, _ = arm.fk(q)
        print("ee position:", position, "  in collision:", arm.in_collision(q))
        frame = render.render_frame(arm.model, arm.data, camera=camera, width=width, height=height)
        render.show_image(frame)

    limits = zip(arm.joint_names, arm.lower, arm.upper, arm.home, strict=True)
    widgets.sliders(show, **{n: (float(lo), float(hi), float(q)) for n, lo, hi, q in limits})


@dataclass(frozen=True)
class Hold:
    """What :func:`hold_video` recorded."""

    #: the video (N, height, width, 3) uint8
    frames: np.ndarray
    #: ``max_j |q_j(T) - home_j|`` (rad) at the end, ``T`` = the video's last frame
    drift: float


def hold_video(
    arm: FrankaArm,
    torques: Callable[[np.ndarray], np.ndarray],
    seconds: float = 1.5,
    *,
    fps: float = 20,
    camera: Camera = "front",
    width: int = 320,
    height: int = 240,
) -> Hold:
    """Start ``arm`` at rest at home and simulate ``seconds`` with ``ctrl = torques(q)`` (7,)
    at every physics step, ``q`` the arm's joint angles then.

    ``arm`` must be torque-actuated (``labkit.load_arm(scene, actuation="torque")``); its
    state is advanced in place. Returns the video and the largest joint drift from home.
    """
    if arm.model.actuator_biastype[0] != mujoco.mjtBias.mjBIAS_NONE:
        raise ValueError(
            "hold_video needs a torque-actuated arm: labkit.load_arm(scene, actuation='torque')"
        )

    def control(model: mujoco.MjModel, data: mujoco.MjData) -> None:
        tau = np.asarray(torques(arm.q), dtype=float)
        if tau.shape != (arm.ndof,) or not np.all(np.isfinite(tau)):
            raise ValueError(
                f"torques(q) must return {arm.ndof} finite joint torques, got {tau!r} "
                f"(shape {tau.shape})"
            )
        data.ctrl[: arm.ndof] = tau

    arm.set_q(arm.home)
    frames = render.simulate_video(
        arm, seconds, controller=control, fps=fps, camera=camera, width=width, height=height
    )
    return Hold(frames, float(np.abs(arm.q - arm.home).max()))
