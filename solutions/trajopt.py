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
:class:`labkit.trajopt.PlanarProblem` with CasADi's ``Opti`` and IPOPT.

Arrays of joint values have one column per joint: ``q0`` (dof,), coefficients
(order + 1, dof) lowest power first, so ``q(t) = Σ_i a[i] t^i``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from labkit.robots import FrankaArm
from labkit.trajopt import CartesianLine, PiecewisePolynomial, PlanarProblem, Polynomial
from labkit.trajopt.cartesian import line_targets, pose_error

__all__ = [
    "cubic_coefficients",
    "quintic_coefficients",
    "via_point_trajectory",
    "minimum_duration",
    "cartesian_line",
    "optimise_planar_path",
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
    discs and with a step bound.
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
