"""Spheres that provably cover every collision geom of the arm.

A sphere model replaces each robot geom by a few spheres whose union contains
it; a configuration where all spheres are clear of an obstacle then has the
geom clear of it too, and one sphere–shape distance formula serves every pair.

Covering a capsule (radius ``r``, segment of length ``L`` along its axis). Put
``k ≥ 2`` centres evenly on the segment, the two ends included, spacing
``s = L / (k − 1)``, all with radius

    R = √(r² + (s/2)²).

A point of the cylindrical part is within ``r`` of the axis and, along the
axis, within ``s/2`` of a centre, so (Pythagoras) within ``R`` of it; a point
of an end cap is within ``r ≤ R`` of the end centre. The union is at most
``R − r`` outside the capsule (the *slack*: a ball reaches that far beyond
the cylinder around its centre, and ``R − r`` beyond the cap along the axis).
``k`` is the least that keeps the slack under the requested bound ``σ``:
``s ≤ 2 √((r + σ)² − r²)``.

Covering a box (half-sizes ``h``): split it into ``n₁ × n₂ × n₃`` equal cells
and put at each cell centre a sphere of radius ``‖w‖`` (``w`` the cell
half-sizes): every point of a cell is within its half-diagonal of the centre.
Each ball contains the cell's inscribed ball, so it reaches at most
``‖w‖ − min w`` outside the box.

A geom on a body with a slide joint (the fingers) moves along the slide axis
``a``: in the body frame at slide coordinate 0 it sweeps ``geom ⊕ {a d : d ∈
[lo, hi]}``, and covering the swept volume covers the geom at every opening.
For a box whose axis is ``a`` the swept volume is a longer box; otherwise the
covering takes its bounding box in the box frame. When the swept volume lies
inside another geom of the parent body (convex: all 16 corners of the box at
both ends of the travel inside it), the nested geom gets no spheres of its own:
the host's spheres cover it, and stand for it in every pair MuJoCo checks for
it (a pair filter must take the union of the two geoms' pairs: the Franka's
fingers collide with ``link6``, the hand, welded to ``link7``, does not). The
Franka's finger pads are inside the ``hand_c1`` capsule at every opening
(corner 16.2 mm from its axis, radius 20 mm), so the fingers cost no spheres
and add no slack; a box of their own would have reached 7.4 mm beyond them.

Radii carry an extra 1e-9 m so that rounding in the frames (1e-15 m measured)
can never open a gap between a sphere and the geom it covers.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from labkit.geometry.chain import SLIDE, KinematicChain, _quat_to_rot

__all__ = ["Spheres", "DEFAULT_SLACK", "cover_capsule", "cover_box"]

#: the largest distance (m) a capsule's covering reaches beyond the capsule, by default
DEFAULT_SLACK = 0.002
_PAD = 1e-9
_TYPES = {
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
}


def cover_capsule(radius: float, half_length: float, slack: float) -> tuple[np.ndarray, float]:
    """Centres (k, 3) on the z axis and the common radius of spheres covering the capsule
    of ``radius`` around the segment ``z ∈ [−half_length, half_length]``, reaching at
    most ``slack`` beyond it."""
    if not slack > 0:
        raise ValueError(f"slack must be positive, got {slack!r}")
    length = 2.0 * half_length
    if length <= 0:
        return np.zeros((1, 3)), float(radius)
    spacing = 2.0 * np.sqrt((radius + slack) ** 2 - radius**2)
    pieces = max(1, int(np.ceil(length / spacing - 1e-12)))
    z = np.linspace(-half_length, half_length, pieces + 1)
    centres = np.zeros((pieces + 1, 3))
    centres[:, 2] = z
    return centres, float(np.sqrt(radius**2 + (length / pieces / 2.0) ** 2))


def cover_box(half, cell: float | None = None) -> tuple[np.ndarray, float, float]:
    """Centres (k, 3), common radius and slack of spheres covering the box of half-sizes
    ``half`` centred at the origin: cells about ``cell`` half-wide (default: the
    smallest half-size, one layer across the thinnest side)."""
    half = np.asarray(half, dtype=float)
    if half.shape != (3,) or not np.all(half > 0):
        raise ValueError(f"half must be 3 positive half-sizes, got {half!r}")
    cell = float(half.min()) if cell is None else float(cell)
    counts = np.maximum(1, np.ceil(half / cell - 1e-12)).astype(int)
    widths = half / counts
    axes = [np.linspace(-h + w, h - w, n) for h, w, n in zip(half, widths, counts, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    radius = float(np.linalg.norm(widths))
    return grid, radius, radius - float(widths.min())


@dataclass(frozen=True, eq=False)
class Spheres:
    """S spheres fixed to the bodies of a :class:`~labkit.geometry.chain.KinematicChain`.

    - ``body`` (S,): chain index of the body each sphere moves with (sorted);
    - ``centre`` (S, 3): centre in that body's frame (finger bodies: at slide 0);
    - ``radius`` (S,); ``geom`` (S,): the MuJoCo geom the sphere covers;
    - ``slack`` (S,): how far (m) the sphere reaches at most beyond its geom;
    - ``nested``: ``(geom, host)`` pairs of MuJoCo geoms that have no spheres of their
      own because they lie inside ``host`` at every joint opening (see the module
      docstring).
    """

    body: np.ndarray
    centre: np.ndarray
    radius: np.ndarray
    geom: np.ndarray
    slack: np.ndarray
    nested: tuple[tuple[int, int], ...] = ()

    def __len__(self) -> int:
        return len(self.radius)

    @classmethod
    def from_arm(cls, arm, chain: KinematicChain | None = None, slack: float = DEFAULT_SLACK):
        """The covering of the collision geoms of a :class:`~labkit.robots.arm.FrankaArm`."""
        return cls.cover(arm.model, chain or KinematicChain.from_arm(arm), slack)

    @classmethod
    def cover(cls, model: mujoco.MjModel, chain: KinematicChain, slack: float = DEFAULT_SLACK):
        """Cover every colliding geom (contype or conaffinity set) of the chain's bodies."""
        slack = float(slack)
        if not (np.isfinite(slack) and slack > 0):
            raise ValueError(f"slack must be a positive number of metres, got {slack!r}")
        body_index = {int(b): k for k, b in enumerate(chain.body_ids)}
        geoms = [
            g
            for g in range(model.ngeom)
            if int(model.geom_bodyid[g]) in body_index
            and (model.geom_contype[g] or model.geom_conaffinity[g])
        ]
        for g in geoms:
            if int(model.geom_type[g]) not in _TYPES:
                raise ValueError(
                    f"robot geom {model.geom(g).name!r} has a type the sphere model cannot cover; "
                    f"supported: {', '.join(_TYPES.values())}"
                )
        nested = []
        rows = []  # (body index, centres (k, 3), radius, geom, slack)
        for g in geoms:
            b = body_index[int(model.geom_bodyid[g])]
            host = _host(model, chain, body_index, geoms, g)
            if host is not None:
                nested.append((g, host))
                continue
            rot = _quat_to_rot(model.geom_quat[g])
            pos = model.geom_pos[g]
            kind = _TYPES[int(model.geom_type[g])]
            size = model.geom_size[g]
            sweep = _sweep(model, chain, b)
            if kind == "box":
                half, centre = size.copy(), np.zeros(3)
                if sweep is not None:
                    axis, lo, hi = sweep
                    local = rot.T @ axis  # the slide axis in box coordinates
                    half = half + np.abs(local) * (hi - lo) / 2
                    centre = local * (hi + lo) / 2
                local_centres, radius, extra = cover_box(half)
                local_centres = local_centres + centre
            else:
                if sweep is not None:
                    raise ValueError(
                        f"geom {model.geom(g).name!r} is a {kind} on a sliding body; only boxes "
                        "there are supported"
                    )
                if kind == "capsule":
                    local_centres, radius = cover_capsule(size[0], size[1], slack)
                else:
                    local_centres, radius = np.zeros((1, 3)), float(size[0])
                extra = radius - float(size[0])
            centres = pos + local_centres @ rot.T
            rows.append((b, centres, radius + _PAD, g, extra + _PAD))
        rows.sort(key=lambda row: (row[0], row[3]))
        body = np.concatenate([np.full(len(r[1]), r[0]) for r in rows]).astype(int)
        centre = np.concatenate([r[1] for r in rows])
        radius = np.concatenate([np.full(len(r[1]), r[2]) for r in rows])
        geom = np.concatenate([np.full(len(r[1]), r[3]) for r in rows]).astype(int)
        extra = np.concatenate([np.full(len(r[1]), r[4]) for r in rows])
        for array in (body, centre, radius, geom, extra):
            array.flags.writeable = False
        return cls(body, centre, radius, geom, extra, tuple(nested))

    def covered(self) -> list[tuple[int, ...]]:
        """Per sphere, the MuJoCo geoms it stands for: its own and those nested in it."""
        extra: dict[int, list[int]] = {}
        for geom, host in self.nested:
            extra.setdefault(host, []).append(geom)
        return [(int(g), *extra.get(int(g), ())) for g in self.geom]

    def of_geom(self, geom: int) -> np.ndarray:
        """Indices of the spheres that cover MuJoCo geom ``geom`` (its host's if nested)."""
        hosts = dict(self.nested)
        return np.flatnonzero(self.geom == hosts.get(int(geom), int(geom)))

    def world_centres(self, chain: KinematicChain, qs, slides=None) -> np.ndarray:
        """Centres (N, S, 3) in the world for configurations ``qs`` (N, 7) (the fingers
        at slide 0 unless ``slides`` is given: the spheres cover every opening at 0)."""
        positions, rotations = chain.frames(qs, slides)
        rot = rotations[:, self.body]
        return positions[:, self.body] + np.einsum("nsij,sj->nsi", rot, self.centre)


def _sweep(model, chain: KinematicChain, b: int):
    """(axis, lo, hi) of the slide joint of chain body ``b``, or None."""
    if chain.joint_kind[b] != SLIDE:
        return None
    body = int(chain.body_ids[b])
    joint = int(model.body_jntadr[body])
    if not model.jnt_limited[joint]:
        raise ValueError(
            f"slide joint {model.joint(joint).name!r} has no range: its geoms cannot be covered"
        )
    lo, hi = model.jnt_range[joint]
    return chain.joint_axis[b] / np.linalg.norm(chain.joint_axis[b]), float(lo), float(hi)


def _host(model, chain: KinematicChain, body_index, geoms, g: int) -> int | None:
    """A capsule or sphere of the parent body that contains box ``g`` over its whole slide
    travel, or None."""
    b = body_index[int(model.geom_bodyid[g])]
    sweep = _sweep(model, chain, b)
    if sweep is None or int(model.geom_type[g]) != mujoco.mjtGeom.mjGEOM_BOX:
        return None
    parent = int(chain.parent[b])
    if parent < 0:
        return None
    axis, lo, hi = sweep
    rot, pos, half = _quat_to_rot(model.geom_quat[g]), model.geom_pos[g], model.geom_size[g]
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    corners = pos + (signs * half) @ rot.T  # in the body frame at slide 0
    corners = np.concatenate([corners + lo * axis, corners + hi * axis])
    # into the parent's frame
    body_rot = _quat_to_rot(chain.offset_quat[b])
    corners = chain.offset_pos[b] + corners @ body_rot.T
    for h in geoms:
        if h == g or body_index[int(model.geom_bodyid[h])] != parent:
            continue
        kind = int(model.geom_type[h])
        if kind not in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_SPHERE):
            continue
        hrot, hpos, hsize = _quat_to_rot(model.geom_quat[h]), model.geom_pos[h], model.geom_size[h]
        local = (corners - hpos) @ hrot  # host coordinates
        half_length = hsize[1] if kind == mujoco.mjtGeom.mjGEOM_CAPSULE else 0.0
        local[:, 2] = np.maximum(np.abs(local[:, 2]) - half_length, 0.0)
        if np.linalg.norm(local, axis=1).max() <= hsize[0]:
            return h
    return None
