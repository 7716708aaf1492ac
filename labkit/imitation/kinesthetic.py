"""Kinesthetic demonstrations: the Franka moved by hand through its joint space, recorded.

In kinesthetic teaching a person holds the arm (gravity-compensated, so it offers no
resistance) and guides it through the motion while the joint encoders record. What is
recorded is a motion of the robot's own body — the correspondence problem disappears, the
posture is demonstrated — but it carries the person: an uneven pace and an unsteady hand.
Simulated here:

* the person moves the arm through joint-space ``waypoints`` one after the other, each
  segment with the minimum-jerk profile of human point-to-point motion (Flash and Hogan
  1985), ``q(τ) = q_a + (q_b − q_a)(10τ³ − 15τ⁴ + 6τ⁵)``, the segments' durations
  proportional to their joint-space lengths;
* the unsteadiness: a slow wander, white noise smoothed by a Gaussian of ``smoothing``
  seconds and scaled to ``tremor`` rad (standard deviation) per joint, faded in and out by
  ``sin²(π t/T)`` so that the recording starts and ends at rest on its waypoints (white
  noise low-passed once instead moved the hand by 2.5 mm between readings, measured: a hand
  shakes less);
* the encoders: white noise of ``noise`` rad on every reading (the Franka's own resolve
  about 1e-4 rad), then the limits.

Two recordings through the same waypoints differ by the wander and the noise alone — a
model of two demonstrations of the same motion by the same person.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from labkit.robots.arm import FrankaArm
from labkit.validation import instance, positive

__all__ = ["KinestheticRecording", "kinesthetic_recording"]


@dataclass(frozen=True, eq=False)
class KinestheticRecording:
    """``t`` (T,) seconds, ``q`` (T, 7) the recorded joint angles, ``hand`` (T, 3) the hand
    position at each reading (the arm's forward kinematics), ``waypoints`` (k, 7)."""

    t: np.ndarray
    q: np.ndarray
    hand: np.ndarray
    waypoints: np.ndarray

    @property
    def dt(self) -> float:
        """The recording period (s)."""
        return float(self.t[1] - self.t[0])


def kinesthetic_recording(
    arm: FrankaArm,
    waypoints,
    duration: float,
    rng: np.random.Generator,
    *,
    rate: float = 100.0,
    tremor: float = 0.02,
    smoothing: float = 0.3,
    noise: float = 1e-4,
) -> KinestheticRecording:
    """A recording of ``duration`` seconds at ``rate`` Hz of the arm guided by hand through
    ``waypoints`` (k ≥ 2, 7) (module docstring); ``rng`` draws the wander and the noise."""
    instance(arm, FrankaArm, "arm", "labkit.load_arm()")
    points = np.asarray(waypoints, dtype=float)
    if points.ndim != 2 or points.shape[1] != 7 or len(points) < 2:
        raise ValueError(
            f"waypoints must be at least two Franka configurations, shape (k, 7), "
            f"got shape {points.shape}"
        )
    if not np.all(np.isfinite(points)):
        raise ValueError("waypoints must hold finite numbers")
    outside = np.flatnonzero(np.any((points < arm.lower) | (points > arm.upper), axis=1))
    if outside.size:
        raise ValueError(f"waypoint {outside[0]} is outside the joint limits")
    duration = positive(duration, "duration")
    rate = positive(rate, "rate")
    tremor = positive(tremor, "tremor", zero=True)
    smoothing = positive(smoothing, "smoothing")
    noise = positive(noise, "noise", zero=True)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")

    count = int(round(duration * rate)) + 1
    t = np.arange(count) / rate
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if not np.all(lengths > 0):
        raise ValueError("consecutive waypoints must differ")
    ends = duration * np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum()
    segment = np.clip(np.searchsorted(ends, t, side="right") - 1, 0, len(lengths) - 1)
    tau = np.clip((t - ends[segment]) / (ends[segment + 1] - ends[segment]), 0.0, 1.0)
    profile = tau**3 * (10 - 15 * tau + 6 * tau**2)
    path = points[segment] + (points[segment + 1] - points[segment]) * profile[:, None]

    # the wander: white noise smoothed by a Gaussian of `smoothing` seconds, scaled to `tremor`
    wander = gaussian_filter1d(rng.standard_normal((count, 7)), smoothing * rate, axis=0)
    wander *= tremor / max(float(wander.std()), 1e-12)
    fade = np.sin(np.pi * t / duration) ** 2
    q = path + fade[:, None] * wander + noise * rng.standard_normal((count, 7))
    q = np.clip(q, arm.lower, arm.upper)
    hand = np.array([arm.fk(row)[0] for row in q])
    return KinestheticRecording(t=t, q=q, hand=hand, waypoints=points)
