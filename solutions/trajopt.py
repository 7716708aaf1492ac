"""Trajectory planning and optimisation: polynomials, time scaling, Cartesian lines, and a
first optimisation problem.

Trajectory *planning* chooses a representation and a time profile:

- ``cubic_coefficients`` and ``quintic_coefficients`` solve for the polynomial that meets
  position, velocity (and acceleration) conditions at both ends of a segment; the library's
  :class:`labkit.trajopt.Polynomial` evaluates it (position, velocity, acceleration, jerk);
- ``via_point_trajectory`` strings cubic segments through via points;
- ``minimum_duration`` scales time so that a rest-to-rest profile respects velocity and
  acceleration limits;
- ``cartesian_line`` moves the hand along a straight line with inverse kinematics at every
  point, and says when it cannot.

Trajectory *optimisation* writes the motion as the solution of a programme:
``optimise_planar_path`` solves the worked 2-D example of
:class:`labkit.trajopt.PlanarProblem` with CasADi's ``Opti`` and IPOPT. On the Franka
(:class:`labkit.trajopt.TrajectoryProblem`, knots ``Q`` (N+1, 7)):

- ``scp``: sequential convex programming in the manner of TrajOpt on the library's
  transcription (:class:`labkit.trajopt.TrajectoryProgram`: its ℓ1 merit and its convex
  subproblem, solved by a QP solver), with a trust region and a growing penalty;
- ``smoothness_matrix`` and ``chomp``: CHOMP's finite-difference metric ``A`` and its
  covariant gradient descent on the sphere model's obstacle cost
  (:class:`labkit.trajopt.ObstacleCost`);
- ``acceleration_matrix`` and ``stomp``: STOMP's ``R`` of the accelerations, whose inverse is
  the covariance of its noisy rollouts, and its probability-weighted update.

Arrays of joint values have one column per joint: ``q0`` (dof,), coefficients
(order + 1, dof) lowest power first, so ``q(t) = Σ_i a[i] t^i``.

No function changes the arrays it is given (graded: the grader compares every array argument
with its own copy after the call); work on copies and return new arrays.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from labkit.robots import FrankaArm
from labkit.trajopt import (
    CartesianLine,
    ObstacleCost,
    PiecewisePolynomial,
    PlanarProblem,
    Polynomial,
    ScpResult,
    TrajectoryProblem,
    TrajectoryProgram,
    smoothness,
)
from labkit.trajopt.cartesian import line_targets, pose_error

__all__ = [
    "cubic_coefficients",
    "quintic_coefficients",
    "via_point_trajectory",
    "minimum_duration",
    "cartesian_line",
    "optimise_planar_path",
    "scp",
    "smoothness_matrix",
    "acceleration_matrix",
    "chomp",
    "stomp",
]


def _vector(value, name: str) -> np.ndarray:
    array = np.atleast_1d(np.asarray(value, dtype=float))
    if array.ndim != 1 or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be a finite number or vector, got {value!r}")
    return array


# ------------------------------------------------------------ polynomials
def cubic_coefficients(q0, qf, v0, vf, duration: float) -> np.ndarray:
    """The cubic ``q(t) = a0 + a1 t + a2 t² + a3 t³`` with ``q(0) = q0``, ``q(T) = qf``,
    ``q̇(0) = v0``, ``q̇(T) = vf`` (T = ``duration``), per joint.

    Returns the coefficients (4, dof), lowest power first. Four conditions fix the four
    coefficients: ``a0 = q0`` and ``a1 = v0`` come from t = 0, and the two conditions at
    t = T are a linear system in ``a2, a3``.

    Graded: the four boundary conditions for random data, one joint and seven.
    """
    # BEGIN SOLUTION hint: a0 and a1 come from t = 0; solve the 2x2 system of q(T) and q̇(T) for a2, a3
    q0, qf, v0, vf = (_vector(v, n) for v, n in ((q0, "q0"), (qf, "qf"), (v0, "v0"), (vf, "vf")))
    T = float(duration)
    if not T > 0:
        raise ValueError(f"duration must be positive, got {duration!r}")
    a2 = (3 * (qf - q0) - (2 * v0 + vf) * T) / T**2
    a3 = (-2 * (qf - q0) + (v0 + vf) * T) / T**3
    return np.vstack(np.broadcast_arrays(q0, v0, a2, a3))
    # END SOLUTION


def quintic_coefficients(q0, qf, v0, vf, a0, af, duration: float) -> np.ndarray:
    """The quintic ``q(t) = Σ_{i=0}^{5} a_i t^i`` with position, velocity and acceleration
    given at both ends (``q0, v0, a0`` at t = 0; ``qf, vf, af`` at t = T), per joint.

    Returns the coefficients (6, dof), lowest power first. The conditions at t = 0 give
    ``a_0 = q0``, ``a_1 = v0``, ``a_2 = a0 / 2``; those at t = T are a 3×3 linear system in
    ``a_3, a_4, a_5``. Six conditions make the acceleration continuous where segments meet,
    and rest-to-rest motions start and stop without a jump in acceleration (finite jerk).

    Graded: the six boundary conditions for random data; a rest-to-rest quintic is symmetric.
    """
    # BEGIN SOLUTION hint: the conditions at t = T are linear in a3, a4, a5: build the 3x3 matrix of t^i and its derivatives at T
    names = ("q0", "qf", "v0", "vf", "a0", "af")
    q0, qf, v0, vf, a0, af = (
        _vector(v, n) for v, n in zip((q0, qf, v0, vf, a0, af), names, strict=True)
    )
    T = float(duration)
    if not T > 0:
        raise ValueError(f"duration must be positive, got {duration!r}")
    q0, qf, v0, vf, a0, af = np.broadcast_arrays(q0, qf, v0, vf, a0, af)
    low = np.vstack([q0, v0, a0 / 2])
    # what the low terms leave at t = T, for position, velocity and acceleration
    rest = np.vstack(
        [
            qf - (q0 + v0 * T + a0 / 2 * T**2),
            vf - (v0 + a0 * T),
            af - a0,
        ]
    )
    system = np.array(
        [
            [T**3, T**4, T**5],
            [3 * T**2, 4 * T**3, 5 * T**4],
            [6 * T, 12 * T**2, 20 * T**3],
        ]
    )
    return np.vstack([low, np.linalg.solve(system, rest)])
    # END SOLUTION


def via_point_trajectory(points, times) -> PiecewisePolynomial:
    """Cubic segments through via points ``points`` (M, dof) at ``times`` (M,), at rest at
    the first and the last point.

    The velocity at an interior via point is the heuristic of Craig (*Introduction to
    Robotics*, 7.3): with the slopes ``d_k = (p_{k+1} − p_k) / (t_{k+1} − t_k)`` of the
    neighbouring segments, the average ``(d_{k−1} + d_k) / 2`` where the two have the same
    sign, else 0 (the joint turns round there), per joint. Each segment is then the cubic of
    :func:`cubic_coefficients` between its two via points and their velocities, so position
    and velocity are continuous everywhere.

    Graded: passes through every via point at its time, continuous velocity, the heuristic's
    velocities, at rest at both ends; ``cubic_coefficients`` is checked first.
    """
    # BEGIN SOLUTION hint: velocities first (zero at both ends, the heuristic inside), then one cubic_coefficients call per segment
    p = np.asarray(points, dtype=float)
    t = np.asarray(times, dtype=float)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or len(p) < 2 or t.shape != (len(p),):
        raise ValueError(
            f"points must be (M, dof) with M >= 2 and times (M,), got shapes {np.shape(points)} "
            f"and {np.shape(times)}"
        )
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise ValueError(f"times must increase strictly and everything be finite, got {t}")
    slopes = np.diff(p, axis=0) / np.diff(t)[:, None]
    velocities = np.zeros_like(p)
    same = np.sign(slopes[:-1]) == np.sign(slopes[1:])
    velocities[1:-1] = np.where(same, (slopes[:-1] + slopes[1:]) / 2, 0.0)
    segments = []
    for k in range(len(p) - 1):
        duration = t[k + 1] - t[k]
        a = cubic_coefficients(p[k], p[k + 1], velocities[k], velocities[k + 1], duration)
        segments.append(Polynomial(a, duration))
    return PiecewisePolynomial(tuple(segments))
    # END SOLUTION


# ------------------------------------------------------------ time scaling
def minimum_duration(q0, qf, velocity_limits, acceleration_limits, profile: str = "quintic"):
    """The shortest duration T for which the rest-to-rest ``profile`` ("cubic" or "quintic",
    zero velocity and acceleration at both ends for the quintic, zero velocity for the cubic)
    from ``q0`` to ``qf`` keeps every joint within ``|q̇_j| ≤ velocity_limits[j]`` and
    ``|q̈_j| ≤ acceleration_limits[j]``.

    A rest-to-rest profile over distance ``D`` scales with time: ``q̇`` peaks at ``c_v D / T``
    and ``q̈`` at ``c_a D / T²`` (constants of the profile: cubic ``c_v = 3/2``, ``c_a = 6``;
    quintic ``c_v = 15/8``, ``c_a = 10√3/3``). Each joint needs
    ``T ≥ max(c_v D_j / v_j, √(c_a D_j / a_j))``; all joints share one T (they start and stop
    together), the largest.

    Graded: the profile with the returned T respects every limit, and 1 % less time breaks
    one (the duration is the minimum); an unknown profile is a ValueError that lists the
    valid ones.
    """
    # BEGIN SOLUTION hint: find the peak velocity and acceleration of the profile as multiples of D/T and D/T², then solve each for T
    constants = {"cubic": (1.5, 6.0), "quintic": (15.0 / 8.0, 10.0 * np.sqrt(3.0) / 3.0)}
    if profile not in constants:
        raise ValueError(f"unknown profile {profile!r}; valid profiles: cubic, quintic")
    c_v, c_a = constants[profile]
    distance = np.abs(_vector(qf, "qf") - _vector(q0, "q0"))
    v = _vector(velocity_limits, "velocity_limits")
    a = _vector(acceleration_limits, "acceleration_limits")
    if np.any(v <= 0) or np.any(a <= 0):
        raise ValueError("velocity and acceleration limits must be positive")
    return float(np.max(np.maximum(c_v * distance / v, np.sqrt(c_a * distance / a))))
    # END SOLUTION


# ------------------------------------------------------------ Cartesian line
def cartesian_line(
    arm: FrankaArm,
    q_start,
    x_goal,
    steps: int = 50,
    tolerance: float = 1e-3,
    iterations: int = 50,
    damping: float = 0.05,
) -> CartesianLine:
    """Move the hand (``ee`` site) along the straight line from where it is at ``q_start`` to
    ``x_goal``, at the start's orientation, with inverse kinematics at ``steps + 1`` points.

    For each target ``x_k`` (``labkit.trajopt.cartesian.line_targets``), start from the
    previous solution and take damped least-squares steps
    ``q ← clip(q + Jᵀ(J Jᵀ + λ² I)⁻¹ e, lower, upper)`` with the 6-D pose error
    ``e = labkit.trajopt.cartesian.pose_error(arm, q, x_k, R_0)`` and ``J = arm.jacobian(q)``,
    until ``‖e‖ ≤ tolerance`` (position in m and rotation in rad together) or
    ``iterations`` steps. If a target is not reached, stop there: return the
    configurations found so far with ``complete=False`` and a reason that names the target
    and the error left (the line left the workspace, or met a joint limit or a singularity).

    Graded: every returned configuration within the tolerance of its target and
    orientation, within the joint limits, consecutive ones close; a line that leaves the
    workspace stops with ``complete=False`` and a reason, on the line up to there.
    """
    # BEGIN SOLUTION hint: warm-start each target from the last solution; give up at the first target the steps cannot reach
    q = arm.check_q(q_start, "q_start").copy()
    x0, r0 = arm.fk(q)
    targets = line_targets(x0, x_goal, steps)
    found = []
    for k, target in enumerate(targets):
        for _ in range(iterations + 1):
            error = pose_error(arm, q, target, r0)
            if np.linalg.norm(error) <= tolerance:
                break
            jac = arm.jacobian(q)
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(6), error)
            q = np.clip(q + step, arm.lower, arm.upper)  # within the joint limits
        else:
            reason = (
                f"target {k} of {steps} ({np.round(target, 3).tolist()}) not reached: pose error "
                f"{np.linalg.norm(error):.3g} after {iterations} steps"
            )
            return CartesianLine(targets, np.array(found).reshape(-1, 7), False, reason)
        found.append(q.copy())
    return CartesianLine(targets, np.array(found), True)
    # END SOLUTION


# ------------------------------------------------------------ optimisation
def optimise_planar_path(problem: PlanarProblem, initial) -> np.ndarray:
    """Solve the 2-D problem of :class:`labkit.trajopt.PlanarProblem` with CasADi's ``Opti``
    and IPOPT, starting from ``initial`` (N + 1, 2); return the optimal points (N + 1, 2).

    Decision variables ``P`` (N + 1, 2); cost ``Σ_n ‖P_n − P_{n−1}‖²``; constraints
    ``P_0 = start``, ``P_N = goal``, ``‖P_n − c_j‖² ≥ (r_j + δ)²`` for every point and disc
    (squared: the same set, and smooth where ``P_n = c_j``), and, when ``problem.max_step``
    is set, ``‖P_n − P_{n−1}‖² ≤ s²``. Set the initial value of ``P`` to ``initial``: the
    problem is not convex, and the optimum IPOPT reaches depends on it.

    Graded: the constraints hold (1e-6) and the cost is within 1 % of the grader's own
    IPOPT solution from the same initial guess, for a guess on either side, with several
    discs and with a step bound (one problem where the bound binds: its optimum without the
    bound takes longer steps).
    """
    # BEGIN SOLUTION hint: opti.variable(N + 1, 2), opti.subject_to for each constraint, opti.set_initial, opti.solver("ipopt")
    guess = np.asarray(initial, dtype=float)
    n = problem.knots
    if guess.shape != (n + 1, 2):
        raise ValueError(f"initial must be an array ({n + 1}, 2), got shape {guess.shape}")
    opti = ca.Opti()
    P = opti.variable(n + 1, 2)
    steps = P[1:, :] - P[:-1, :]
    opti.minimize(ca.sumsqr(steps))
    opti.subject_to(P[0, :].T == problem.start)
    opti.subject_to(P[n, :].T == problem.goal)
    for disc in problem.discs:
        offset = P - ca.repmat(ca.DM(disc.centre).T, n + 1, 1)
        opti.subject_to(ca.sum2(offset**2) >= (disc.radius + problem.safety) ** 2)
    if problem.max_step is not None:
        opti.subject_to(ca.sum2(steps**2) <= problem.max_step**2)
    opti.set_initial(P, guess)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    return np.array(opti.solve().value(P)).reshape(n + 1, 2)
    # END SOLUTION


# ------------------------------------------------------------ SCP (TrajOpt)
def scp(
    program: TrajectoryProgram,
    initial,
    penalty: float = 10.0,
    radius: float = 0.1,
    max_penalty: float = 1e4,
    ratio: float = 0.1,
    min_radius: float = 1e-4,
    tolerance: float = 1e-3,
    max_qps: int = 200,
) -> ScpResult:
    """Sequential convex programming (Schulman et al. 2014, Algorithm 1) on ``program``.

    The merit of knots ``Q`` at penalty ``μ`` is ``program.merit(Q, μ)`` = the cost plus
    ``μ`` times the ℓ1 sum of every constraint's violation. ``program.convex_step(Q, r, μ)``
    solves the convex model at ``Q`` (the constraints linearised, the cost exact, the
    trust region ``|Q' − Q|∞ ≤ r``) and returns its minimiser ``.positions`` and the
    model's merit there, ``.predicted_merit``.

    Inner loop, at a fixed ``μ``: the predicted improvement is ``merit(Q) −
    predicted_merit``, the actual one ``merit(Q) − merit(Q')``. Accept ``Q'`` when
    ``actual / predicted > ratio`` and grow the radius (×1.5, at most 1 rad); otherwise
    shrink it (×0.5). Stop when the predicted improvement is below ``tolerance`` of the
    merit, or the radius below ``min_radius``. Outer loop: while ``program.violation(Q)``
    is not (near) zero, multiply ``μ`` by 10, up to ``max_penalty``. At most ``max_qps``
    convex steps in all. The start knot is ``program.problem.start``.

    Returns :class:`labkit.trajopt.ScpResult`: ``positions`` and ``accepted``, the
    ``(positions, penalty)`` of the initial guess and of every accepted iterate with the
    penalty it was accepted at, and ``qps``, the convex steps solved.

    Graded: from warm starts, the grader recomputes the merit of every accepted step at its
    penalty (it must not rise, and the penalties never fall) and re-checks the result; from a
    small initial penalty the result is feasible only if μ grows.
    """
    # BEGIN SOLUTION hint: compare the actual merit decrease to the one the convex model predicted; a poor ratio means the linearisation is not trusted that far
    Q = np.array(initial, dtype=float)
    Q[0] = program.problem.start
    mu = float(penalty)
    accepted = [(Q.copy(), mu)]
    qps = 0
    while True:
        current = program.merit(Q, mu)
        while qps < max_qps:
            step = program.convex_step(Q, radius, mu)
            qps += 1
            predicted = current - step.predicted_merit
            if predicted < tolerance * abs(current):
                break  # the model sees no improvement left at this penalty
            trial = program.merit(step.positions, mu)
            if (current - trial) / predicted > ratio:
                Q, current = step.positions, trial
                accepted.append((Q.copy(), mu))
                radius = min(radius * 1.5, 1.0)
            else:
                radius *= 0.5
                if radius < min_radius:
                    break
        if program.violation(Q) < 1e-9 or mu >= max_penalty or qps >= max_qps:
            break
        mu *= 10
        radius = max(radius, 0.05)
    return ScpResult(positions=Q, accepted=accepted, qps=qps)
    # END SOLUTION


# ------------------------------------------------------------ CHOMP and STOMP
def _intervals(n) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
        raise ValueError(f"n must be a whole number of intervals >= 2, got {n!r}")
    return int(n)


def smoothness_matrix(n: int) -> np.ndarray:
    """CHOMP's metric ``A = KᵀK`` (n−1, n−1) for ``n`` intervals with both ends fixed.

    ``K`` (n, n−1) maps the interior knots ``ξ = (q_1 … q_{n−1})`` of one joint to the
    differences ``q_{k+1} − q_k`` (k = 0 … n−1), less the fixed ends' part ``e`` (``−q_0``
    in the first row, ``q_n`` in the last): ``Δq = Kξ + e``. So ``½ ‖Kξ + e‖² = ½ ξᵀAξ +
    ξᵀb + const`` with ``b = Kᵀe``, and ``A`` is symmetric positive definite.

    Why a matrix: ``A⁻¹`` is the metric of CHOMP's covariant step; it spreads a gradient at
    one knot smoothly over the whole trajectory, the ends fixed.

    Graded: equal (1e-12) to the grader's own ``KᵀK`` for several ``n``.
    """
    # BEGIN SOLUTION hint: write K (n, n−1) with +1 where knot k+1 enters difference k and −1 where knot k does; A = K.T @ K
    n = _intervals(n)
    k = np.zeros((n, n - 1))
    k[np.arange(n - 1), np.arange(n - 1)] = 1.0
    k[np.arange(1, n), np.arange(n - 1)] = -1.0
    return k.T @ k
    # END SOLUTION


def acceleration_matrix(n: int) -> np.ndarray:
    """STOMP's ``R = AᵀA`` (n−1, n−1) of the accelerations of ``n`` intervals, ends fixed.

    ``A`` (n+1, n−1) maps the interior knots to the second differences
    ``q_{k+1} − 2q_k + q_{k−1}`` at every knot ``k = 0 … n``, on the knots padded with the
    arm at rest (``q_{−1} = q_0``, ``q_{n+1} = q_n``: row 0 is ``q_1 − q_0``, row n is
    ``q_{n−1} − q_n``), less the fixed ends' part. ``½ θᵀRθ`` is the acceleration cost of
    the interior up to terms in the ends; ``R⁻¹`` is the covariance of STOMP's noise (smooth,
    zero at both ends) and, scaled, its smoothing matrix ``M``.

    Graded: equal (1e-12) to the grader's own for several ``n``.
    """
    # BEGIN SOLUTION hint: row k of A holds the coefficients (1, −2, 1) of knots k−1, k, k+1 that are interior; the padding leaves a single 1 in rows 0 and n
    n = _intervals(n)
    a = np.zeros((n + 1, n - 1))
    columns = np.arange(n - 1)  # column j is knot j + 1
    a[columns + 2, columns] += 1.0
    a[columns + 1, columns] += -2.0
    a[columns, columns] += 1.0
    return a.T @ a
    # END SOLUTION


def chomp(
    problem: TrajectoryProblem,
    initial,
    iterations: int = 60,
    obstacle_weight: float = 0.1,
    eta: float = 1.0,
    costs: ObstacleCost | None = None,
) -> np.ndarray:
    """CHOMP (Zucker et al. 2013): covariant gradient descent on the interior knots.

    The objective is ``U(Q) = ½ Σ ‖q_{k+1} − q_k‖² + λ F_obs(Q)`` (``λ`` =
    ``obstacle_weight``; ``F_obs`` is ``costs``, an :class:`labkit.trajopt.ObstacleCost`, by
    default ``ObstacleCost(problem)``: ``costs.evaluate(Q)`` gives its ``total`` and
    ``gradient`` (N+1, 7)). With the interior knots ``ξ`` (N−1, 7) and ``A`` =
    :func:`smoothness_matrix`, ``∇U = Aξ + b + λ ∇F_obs``, and each iteration steps in the
    metric ``A``:

        ξ ← ξ − η⁻¹ A⁻¹ ∇U

    (``η`` = ``eta``; with ``η = 1`` and no obstacle term one step lands on the smoothest
    trajectory, the minimum ``−A⁻¹b`` of the quadratic), the start and end knots fixed
    (those of ``initial``), the knots clipped to the joint limits. If a step raises ``U``,
    halve the step size and try again (up to 10 times), so the objective never increases.

    Returns the iterates (iterations + 1, N+1, 7), the first ``initial``.

    Graded: from straight lines, the grader's own ``U`` of every iterate never increases
    and falls by at least half, the ends stay fixed, and the last iterate passes the
    grader's re-check; one step without obstacles lands on the smoothest trajectory.
    """
    # BEGIN SOLUTION hint: b has −q_0 in its first row and −q_N in its last; solve with A (np.linalg.solve) rather than stepping along the plain gradient
    knots = problem.check_positions(initial, "initial").copy()
    costs = ObstacleCost(problem) if costs is None else costs
    metric = smoothness_matrix(problem.knots)
    ends = np.zeros((problem.knots - 1, 7))
    ends[0], ends[-1] = -knots[0], -knots[-1]  # b = Kᵀe

    def objective(q):
        terms = costs.evaluate(q)
        return smoothness(q, order=1) + obstacle_weight * terms.total, terms.gradient

    rate = 1.0 / eta
    value, obstacle_gradient = objective(knots)
    iterates = [knots.copy()]
    for _ in range(iterations):
        gradient = metric @ knots[1:-1] + ends + obstacle_weight * obstacle_gradient[1:-1]
        direction = np.linalg.solve(metric, gradient)
        for _halving in range(10):
            trial = knots.copy()
            trial[1:-1] = np.clip(knots[1:-1] - rate * direction, problem.lower, problem.upper)
            trial_value, trial_gradient = objective(trial)
            if trial_value <= value:
                knots, value, obstacle_gradient = trial, trial_value, trial_gradient
                break
            rate /= 2
        iterates.append(knots.copy())
    return np.array(iterates)
    # END SOLUTION


def stomp(
    problem: TrajectoryProblem,
    initial,
    rng: np.random.Generator,
    iterations: int = 40,
    rollouts: int = 10,
    noise: float = 0.2,
    sensitivity: float = 10.0,
    control_weight: float = 1.0,
    costs: ObstacleCost | None = None,
) -> np.ndarray:
    """STOMP (Kalakrishnan et al. 2011): stochastic trajectory optimisation, no gradients.

    ``θ`` are the interior knots (N−1, 7); ``R`` = :func:`acceleration_matrix`. Each
    iteration:

    1. ``K`` = ``rollouts`` noisy trajectories ``θ + ε_k``, ``ε_k ~ N(0, σ² R⁻¹)`` for each
       joint (``R⁻¹`` scaled to a largest variance of 1, ``σ`` = ``noise`` rad), drawn from
       ``rng`` alone, clipped to the joint limits;
    2. the cost of rollout ``k`` at knot ``i``, ``S_{k,i}`` = its obstacle cost there
       (``costs.evaluate_many(trials)``: each ``per_knot``) plus ``control_weight`` times
       half its squared acceleration there (the knots padded with the arm at rest);
    3. the probabilities ``P_{k,i} ∝ exp(−h (S_{k,i} − min_k S_{k,i}) / (max_k S_{k,i} −
       min_k S_{k,i}))``, normalised over the rollouts (``h`` = ``sensitivity``);
    4. ``δθ_i = Σ_k P_{k,i} ε_{k,i}``, smoothed by ``M`` (``R⁻¹`` with each column scaled so
       its largest entry is ``1/N``): ``θ ← θ + M δθ``, unless that raises the objective
       ``F_obs + control_weight · ½ Σ ‖q̈‖²`` (then the iterate repeats).

    Returns the iterates (iterations + 1, N+1, 7), the first ``initial``.

    Graded: with fixed seeds the grader's objective of the iterates never increases and
    falls, the result is smooth and passes the grader's re-check, the same seed gives the
    same iterates and another seed other ones (only ``rng`` may be used); each iterate is the
    grader's own update (steps 2–4) from the rollouts your stomp evaluated (the grader's
    ``costs`` records them).
    """
    # BEGIN SOLUTION hint: draw ε as (Cholesky factor of the scaled R⁻¹) @ rng.standard_normal; weights per knot across the rollouts; smooth the update with M before adding it
    knots = problem.check_positions(initial, "initial").copy()
    costs = ObstacleCost(problem) if costs is None else costs

    def objective(q):
        return control_weight * smoothness(q, order=2) + costs.value(q)

    n = problem.knots
    covariance = np.linalg.inv(acceleration_matrix(n))
    factor = np.linalg.cholesky(covariance / covariance.diagonal().max())
    smoothing = covariance / (n * covariance.max(axis=0, keepdims=True))
    iterates = [knots.copy()]
    value = objective(knots)
    for _ in range(iterations):
        eps = noise * np.einsum("ij,kjd->kid", factor, rng.standard_normal((rollouts, n - 1, 7)))
        trials = np.repeat(knots[None], rollouts, axis=0)
        trials[:, 1:-1] = np.clip(trials[:, 1:-1] + eps, problem.lower, problem.upper)
        eps = trials[:, 1:-1] - knots[1:-1]
        padded = np.concatenate([trials[:, :1], trials, trials[:, -1:]], axis=1)
        accelerations = np.diff(padded, n=2, axis=1)  # (K, N+1, 7)
        per_knot = np.array([terms.per_knot for terms in costs.evaluate_many(trials)])
        per_knot = per_knot + control_weight * 0.5 * np.sum(accelerations**2, axis=2)
        per_knot = per_knot[:, 1:-1]
        low, high = per_knot.min(axis=0), per_knot.max(axis=0)
        spread = np.where(high - low > 1e-12, high - low, 1.0)
        weights = np.exp(-sensitivity * (per_knot - low) / spread)
        weights /= weights.sum(axis=0)
        update = np.einsum("ki,kid->id", weights, eps)
        trial = knots.copy()
        trial[1:-1] = np.clip(knots[1:-1] + smoothing @ update, problem.lower, problem.upper)
        trial_value = objective(trial)
        if trial_value <= value:
            knots, value = trial, trial_value
        iterates.append(knots.copy())
    return np.array(iterates)
    # END SOLUTION
