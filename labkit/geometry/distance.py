"""Signed distances between spheres and primitive shapes, vectorised over leading axes.

Every function takes sphere centres ``(..., 3)`` and radii ``(...)`` and a shape
whose parameters broadcast against them, and returns the signed distance
``(...)``: the gap between the surfaces when positive, minus the penetration
depth when negative (for a sphere and a convex shape, the length of the
shortest translation that separates them). All of them are

    d(c) = φ(c) − r

with ``φ`` the signed distance function of the shape: the distance from the
point ``c`` to the shape outside, minus the distance to its surface inside.
``φ`` is 1-Lipschitz, ``|φ(c) − φ(c')| ≤ |c − c'|``, which is what lets a
distance at one configuration bound it along a motion (see
:meth:`labkit.geometry.arm_model.ArmSphereModel.edge_free`).

For a box of half-sizes ``h`` in its own frame (``p`` the centre in box
coordinates), with ``q = |p| − h`` per axis,

    φ_box(p) = ‖max(q, 0)‖ + min(max_k q_k, 0),

and a capsule (radius ``ρ``, segment ``a``–``b``) is the set of points within
``ρ`` of the segment, so ``φ_capsule(c) = dist(c, [a, b]) − ρ``. Both are special
cases of a *rounded box* (a box grown by ``ρ``): ``φ = φ_box − ρ``; a capsule
is a rounded box with half-sizes ``(0, 0, half length)`` along its axis and a
sphere one with zero half-sizes. :func:`sphere_rounded_box` is the one formula
the arm model uses for all three.

MuJoCo's ``mj_geomDistance`` gives the same numbers (tested on random poses,
1e-9 apart for separated shapes).
"""

from __future__ import annotations

import numpy as np

from labkit.validation import as_array

__all__ = [
    "sphere_sphere",
    "sphere_box",
    "sphere_capsule",
    "sphere_plane",
    "sphere_rounded_box",
    "point_box_sdf",
    "segment_distance",
]


def point_box_sdf(points, half) -> np.ndarray:
    """Signed distance (...) of ``points`` (..., 3), in box coordinates, to the box of
    half-sizes ``half`` (..., 3) centred at the origin: ``‖max(q, 0)‖ + min(max q, 0)``
    with ``q = |p| − half``."""
    points = as_array(points, "points", (..., 3), finite=False)
    q = np.abs(points) - as_array(half, "half", (..., 3), finite=False)
    outside = np.sqrt(np.square(np.maximum(q, 0.0)).sum(axis=-1))
    return outside + np.minimum(q.max(axis=-1), 0.0)


def sphere_rounded_box(centres, radii, box_pos, box_rot, half, rounding) -> np.ndarray:
    """Signed distance between spheres and rounded boxes.

    The box is centred at ``box_pos`` (..., 3) with axes the columns of ``box_rot``
    (..., 3, 3), half-sizes ``half`` (..., 3), grown by ``rounding`` (...): the
    distance is ``φ_box(Rᵀ (c − x)) − rounding − radius``.
    """
    centres = as_array(centres, "centres", (..., 3), finite=False)
    local = np.einsum(
        "...ji,...j->...i",
        as_array(box_rot, "box_rot", (..., 3, 3), finite=False),
        centres - as_array(box_pos, "box_pos", (..., 3), finite=False),
    )
    return point_box_sdf(local, half) - np.asarray(rounding, dtype=float) - np.asarray(radii)


def sphere_sphere(centres1, radii1, centres2, radii2) -> np.ndarray:
    """``‖c₁ − c₂‖ − r₁ − r₂``: the signed distance between two spheres."""
    centres1 = as_array(centres1, "centres1", (..., 3), finite=False)
    delta = centres1 - as_array(centres2, "centres2", (..., 3), finite=False)
    return np.sqrt(np.square(delta).sum(axis=-1)) - np.asarray(radii1) - np.asarray(radii2)


def sphere_box(centres, radii, box_pos, box_rot, half) -> np.ndarray:
    """Signed distance between spheres and oriented boxes (centre ``box_pos``, axes the
    columns of ``box_rot``, half-sizes ``half``)."""
    return sphere_rounded_box(centres, radii, box_pos, box_rot, half, 0.0)


def sphere_capsule(centres, radii, start, end, capsule_radius) -> np.ndarray:
    """Signed distance between spheres and capsules (segment ``start``–``end``, radius
    ``capsule_radius``): ``dist(c, segment) − ρ − r``, with the closest segment
    point at ``t = clip((c − a)·(b − a) / ‖b − a‖², 0, 1)``."""
    centres = as_array(centres, "centres", (..., 3), finite=False)
    start = as_array(start, "start", (..., 3), finite=False)
    end = as_array(end, "end", (..., 3), finite=False)
    axis = end - start
    length2 = np.square(axis).sum(axis=-1)
    along = ((centres - start) * axis).sum(axis=-1)
    t = np.clip(
        np.divide(
            along, length2, out=np.zeros(np.broadcast(along, length2).shape), where=length2 > 0
        ),
        0.0,
        1.0,
    )
    closest = start + t[..., None] * axis
    gap = np.sqrt(np.square(centres - closest).sum(axis=-1))
    return gap - np.asarray(capsule_radius, dtype=float) - np.asarray(radii)


def sphere_plane(centres, radii, point, normal) -> np.ndarray:
    """Signed distance between spheres and the half-space behind a plane through ``point``
    with unit outward ``normal`` (MuJoCo's plane: the solid is ``z ≤ 0`` in its frame):
    ``(c − p)·n − r``."""
    centres = as_array(centres, "centres", (..., 3), finite=False)
    offset = centres - as_array(point, "point", (..., 3), finite=False)
    normal = as_array(normal, "normal", (..., 3), finite=False)
    return (offset * normal).sum(axis=-1) - np.asarray(radii)


def segment_distance(start1, end1, start2, end2) -> np.ndarray:
    """Distance (M,) between segments ``start1[:, m]``–``end1[:, m]`` and
    ``start2[:, m]``–``end2[:, m]``, for coordinate-major arrays (3, M).

    The closest points ``start1 + s d₁`` and ``start2 + t d₂`` minimise a convex
    quadratic over ``[0, 1]²`` (Ericson, *Real-Time Collision Detection*, 5.1.9): ``s``
    from the unconstrained optimum clamped to [0, 1] (0 for parallel segments and
    points), ``t`` the best for that ``s`` clamped to [0, 1], then ``s`` the best for
    that ``t``. Every candidate is a pair of points of the segments, so the answer is
    never below the true distance, and the last step reaches it in each of Ericson's
    cases.
    """
    d1, d2 = end1 - start1, end2 - start2
    r = start1 - start2
    a = np.einsum("km,km->m", d1, d1)
    e = np.einsum("km,km->m", d2, d2)
    b = np.einsum("km,km->m", d1, d2)
    c = np.einsum("km,km->m", d1, r)
    f = np.einsum("km,km->m", d2, r)
    tiny = 1e-300
    denom = a * e - b * b
    joint = denom > 1e-12 * np.maximum(a * e, tiny)
    s = np.where(joint, (b * f - c * e) / np.where(joint, denom, 1.0), 0.0)
    np.clip(s, 0.0, 1.0, out=s)
    t = np.clip((b * s + f) / np.maximum(e, tiny), 0.0, 1.0)
    s = np.clip((b * t - c) / np.maximum(a, tiny), 0.0, 1.0)
    gap = r + d1 * s - d2 * t
    return np.sqrt(np.einsum("km,km->m", gap, gap))
