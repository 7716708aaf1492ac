"""One round of :func:`~labkit.trajopt.ipopt.solve_ipopt`: :class:`_IpoptRound`, the
rows it keeps of a :class:`~labkit.trajopt.program.TrajectoryProgram`, their values, their
Jacobian and the Lagrangian's Hessian in numpy with fixed sparsity (:class:`_Derivatives`:
the clearance rows' derivatives at one iterate)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from labkit.robots.arm import DOF
from labkit.trajopt.casadi_numpy import _Buffered, _pattern
from labkit.trajopt.problem import finite_differences
from labkit.validation import positive

if TYPE_CHECKING:
    from labkit.trajopt.program import TrajectoryProgram

__all__ = ["_IpoptRound"]


@dataclass(frozen=True)
class _Derivatives:
    """The clearance rows' derivatives at one iterate (:meth:`_IpoptRound._clearance`):
    the sphere rows' ``values`` (R,), each row's centre Jacobian ``centre_jacobians``
    (R, 3, 7), the distance ``gradients`` (R, 3) and
    ``hessians`` (R, 3, 3) in the centre, ``row`` ``∇_q c_r`` (R, 7), each row's
    ``weights`` in its group's soft minimum (R,; ones without one) and ``group_row``, the
    constraint rows' ``∇_q h_g`` (G, 7)."""

    values: np.ndarray
    centre_jacobians: np.ndarray
    gradients: np.ndarray
    hessians: np.ndarray
    row: np.ndarray
    weights: np.ndarray
    group_row: np.ndarray


class _IpoptRound:
    """One round of :func:`~labkit.trajopt.ipopt.solve_ipopt`: the constraints ``g(x)``,
    their Jacobian and the Lagrangian's Hessian as numpy evaluations with fixed sparsity,
    ``x = vec(Q)`` knot by knot.

    Why by hand: CasADi's own Hessian of the whole programme colours the (N+1)·7 variables
    (every torque couples three knots: ~35 colours) and sweeps the whole graph once per
    colour: 90 ms an evaluation through MX, 8.4 s to generate in SX (table_clutter, 3101
    rows, measured). The Lagrangian is a sum of small terms, so its Hessian is a sum of
    small dense blocks, each one small Function mapped: ``μ_kᵀ τ_k(q_{k−1}, q_k, q_{k+1})``
    (21 × 21, with ``μ_k = λ_τ,k + (λ_ṫ,k−1 − λ_ṫ,k) / dt``: the torque rates are linear in
    the torques), the goal's (7 × 7) and, at each checked point ``q_p``, the clearance rows'

        ∇²_q Σ_r λ_r φ_o(x_s(q)) = Σ_s J_sᵀ (Σ_o λ_so ∇²φ_o) J_s + ∇²_q (Σ_s g_sᵀ x_s(q)),
        g_s = Σ_o λ_so ∇φ_o(x_s)

    (sphere centres ``x_s``, their Jacobians ``J_s``), scattered with the interpolation
    weights ``(1 − s)², s(1 − s), s²`` onto the knots ``a, b`` of the point.

    With ``soft = β`` (1/m) the rows of one point and one obstacle are one row, their
    soft minimum ``h = −(1/β) log Σ_r exp(−β c_r)``: ``min_r c_r − log(n)/β ≤ h ≤ min_r c_r``,
    so ``h ≥ margin`` keeps every sphere of the group at the margin, at most ``log(n)/β``
    more carefully than needed. With the weights ``w_r = exp(−β (c_r − h))`` (Σ w_r = 1)

        ∇h = Σ_r w_r ∇c_r,    ∇²h = Σ_r w_r ∇²c_r − β (Σ_r w_r ∇c_r ∇c_rᵀ − ∇h ∇hᵀ),

    so the Hessian above takes the multipliers ``λ_g w_r`` and a 7 × 7 term per point. Why:
    IPOPT's linear algebra grows with the rows (table_clutter: 3101 sphere rows at 6 ms an
    iteration in MUMPS against 1 ms for its 196 groups), and the rows of one obstacle at one point are mostly
    spheres of the same link at nearly the same distance (measured in
    :data:`labkit.trajopt.ipopt.SOFT_MINIMUM`).
    """

    def __init__(
        self,
        program: TrajectoryProgram,
        a,
        b,
        s,
        pi,
        ri,
        torque_knots=None,
        rate_knots=None,
        soft: float | None = None,
    ):
        self.program = program
        n = program.knots
        self.n, self.nx = n, DOF * (n + 1)
        self._torque_rows(torque_knots, rate_knots)
        obstacles = self._clearance_groups(a, b, s, pi, ri, soft)
        self._mapped_functions(obstacles)
        self._sums()
        self.goal_rows = 3 + (program.goal_cos is not None)
        sizes = [DOF * n, DOF * len(self.torque_knots), DOF * len(self.rate_knots)]
        sizes += [self.goal_rows, self.G]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)])
        self.ng = int(self.offsets[-1])
        self._cached = None
        self._jacobian_pattern()
        self._hessian_pattern()

    def _torque_rows(self, torque_knots, rate_knots) -> None:
        """The knots with torque rows, the intervals k (τ_{k+1} − τ_k) with rate rows, and
        the knots whose torques they need (default: every row)."""
        every = np.arange(self.n + 1)
        self.torque_knots = every if torque_knots is None else np.unique(torque_knots)
        self.rate_knots = every[:-1] if rate_knots is None else np.unique(rate_knots)
        self.evaluated = np.union1d(
            self.torque_knots, np.union1d(self.rate_knots, self.rate_knots + 1)
        ).astype(int)
        E = self.evaluated
        self._pos_t = np.searchsorted(E, self.torque_knots)
        self._pos_up = np.searchsorted(E, self.rate_knots + 1)
        self._pos_down = np.searchsorted(E, self.rate_knots)

    def _clearance_groups(self, a, b, s, pi, ri, soft) -> np.ndarray:
        """The sphere rows (point ``pi``, row ``ri``) at the checked points ``a, b, s``
        and the constraint rows they make; returns each sphere row's obstacle."""
        program = self.program
        used = np.unique(pi)
        self.U, self.R = len(used), len(pi)
        self.pa, self.pb, self.ps = a[used], b[used], s[used]
        self.where = np.searchsorted(used, pi)
        self.spheres = program.row_sphere[ri]
        self.radius = program.row_radius[ri]
        obstacles = program.row_obstacle[ri]
        # the constraint rows: one per sphere row, or one per (point, obstacle) group;
        # (group_point, group_column) say where each row's multiplier goes between rounds
        self.soft = None if soft is None else positive(soft, "soft", "1/m")
        if self.soft is None:
            self.group = np.arange(self.R)
            self.group_point, self.group_column = np.asarray(pi), np.asarray(ri)
        else:
            keys, self.group = np.unique(
                np.asarray(pi) * program.obstacle_count + obstacles, return_inverse=True
            )
            self.group_point, self.group_column = np.divmod(keys, program.obstacle_count)
        self.G = int(self.group.max()) + 1 if self.R else 0
        self._group_sum = sp.csr_matrix(
            (np.ones(self.R), (self.group, np.arange(self.R))), shape=(self.G, self.R)
        )
        self.group_where = np.zeros(self.G, dtype=int)  # each group's point, in 0 … U−1
        self.group_where[self.group] = self.where
        return obstacles

    def _mapped_functions(self, obstacles: np.ndarray) -> None:
        """The Functions this round evaluates, as :class:`_Buffered`."""
        # mapped over this round's counts (a Map is a new Function: ~1 ms to make,
        # measured), kept on the programme for the next round of the same size
        program = self.program
        fast = program._fast
        self.by_obstacle = []
        for o in np.unique(obstacles):
            sel = np.flatnonzero(obstacles == o)
            value = fast(f"phi{o}", program._distance[o], len(sel))
            hess = fast(f"hphi{o}", program._distance_hess[o], len(sel))
            self.by_obstacle.append((sel, value, hess))
        self._centres_map = fast("centres", program._centres, self.U)
        self._centres_jac_map = fast("centres_jac", program._centres_jac, self.U)
        self._centres_hess_map = fast("centres_hess", program._centres_hess, self.U)
        m = len(self.evaluated)
        if m:
            self._torques = program._fast("torques", program.dynamics.inverse_dynamics, m)
            self._torque_jac = program._fast("torque_jac", program.dynamics.jacobian, m)
            self._torque_hess = program._fast("torque_hess", program._torque_hess_one, m)
        self._goal, self._goal_jac = _Buffered(program._goal), _Buffered(program._goal_jac)
        self._goal_hess = _Buffered(program._goal_hess)

    def _sums(self) -> None:
        """Sums over the rows of each point, and of each (sphere coordinate, point)."""
        S3 = 3 * len(self.program.geometry.spheres)
        self._per_point = sp.csr_matrix(
            (np.ones(self.R), (self.where, np.arange(self.R))), shape=(self.U, self.R)
        )
        self._group_per_point = sp.csr_matrix(
            (np.ones(self.G), (self.group_where, np.arange(self.G))), shape=(self.U, self.G)
        )
        self._per_centre = (
            (3 * self.spheres[:, None] + np.arange(3)) * self.U + self.where[:, None]
        ).ravel()
        self._centre_size = S3 * self.U

    # ------------------------------------------------------------ bounds
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        p, n = self.program, self.n
        vmax = np.tile(p.velocity_limits, n)
        tmax = np.tile(p.torque_limits, len(self.torque_knots))
        rmax = np.tile(p.torque_rate_limits, len(self.rate_knots))
        glo = np.concatenate([p.goal_lower, [p.goal_cos] if p.goal_cos is not None else []])
        ghi = np.concatenate([p.goal_upper, [np.inf] if p.goal_cos is not None else []])
        lbg = np.concatenate([-vmax, -tmax, -rmax, glo, np.full(self.G, p.margin)])
        ubg = np.concatenate([vmax, tmax, rmax, ghi, np.full(self.G, np.inf)])
        return lbg, ubg

    # ------------------------------------------------------------ patterns
    def _jacobian_pattern(self) -> None:
        n, dt, off = self.n, self.program.dt, self.offsets
        j = np.arange(DOF)
        k = np.arange(n)
        # velocities: (q_{k+1} − q_k) / dt, constant
        vr = np.tile(DOF * k[:, None] + j, 2).ravel()
        vc = np.concatenate([DOF * k[:, None] + j, DOF * (k + 1)[:, None] + j], 1).ravel()
        self._v_data = np.tile(np.concatenate([-np.ones(DOF), np.ones(DOF)]) / dt, n)
        # torques: blocks (offset o, evaluated knot e, row i, column j) of ∂τ_e/∂q onto
        # knot clip(e + o); a torque row takes its knot's blocks, a rate row
        # (τ_{k+1} − τ_k) / dt those of knot k+1 and, negated, of knot k
        E, m = self.evaluated, len(self.evaluated)
        shape = (3, m, DOF, DOF)
        entry = np.arange(int(np.prod(shape))).reshape(shape)
        col = np.broadcast_to(
            np.clip(E[None, :] + np.array([-1, 0, 1])[:, None], 0, n)[:, :, None, None] * DOF + j,
            shape,
        )

        def rows_of(count):
            return np.broadcast_to(
                np.arange(count)[None, :, None, None] * DOF + j[None, None, :, None],
                (3, count, DOF, DOF),
            ).ravel()

        self._torque_entries = entry[:, self._pos_t].ravel()
        tr, tc = rows_of(len(self._pos_t)), col[:, self._pos_t].ravel()
        self._rate_entries = np.concatenate(
            [entry[:, self._pos_up].ravel(), entry[:, self._pos_down].ravel()]
        )
        half = len(self._rate_entries) // 2
        self._rate_sign = np.concatenate([np.ones(half), -np.ones(half)]) / dt
        rr = np.tile(rows_of(len(self._pos_up)), 2)
        rc = np.concatenate([col[:, self._pos_up].ravel(), col[:, self._pos_down].ravel()])
        # goal rows: the last knot
        gr = np.repeat(np.arange(self.goal_rows), DOF)
        gc = np.tile(DOF * n + j, self.goal_rows)
        # clearance rows: (1 − s) at knot a, s at knot b of the row's point
        cr = np.repeat(np.arange(self.G), 2 * DOF)
        a, b = self.pa[self.group_where], self.pb[self.group_where]
        cc = np.concatenate([DOF * a[:, None] + j, DOF * b[:, None] + j], 1).ravel()
        rows = np.concatenate([vr, off[1] + tr, off[2] + rr, off[3] + gr, off[4] + cr])
        cols = np.concatenate([vc, tc, rc, gc, cc])
        self.jac_sparsity, self._jac_where, self._jac_nnz = _pattern(rows, cols, (self.ng, self.nx))

    def _hessian_pattern(self) -> None:
        n = self.n
        j = np.arange(DOF)
        entries = []  # (rows, cols) of each group's full blocks
        # the cost 2 DᵀD: diagonal blocks (k, k) and off-diagonal (k, k ± 1), diagonal only
        k = np.arange(n)
        lo, hi = (DOF * k[:, None] + j).ravel(), (DOF * (k + 1)[:, None] + j).ravel()
        entries.append((np.concatenate([lo, hi, lo, hi]), np.concatenate([lo, hi, hi, lo])))
        self._cost_data = np.concatenate([np.full(2 * len(lo), 2.0), np.full(2 * len(lo), -2.0)])
        # torques: the 21 local variables of evaluated knot e onto clip(e − 1), e, clip(e + 1)
        E, m = self.evaluated, len(self.evaluated)
        local = (np.clip(E[:, None] + np.array([-1, 0, 1]), 0, n)[:, :, None] * DOF + j).reshape(
            m, 3 * DOF
        )
        entries.append(
            (
                np.broadcast_to(local[:, :, None], (m, 21, 21)).ravel(),
                np.broadcast_to(local[:, None, :], (m, 21, 21)).ravel(),
            )
        )
        # goal: the last knot
        g = DOF * n + j
        entries.append((np.repeat(g, DOF), np.tile(g, DOF)))
        # clearance points: blocks (a, a), (a, b), (b, a), (b, b)
        a, b = self.pa, self.pb
        ends = np.stack([a, a, b, b]), np.stack([a, b, a, b])  # (4, U)
        r = ends[0][:, :, None, None] * DOF + j[None, None, :, None]
        c = ends[1][:, :, None, None] * DOF + j[None, None, None, :]
        shape = (4, self.U, DOF, DOF)
        entries.append((np.broadcast_to(r, shape).ravel(), np.broadcast_to(c, shape).ravel()))
        s = self.ps
        self._point_weights = np.stack([(1 - s) ** 2, (1 - s) * s, s * (1 - s), s**2])
        rows = np.concatenate([e[0] for e in entries])
        cols = np.concatenate([e[1] for e in entries])
        self._hess_keep = np.flatnonzero(rows <= cols)  # the upper triangle
        self.hess_sparsity, self._hess_where, self._hess_nnz = _pattern(
            rows[self._hess_keep], cols[self._hess_keep], (self.nx, self.nx)
        )

    # ------------------------------------------------------------ evaluations
    def _points(self, Q) -> np.ndarray:
        s = self.ps[:, None]
        return Q[self.pa] * (1 - s) + Q[self.pb] * s

    def _soft_minimum(self, values):
        """Each group's soft minimum (G,) and each row's weight in it (R,)."""
        beta = self.soft
        low = np.full(self.G, np.inf)
        np.minimum.at(low, self.group, values)
        e = np.exp(-beta * (values - low[self.group]))
        total = self._group_sum @ e
        return low - np.log(total) / beta, e / total[self.group]

    def _clearance(self, Q, order: int):
        """The sphere rows' values (R,); with ``order`` ≥ 1 the :class:`_Derivatives`."""
        if order:
            # IPOPT asks for the Jacobian, then the Hessian at the same iterate: one
            # evaluation of the distances' derivatives serves both
            key = Q.tobytes()
            if self._cached is None or self._cached[0] != key:
                self._cached = (key, self._clearance_derivatives(Q))
            return self._cached[1]
        P = self._points(Q)
        (centres,) = self._centres_map(P)  # (S, 3U)
        S = centres.shape[0]
        flat = centres.reshape(S, self.U, 3).transpose(0, 2, 1).reshape(3 * S, self.U)
        values = np.empty(self.R)
        for sel, value_map, _ in self.by_obstacle:
            sph = self.spheres[sel]
            centre = np.stack([flat[3 * sph + c, self.where[sel]] for c in range(3)])
            values[sel] = value_map(centre.T)[0].ravel()
        return values - self.radius

    def _clearance_derivatives(self, Q):
        P = self._points(Q)
        flat, jac = self._centres_jac_map(P)  # (3S, U): sphere s at rows 3s … 3s+2
        values = np.empty(self.R)
        grads = np.empty((self.R, 3))
        hessians = np.empty((self.R, 3, 3))
        for sel, _, hess_map in self.by_obstacle:
            sph = self.spheres[sel]
            centre = np.stack([flat[3 * sph + c, self.where[sel]] for c in range(3)])
            phi, grad, hess = hess_map(centre.T)
            values[sel] = phi.ravel()
            grads[sel] = grad.T
            hessians[sel] = hess.reshape(3, len(sel), 3).transpose(1, 0, 2)
        values -= self.radius
        jac = np.asarray(jac).reshape(-1, self.U, DOF)
        jc = np.stack([jac[3 * self.spheres + c, self.where] for c in range(3)], axis=1)
        row = np.einsum("rc,rcj->rj", grads, jc)  # (R, 7): ∇_q c_r at the row's point
        if self.soft is None:
            return _Derivatives(values, jc, grads, hessians, row, np.ones(self.R), row)
        _, weights = self._soft_minimum(values)
        group_row = self._group_sum @ (weights[:, None] * row)
        return _Derivatives(values, jc, grads, hessians, row, weights, group_row)

    def _group_values(self, values):
        return values if self.soft is None else self._soft_minimum(values)[0]

    def _knot_inputs(self, Q):
        """``q, q̇, q̈`` (central differences) at the evaluated knots, (m, 7) each."""
        qd, qdd = finite_differences(Q, self.program.dt)
        E = self.evaluated
        return Q[E], qd[E], qdd[E]

    def constraints(self, x) -> np.ndarray:
        n, dt = self.n, self.program.dt
        Q = np.asarray(x, dtype=float).reshape(n + 1, DOF)
        if len(self.evaluated):
            tau = self._torques(*self._knot_inputs(Q))[0].T  # (m, 7)
        else:
            tau = np.zeros((0, DOF))
        values = self._group_values(self._clearance(Q, 0))
        return np.concatenate(
            [
                (np.diff(Q, axis=0) / dt).ravel(),
                tau[self._pos_t].ravel(),
                ((tau[self._pos_up] - tau[self._pos_down]) / dt).ravel(),
                self._goal(Q[-1])[0].ravel(),
                values,
            ]
        )

    def jacobian(self, x) -> np.ndarray:
        """The nonzeros of ``∂g/∂x`` in :attr:`jac_sparsity`'s order."""
        n, dt = self.n, self.program.dt
        Q = np.asarray(x, dtype=float).reshape(n + 1, DOF)
        m = len(self.evaluated)
        if m:
            dq, dqd, dqdd = (
                d.reshape(DOF, m, DOF).transpose(1, 0, 2)
                for d in self._torque_jac(*self._knot_inputs(Q))
            )
            blocks = np.stack(
                [
                    -dqd / (2 * dt) + dqdd / dt**2,
                    dq - 2 * dqdd / dt**2,
                    dqd / (2 * dt) + dqdd / dt**2,
                ]
            ).ravel()
        else:
            blocks = np.zeros(0)
        _, Jg = self._goal_jac(Q[-1])
        row = self._clearance(Q, 1).group_row  # (G, 7)
        s = self.ps[self.group_where][:, None]
        data = np.concatenate(
            [
                self._v_data,
                blocks[self._torque_entries],
                blocks[self._rate_entries] * self._rate_sign,
                np.asarray(Jg).ravel(),
                np.concatenate([(1 - s) * row, s * row], axis=1).ravel(),
            ]
        )
        return np.bincount(self._jac_where, weights=data, minlength=self._jac_nnz)

    def hessian(self, x, lam_f: float, lam_g) -> np.ndarray:
        """The nonzeros of the upper triangle of ``∇²(λ_f f + λ_gᵀ g)`` (class docstring)."""
        n, dt, off = self.n, self.program.dt, self.offsets
        Q = np.asarray(x, dtype=float).reshape(n + 1, DOF)
        lam = np.asarray(lam_g, dtype=float).ravel()
        E, m = self.evaluated, len(self.evaluated)
        lam_rate = lam[off[2] : off[3]].reshape(-1, DOF) / dt
        mu = np.zeros((m, DOF))
        np.add.at(mu, self._pos_t, lam[off[1] : off[2]].reshape(-1, DOF))
        np.add.at(mu, self._pos_up, lam_rate)
        np.add.at(mu, self._pos_down, -lam_rate)
        if m:
            padded = np.vstack([Q[:1], Q, Q[-1:]])
            q3 = np.hstack([padded[E], padded[E + 1], padded[E + 2]])  # (m, 21)
            torque = self._torque_hess(q3, mu)[0].reshape(21, m, 21).transpose(1, 0, 2)
        else:
            torque = np.zeros(0)
        goal = self._goal_hess(Q[-1], lam[off[3] : off[4]])[0]
        # clearance: Σ_r λ_r ∇²φ_r pulled back through the centre Jacobians, per point,
        # with λ_r = λ_g w_r for a group's soft minimum (class docstring)
        d = self._clearance(Q, 2)
        lam_g = lam[off[4] :]
        lam_c = lam_g[self.group] * d.weights
        jc, grads, hessians = d.centre_jacobians, d.gradients, d.hessians
        pulled = jc.transpose(0, 2, 1) @ (lam_c[:, None, None] * hessians) @ jc  # (R, 7, 7)
        blocks = (self._per_point @ pulled.reshape(self.R, -1)).reshape(self.U, DOF, DOF)
        if self.soft is not None:
            # − β λ_g (Σ_r w_r ∇c_r ∇c_rᵀ − ∇h ∇hᵀ)
            spread = self._per_point @ (
                lam_c[:, None] * (d.row[:, :, None] * d.row[:, None, :]).reshape(self.R, -1)
            ) - self._group_per_point @ (
                lam_g[:, None]
                * (d.group_row[:, :, None] * d.group_row[:, None, :]).reshape(self.G, -1)
            )
            blocks -= self.soft * spread.reshape(self.U, DOF, DOF)
        G = np.bincount(
            self._per_centre,
            weights=(lam_c[:, None] * grads).ravel(),
            minlength=self._centre_size,
        ).reshape(-1, self.U)
        P = self._points(Q)
        second = self._centres_hess_map(P, G.T)[0].reshape(DOF, self.U, DOF)
        blocks += second.transpose(1, 0, 2)
        point = (self._point_weights[:, :, None, None] * blocks[None]).ravel()
        data = np.concatenate([float(lam_f) * self._cost_data, torque.ravel(), goal.ravel(), point])
        return np.bincount(
            self._hess_where, weights=data[self._hess_keep], minlength=self._hess_nnz
        )
