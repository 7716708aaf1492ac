"""The sphere model's passes compiled with numba: clearances, batch checks and certified edges.

These loops are what :class:`~labkit.geometry.arm_model.ArmSphereModel` runs for
:meth:`~labkit.geometry.arm_model.ArmSphereModel.in_collision_batch`,
:meth:`~labkit.geometry.arm_model.ArmSphereModel.first_collision` and
:meth:`~labkit.geometry.arm_model.ArmSphereModel.edge_free`. They read the model's arrays
as one :class:`~labkit.geometry.sphere_arrays.SphereArrays` (built by the model, never by
hand) and compute, per configuration, the same quantities the model's docstrings state:

- forward kinematics along the chain (the composition of
  :class:`~labkit.geometry.chain.KinematicChain`), then the world centres of the spheres;
- per sphere that may meet an obstacle, a lower bound on its clearance from the distance
  grid (:mod:`labkit.geometry.obstacles`), made exact where it falls below ``tau``;
- per self pair, the geoms' bounding spheres first (their gap bounds every member pair
  from below), the member sphere pairs exactly where that gap falls below ``tau``.

A configuration collides when some bound is ≤ 0 (computed with ``tau = 0``, so such a
bound is exact). :func:`edge_free` certifies a segment with the motion bounds of
:mod:`labkit.geometry.edges`: clearances ``c(k) + c(k+1) > b`` at the ends of every
interval, intervals that fail split into pieces.

Why compiled: one configuration is ~100 small array operations (9 bodies, 64 spheres, a
few dozen pairs); numpy pays ~1 µs of overhead per call, so a single configuration cost
~150 µs and a batch of 256 ~1 ms. The same loops compiled run at about 1.5 µs per
configuration whatever the batch (``benchmarks/collision.py``). They are compiled once per
machine and cached next to this file (``cache=True``); :func:`warm_up` runs each on a tiny
model so that the first real call does not pay the compilation (14 s on a cold cache,
about a second from the cache).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from labkit.geometry.sphere_arrays import tiny_arrays

__all__ = ["edge_free", "first_collision", "in_collision_batch", "warm_up"]

#: the most pieces a failing edge interval is split into at once
MAX_PIECES = 64


# ------------------------------------------------------------------ kinematics
@numba.njit(cache=True, inline="always")
def _place(q, a, frames, centres):
    """Body poses ``frames`` (B, 3, 4) and sphere centres ``centres`` (S, 3) at ``q`` (7,)."""
    for b in range(a.parent.shape[0]):
        p = a.parent[b]
        for i in range(3):
            for j in range(4):
                if p < 0:
                    value = a.offsets[b, i, j]
                else:
                    value = (
                        frames[p, i, 0] * a.offsets[b, 0, j]
                        + frames[p, i, 1] * a.offsets[b, 1, j]
                        + frames[p, i, 2] * a.offsets[b, 2, j]
                    )
                    if j == 3:
                        value += frames[p, i, 3]
                frames[b, i, j] = value
        k = a.joint[b]
        if k >= 0:  # R ← R Rz(θ): columns 0 and 1 turn
            c, s = math.cos(q[k] - a.ref[k]), math.sin(q[k] - a.ref[k])
            for i in range(3):
                x, y = frames[b, i, 0], frames[b, i, 1]
                frames[b, i, 0] = c * x + s * y
                frames[b, i, 1] = c * y - s * x
            if a.has_post[b]:
                for i in range(3):
                    r0, r1, r2 = frames[b, i, 0], frames[b, i, 1], frames[b, i, 2]
                    for j in range(4):
                        value = r0 * a.post[b, 0, j] + r1 * a.post[b, 1, j] + r2 * a.post[b, 2, j]
                        if j == 3:
                            value += frames[b, i, 3]
                        frames[b, i, j] = value
    for s in range(a.sphere_body.shape[0]):
        b = a.sphere_body[s]
        for i in range(3):
            centres[s, i] = (
                frames[b, i, 0] * a.sphere_centre[s, 0]
                + frames[b, i, 1] * a.sphere_centre[s, 1]
                + frames[b, i, 2] * a.sphere_centre[s, 2]
                + frames[b, i, 3]
            )


# ------------------------------------------------------------------ distances
@numba.njit(cache=True, inline="always")
def _sdf(x, y, z, a, o):
    """Signed distance of the point (x, y, z) to rounded box ``o``."""
    dx, dy, dz = x - a.obs_pos[o, 0], y - a.obs_pos[o, 1], z - a.obs_pos[o, 2]
    r = a.obs_rot_t[o]
    qx = abs(r[0, 0] * dx + r[0, 1] * dy + r[0, 2] * dz) - a.obs_half[o, 0]
    qy = abs(r[1, 0] * dx + r[1, 1] * dy + r[1, 2] * dz) - a.obs_half[o, 1]
    qz = abs(r[2, 0] * dx + r[2, 1] * dy + r[2, 2] * dz) - a.obs_half[o, 2]
    inside = min(max(qx, max(qy, qz)), 0.0)
    ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    return math.sqrt(ox * ox + oy * oy + oz * oz) + inside - a.obs_round[o]


@numba.njit(cache=True, inline="always")
def _point(frame, local, out):
    for i in range(3):
        out[i] = frame[i, 0] * local[0] + frame[i, 1] * local[1] + frame[i, 2] * local[2]
        out[i] += frame[i, 3]


@numba.njit(cache=True, inline="always")
def _segment_distance(p1, q1, p2, q2):
    """Distance between segments p1–q1 and p2–q2 (the closed form of
    :func:`labkit.geometry.distance.segment_distance`)."""
    a = b = c = e = f = 0.0
    for i in range(3):
        d1, d2, r = q1[i] - p1[i], q2[i] - p2[i], p1[i] - p2[i]
        a += d1 * d1
        e += d2 * d2
        b += d1 * d2
        c += d1 * r
        f += d2 * r
    denom = a * e - b * b
    s = (b * f - c * e) / denom if denom > 1e-12 * max(a * e, 1e-300) else 0.0
    s = min(max(s, 0.0), 1.0)
    t = min(max((b * s + f) / max(e, 1e-300), 0.0), 1.0)
    s = min(max((b * t - c) / max(a, 1e-300), 0.0), 1.0)
    gap2 = 0.0
    for i in range(3):
        g = p1[i] - p2[i] + (q1[i] - p1[i]) * s - (q2[i] - p2[i]) * t
        gap2 += g * g
    return math.sqrt(gap2)


@numba.njit(cache=True, inline="always")
def _nearest_allowed(x, y, z, a, s):
    """Exact distance of sphere ``s``'s centre to the nearest obstacle it may meet."""
    best = np.inf
    for o in range(a.obs_pos.shape[0]):
        if a.allowed_inf[s, o] == 0.0:
            best = min(best, _sdf(x, y, z, a, o))
    return best


@numba.njit(cache=True)
def _bounds(q, a, tau_env, tau_pair, beyond, complete, scratch, out):
    """Lower bounds ``out`` (S + GP,) on every sphere's clearance and every geom pair's
    distance (the least of its sphere pairs') at ``q``, exact wherever they fall below
    ``tau_env`` / ``tau_pair``; returns the smallest, or the first that is ≤ 0 (a contact:
    the row is left unfinished). With ``complete`` False only whether some bound is ≤ 0
    counts (pairs farther apart than ``tau_pair`` are skipped). ``scratch``: the arrays of
    :func:`_scratch`. ``beyond``: ``q`` may leave the joint limits (then pairs proven apart
    within them are checked too)."""
    frames, centres, groups, ends = scratch
    _place(q, a, frames, centres)
    ns = a.sphere_radius.shape[0]
    lowest = np.inf
    for s in range(ns):
        out[s] = np.inf
    shape, strides = a.grid_shape, a.grid_strides
    for e in range(a.env_spheres.shape[0]):
        s = a.env_spheres[e]
        x, y, z = centres[s, 0], centres[s, 1], centres[s, 2]
        r = a.sphere_radius[s]
        i = int(math.floor(x * a.grid_scale + a.grid_shift[0]))
        j = int(math.floor(y * a.grid_scale + a.grid_shift[1]))
        k = int(math.floor(z * a.grid_scale + a.grid_shift[2]))
        if 0 <= i < shape[0] and 0 <= j < shape[1] and 0 <= k < shape[2]:
            node = i * strides[0] + j * strides[1] + k * strides[2]
            bound = a.grid_first[node] - r
            if bound <= tau_env:  # above tau the grid's bound is enough
                o = a.grid_nearest[node]
                exact = _sdf(x, y, z, a, o) + a.allowed_inf[s, o] - r
                others = a.grid_second[node] - r
                if others < exact and others < tau_env:
                    bound = _nearest_allowed(x, y, z, a, s) - r
                else:
                    bound = min(exact, others)
        else:  # outside the grid (not reached within the chain's bounds): every obstacle
            bound = _nearest_allowed(x, y, z, a, s) - r
        out[s] = bound
        if bound <= 0.0:
            return bound  # a contact: the rest of the row is not needed
        lowest = min(lowest, bound)
    for g in range(a.group_body.shape[0]):
        _point(frames[a.group_body[g]], a.group_centre[g], groups[g])
    for g in range(a.gp_start.shape[0]):
        start, stop = a.gp_start[g], a.gp_start[g] + a.gp_count[g]
        if a.gp_apart[g] and not beyond:
            out[ns + g] = np.inf
            continue
        ga, gb = a.gp_groups[g, 0], a.gp_groups[g, 1]
        gap2 = 0.0
        for i in range(3):
            d = groups[ga, i] - groups[gb, i]
            gap2 += d * d
        far = a.gp_threshold[g] + tau_pair
        if gap2 > far * far and not complete:
            continue  # apart by more than tau: the bound itself is not needed
        gap = math.sqrt(gap2) - a.gp_threshold[g]
        if gap <= tau_pair:  # the bounding spheres are close: the segments' capsules
            fa, fb = frames[a.group_body[ga]], frames[a.group_body[gb]]
            _point(fa, a.group_segment[ga, 0], ends[0])
            _point(fa, a.group_segment[ga, 1], ends[1])
            _point(fb, a.group_segment[gb, 0], ends[2])
            _point(fb, a.group_segment[gb, 1], ends[3])
            gap = max(
                gap,
                _segment_distance(ends[0], ends[1], ends[2], ends[3])
                - a.group_segment_radius[ga]
                - a.group_segment_radius[gb],
            )
        if gap > tau_pair:
            out[ns + g] = gap
            lowest = min(lowest, gap)
            continue
        closest = np.inf
        for m in range(start, stop):
            u, v = a.pairs[m, 0], a.pairs[m, 1]
            dx = centres[u, 0] - centres[v, 0]
            dy = centres[u, 1] - centres[v, 1]
            dz = centres[u, 2] - centres[v, 2]
            closest = min(closest, math.sqrt(dx * dx + dy * dy + dz * dz) - a.pair_radius[m])
        out[ns + g] = closest
        if closest <= 0.0:
            return closest
        lowest = min(lowest, closest)
    return lowest


@numba.njit(cache=True, inline="always")
def _beyond(q, a):
    for k in range(q.shape[0]):
        if q[k] < a.lower[k] or q[k] > a.upper[k]:
            return True
    return False


@numba.njit(cache=True)
def _scratch(a):
    """Work arrays of :func:`_bounds` (body poses, sphere centres, group centres, segment
    ends) and one row of bounds."""
    scratch = (
        np.empty((a.parent.shape[0], 3, 4)),
        np.empty((a.sphere_radius.shape[0], 3)),
        np.empty((a.group_body.shape[0], 3)),
        np.empty((4, 3)),
    )
    return scratch, np.empty(a.sphere_radius.shape[0] + a.gp_start.shape[0])


# ------------------------------------------------------------------ batch checks
@numba.njit(cache=True)
def in_collision_batch(qs, a, out):
    """``out[n]`` (bool, (N,)): configuration ``qs[n]`` collides under the sphere model."""
    scratch, bounds = _scratch(a)
    for n in range(qs.shape[0]):
        q = qs[n]
        out[n] = _bounds(q, a, 0.0, 0.0, _beyond(q, a), False, scratch, bounds) <= 0.0
    return out


@numba.njit(cache=True)
def first_collision(qs, a):
    """Index of the first row of ``qs`` that collides, or -1."""
    scratch, bounds = _scratch(a)
    for n in range(qs.shape[0]):
        q = qs[n]
        if _bounds(q, a, 0.0, 0.0, _beyond(q, a), False, scratch, bounds) <= 0.0:
            return n
    return -1


# ------------------------------------------------------------------ certified edges
@numba.njit(cache=True)
def edge_free(q_a, q_b, a, resolution, min_step):
    """``(free, checked)``: the segment ``q_a → q_b`` is certified free under the sphere
    model (:meth:`ArmSphereModel.edge_free
    <labkit.geometry.arm_model.ArmSphereModel.edge_free>` states the bound), and how many
    configurations were evaluated.

    Samples at most ``resolution`` apart (max-norm) are evaluated ends first, then
    halving the spacing, and the first collision ends the check. Then every interval
    between neighbours must satisfy ``c_i(lo) + c_i(hi) > Δt · rate_i`` for every sphere
    and pair ``i``; one that fails is split into ``m`` pieces (``m`` from its worst ratio
    of need to clearance, at most :data:`MAX_PIECES`), until all pass (free), a sample
    collides, or a piece is shorter than ``min_step`` (not free).
    """
    ndof = q_a.shape[0]
    delta = q_b - q_a
    span = 0.0
    for k in range(ndof):
        span = max(span, abs(delta[k]))
    steps = max(1, int(math.ceil(span / resolution)))
    ns, npair = a.reach.shape[0], a.gp_reach.shape[0]
    width = ns + npair
    rate = np.zeros(width)
    env_rate, pair_rate = 0.0, 0.0
    for s in range(ns):
        for k in range(ndof):
            rate[s] += a.reach[s, k] * abs(delta[k])
        env_rate = max(env_rate, rate[s])
    for m in range(npair):
        for k in range(ndof):
            rate[ns + m] += a.gp_reach[m, k] * abs(delta[k])
        pair_rate = max(pair_rate, rate[ns + m])
    beyond = _beyond(q_a, a) or _beyond(q_b, a)
    scratch, _ = _scratch(a)
    capacity = 2 * (steps + 1) + 16
    ts = np.empty(capacity)
    bounds = np.empty((capacity, width))
    q = np.empty(ndof)
    row_of = np.empty(steps + 1, dtype=np.int64)
    # a bound above half the motion of its interval certifies it: exact below that
    tau_env, tau_pair = env_rate / 2 / steps, pair_rate / 2 / steps
    rows = 0
    # ends first, then halving the spacing: k with the largest power-of-two divisor first
    order = np.empty(steps + 1, dtype=np.int64)
    order[0], order[1 if steps > 0 else 0] = 0, steps
    filled = 2
    stride = 1
    while stride * 2 < steps:
        stride *= 2
    while stride >= 1:
        for k in range(stride, steps, 2 * stride):
            order[filled] = k
            filled += 1
        stride //= 2
    for index in range(steps + 1):
        k = order[index]
        t = k / steps
        for d in range(ndof):
            q[d] = q_a[d] + t * delta[d]
        ts[rows] = t
        row_of[k] = rows
        lowest = _bounds(q, a, tau_env, tau_pair, beyond, True, scratch, bounds[rows])
        rows += 1
        if lowest <= 0.0:
            return False, rows
    stack = np.empty((capacity, 2), dtype=np.int64)
    top = 0
    for k in range(steps):
        stack[top, 0], stack[top, 1] = row_of[k], row_of[k + 1]
        top += 1
    while top > 0:
        top -= 1
        lo, hi = stack[top, 0], stack[top, 1]
        dt = ts[hi] - ts[lo]
        worst = 0.0
        for c in range(width):
            need = dt * rate[c]
            have = bounds[lo, c] + bounds[hi, c]
            if not have > need:
                worst = max(worst, need / max(have, 1e-12))
        if worst == 0.0:
            continue  # certified
        pieces = min(max(int(math.ceil(1.25 * worst)), 2), MAX_PIECES)
        piece = dt / pieces
        if piece * span < min_step:
            return False, rows
        if rows + pieces > ts.shape[0]:
            grown = 2 * ts.shape[0] + pieces
            ts_new, bounds_new = np.empty(grown), np.empty((grown, width))
            ts_new[:rows], bounds_new[:rows] = ts[:rows], bounds[:rows]
            ts, bounds = ts_new, bounds_new
        if top + pieces > stack.shape[0]:
            stack_new = np.empty((2 * stack.shape[0] + pieces, 2), dtype=np.int64)
            stack_new[:top] = stack[:top]
            stack = stack_new
        piece_env, piece_pair = env_rate / 2 * piece, pair_rate / 2 * piece
        previous = lo
        for p in range(1, pieces):
            t = ts[lo] + dt * p / pieces
            for d in range(ndof):
                q[d] = q_a[d] + t * delta[d]
            ts[rows] = t
            lowest = _bounds(q, a, piece_env, piece_pair, beyond, True, scratch, bounds[rows])
            rows += 1
            if lowest <= 0.0:
                return False, rows
            stack[top, 0], stack[top, 1] = previous, rows - 1
            top += 1
            previous = rows - 1
        stack[top, 0], stack[top, 1] = previous, hi
        top += 1
    return True, rows


# ------------------------------------------------------------------ warm-up
def warm_up() -> None:
    """Run every pass once on a tiny model: compiles them, or loads them from numba's cache
    (``cache=True``: next to this file), before a timed call needs them."""
    a = tiny_arrays()
    qs = np.zeros((2, 7))
    in_collision_batch(qs, a, np.zeros(2, dtype=np.bool_))
    first_collision(qs, a)
    edge_free(qs[0], qs[1] + 0.1, a, 0.05, 1e-4)
