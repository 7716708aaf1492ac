"""Signed distances of spheres in CasADi: to an oriented (rounded) box, another sphere, a plane.

The expressions of :mod:`labkit.geometry.distance` written for CasADi matrices (rows are
spheres), with derivatives that exist everywhere a constraint ``g ≥ margin > 0`` can sit:
outside a box its distance is C¹ with a unit gradient; at its kinks CasADi returns a
convex combination of the nearest faces' normals (below); square roots are guarded so
that coinciding points give a zero derivative, not NaN. The clearances of
:mod:`labkit.geometry.symbolic` are built from them (its docstring says what one proves).

**The box distance and its kinks.** For a box of half-sizes ``h`` and a point with
box coordinates ``p``, with ``u = |p| − h`` per axis and ``m = max_k u_k``,

    φ(p) = ‖max(u, 0)‖   if m > 0 (outside),        φ(p) = m   otherwise (inside).

Outside, ``φ`` is the distance to a convex set: continuously differentiable, with
gradient the unit vector from the nearest box point (``|∇φ| = 1``, never zero), so a
constraint ``g(q) ≥ margin`` with ``margin > 0`` lies where ``g`` is C¹ — IPOPT's
setting. ``φ`` is not differentiable on the box's edges and corners and on the
inside's medial planes (where two faces are equally near, ``u_i = u_j = m``). There
the derivative CasADi returns is a convex combination of the nearest faces'
outward normals (``fmax`` splits ties half-half): an element of the Clarke
subdifferential of the convex ``φ``, which points out of the box, so a step from an
infeasible iterate (a sphere inside) moves the sphere out. On a face, the inside and
outside gradients are the same normal. On the mid-plane ``p_k = 0`` between two
opposite faces (where ``|p_k|`` has its kink) the derivative along ``k`` is 0 — there
``φ`` is at its minimum along that axis, and no direction out is better than the
other (a set of measure zero that any step leaves). The square root is taken of
``ss = Σ max(u_k, 0)²`` only where ``m > 0`` (then ``ss > 0``); elsewhere of 1, and
the branch is discarded, so no ``0/0`` derivative appears.

Spheres, capsules and boxes are all rounded boxes (:class:`~labkit.geometry.arm_model.Obstacles`):
``φ = φ_box − ρ``. For zero half-sizes ``max(|p_k|, 0)² = p_k²`` is smooth, so a
sphere obstacle's distance is ``‖p‖ − ρ`` with the usual gradient. A plane (the
half-space ``z ≤ 0`` of its frame, normal ``n``, through ``x₀``) is linear,
``φ = n·(c − x₀)``. Two spheres' distance is smooth except where their centres
coincide (never, for spheres on different links); there the same guarded square
root returns zero derivative.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from labkit.validation import as_array

__all__ = ["box_sdf", "sphere_box", "sphere_plane", "sphere_rounded_box", "sphere_sphere"]


def _rows(centres, name: str):
    """``centres`` as an (n, 3) CasADi matrix (a (3, 1) column is one centre)."""
    if not isinstance(centres, ca.SX | ca.MX | ca.DM):
        centres = ca.DM(np.atleast_2d(np.asarray(centres, dtype=float)))
    if centres.shape == (3, 1):
        centres = centres.T
    if centres.shape[1] != 3:
        raise ValueError(
            f"{name} must be an (n, 3) matrix of centres (or one (3, 1) centre), got shape "
            f"{centres.shape}"
        )
    return centres


def _column(values, n: int, name: str) -> ca.DM:
    """Radii (a number or n numbers) as an (n, 1) DM."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 0:
        values = np.full(n, float(values))
    if values.shape != (n,) or not np.isfinite(values).all():
        raise ValueError(f"{name} must be a number or {n} finite numbers, got shape {values.shape}")
    return ca.DM(values)


def _safe_norm(squared):
    """``√squared`` with a zero derivative where ``squared`` is 0 (instead of 0/0)."""
    positive = squared > 0
    return ca.if_else(positive, ca.sqrt(ca.if_else(positive, squared, 1.0)), 0.0)


def box_sdf(local, half):
    """Signed distance function (n, 1) of the box of half-sizes ``half`` (3,) centred at
    the origin, at the rows of ``local`` (n, 3), points in box coordinates: the exact
    ``‖max(u, 0)‖`` outside and ``max_k u_k`` inside, ``u = |local| − half`` (the module
    docstring says how its kinks are treated)."""
    local = _rows(local, "local")
    half = as_array(half, "half", (3,))
    u = ca.fabs(local) - ca.repmat(ca.DM(half).T, local.shape[0], 1)
    inner = ca.fmax(ca.fmax(u[:, 0], u[:, 1]), u[:, 2])
    squared = ca.sum2(ca.fmax(u, 0.0) ** 2)
    outside = inner > 0
    # squared > 0 wherever inner > 0, so the guarded root is the root there
    outer = ca.sqrt(ca.if_else(outside, squared, 1.0))
    return ca.if_else(outside, outer, inner)


def sphere_rounded_box(centres, radii, box_pos, box_rot, half, rounding):
    """``φ_box(Rᵀ (c − x)) − rounding − r`` (n, 1) for spheres (centres (n, 3), radii) and
    one box (numpy centre ``box_pos`` (3,), axes the columns of ``box_rot`` (3, 3),
    ``half`` (3,)) grown by ``rounding``: :func:`labkit.geometry.distance.sphere_rounded_box`
    in CasADi."""
    centres = _rows(centres, "centres")
    n = centres.shape[0]
    box_rot = np.asarray(box_rot, dtype=float)
    if box_rot.shape != (3, 3) or not np.isfinite(box_rot).all():
        raise ValueError(f"box_rot must be a finite (3, 3) rotation, got shape {box_rot.shape}")
    offset = centres - ca.repmat(ca.DM(as_array(box_pos, "box_pos", (3,))).T, n, 1)
    # rows of the local coordinates: (c − x)ᵀ R; mtimes skips R's exact zeros
    local = offset if np.array_equal(box_rot, np.eye(3)) else offset @ ca.DM(box_rot)
    return box_sdf(local, half) - float(rounding) - _column(radii, n, "radii")


def sphere_box(centres, radii, box_pos, box_rot, half):
    """Signed distances (n, 1) between spheres and one oriented box
    (:func:`sphere_rounded_box` with no rounding)."""
    return sphere_rounded_box(centres, radii, box_pos, box_rot, half, 0.0)


def sphere_sphere(centres1, radii1, centres2, radii2):
    """``‖c₁ − c₂‖ − r₁ − r₂`` (n, 1) for the rows of two (n, 3) centre matrices, with a
    zero derivative where two centres coincide."""
    centres1, centres2 = _rows(centres1, "centres1"), _rows(centres2, "centres2")
    if centres1.shape != centres2.shape:
        raise ValueError(
            f"centres1 and centres2 must have the same shape, got {centres1.shape} and "
            f"{centres2.shape}"
        )
    n = centres1.shape[0]
    gap = _safe_norm(ca.sum2((centres1 - centres2) ** 2))
    return gap - _column(radii1, n, "radii1") - _column(radii2, n, "radii2")


def sphere_plane(centres, radii, point, normal):
    """``(c − x₀)·n − r`` (n, 1): the signed distances between spheres and the half-space
    behind the plane through ``point`` with unit outward ``normal`` (linear in ``c``)."""
    centres = _rows(centres, "centres")
    n = centres.shape[0]
    normal = as_array(normal, "normal", (3,))
    if abs(np.linalg.norm(normal) - 1.0) > 1e-9:
        raise ValueError(f"normal must be a unit vector, got norm {np.linalg.norm(normal)!r}")
    offset = centres - ca.repmat(ca.DM(as_array(point, "point", (3,))).T, n, 1)
    return offset @ ca.DM(normal) - _column(radii, n, "radii")
