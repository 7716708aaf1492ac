"""Artificial potential fields: potentials, forces and reactive controllers for the Franka.

A potential field steers a robot down ``U(q) = U_att(q) + U_rep(q)`` with the
force ``F(q) = -∇U(q)``: the goal attracts, obstacles repel.

Potentials and forces (any dimension, 2-D points or 3-D end-effector positions):

1. :func:`attractive_potential`, :func:`attractive_force` — quadratic near the
   goal, conic (linear in the distance) beyond ``threshold``;
2. :func:`repulsive_potential`, :func:`repulsive_force` — ``½ k (1/D - 1/Q*)²``
   within the influence distance ``Q*`` of an obstacle, zero beyond;
3. :func:`field_2d`, :func:`descend_2d` — the total force in a 2-D world and
   gradient descent along it;
4. :func:`project_onto_constraints` — a field made admissible for a
   non-holonomic robot, ``A(q) q̇ = 0``;
5. :func:`joint_limit_force`, :func:`point_forces_to_torques`,
   :func:`predicted_distance`, :func:`time_to_collision`.

Controllers of the Franka, called once per 1 ms control period with the
current state; each returns a (7,) joint command and nothing else:

6. :func:`velocity_controller` (joint velocities) and :func:`torque_controller`
   (joint torques, with gravity compensation and damping) — the end effector
   attracted to a goal and repelled from point obstacles;
7. :func:`box_controller` — the end effector kept inside a box;
8. :func:`whole_body_controller` — every link capsule repelled from the
   obstacles' MuJoCo geometry, each through its own Jacobian;
9. :func:`moving_obstacle_controller` — the same with an obstacle that moves,
   using its velocity.

The architecture — a global planner's path followed by the reactive layer:

10. :func:`path_attractor` — a moving attractor that runs ahead of the robot
    along a planned path;
11. :func:`planned_controller` — the pull towards it in joint space, plus the
    reactive part of :func:`moving_obstacle_controller`.

Conventions: ``q`` holds the 7 joint angles (rad); positions are in metres in
the world frame; a gain ``k`` multiplies a potential; distances ``D`` are
signed (negative inside an obstacle). ``arm`` is a :class:`labkit.FrankaArm`
of your own: you may call its queries (``fk``, ``jacobian``,
``point_jacobian``, ``gravity_torques``, ``distances``) and
``labkit.reactive.closest_points``, and move its mocap obstacle, but all a
controller hands back is its return value.
"""

from __future__ import annotations

import numpy as np

from labkit import reactive

__all__ = [
    "MIN_DISTANCE",
    "attractive_force",
    "attractive_potential",
    "box_controller",
    "descend_2d",
    "field_2d",
    "joint_limit_force",
    "moving_obstacle_controller",
    "path_attractor",
    "planned_controller",
    "point_forces_to_torques",
    "predicted_distance",
    "project_onto_constraints",
    "repulsive_force",
    "repulsive_potential",
    "time_to_collision",
    "torque_controller",
    "unicycle_constraint",
    "velocity_controller",
    "whole_body_controller",
]

#: distances below this (contact, penetration) are raised to it: the repulsion stays finite
MIN_DISTANCE = 1e-3


# ------------------------------------------------------------ potentials
def attractive_potential(q, q_goal, gain: float, threshold: float = np.inf) -> float:
    r"""The attractive potential of ``q`` towards ``q_goal``.

    Graded: its value in the quadratic and the conic zone, in 2-D and 3-D.

    With :math:`d = \lVert q - q_g \rVert` and the switch distance
    :math:`d^*` (``threshold``):

    .. math::

        U_{att}(q) = \begin{cases}
            \tfrac12 k\, d^2 & d \le d^* \quad\text{(quadratic)}\\
            k\, d^*\, d - \tfrac12 k\, {d^*}^2 & d > d^* \quad\text{(conic)}
        \end{cases}

    The conic part grows linearly, so the force it makes stays bounded far
    from the goal; the two parts meet with the same value and slope at
    :math:`d = d^*`. ``threshold=inf`` gives the purely quadratic potential.

    Args:
        q, q_goal: points of the same dimension (n,).
        gain: :math:`k > 0`.
        threshold: :math:`d^* > 0`.

    Returns:
        :math:`U_{att}(q)` (a float).
    """
    q, q_goal = np.asarray(q, dtype=float), np.asarray(q_goal, dtype=float)
    # BEGIN SOLUTION hint: the distance to the goal decides which of the two parts applies
    d = float(np.linalg.norm(q - q_goal))
    if d <= threshold:
        return 0.5 * gain * d**2
    return gain * threshold * d - 0.5 * gain * threshold**2
    # END SOLUTION


def attractive_force(q, q_goal, gain: float, threshold: float = np.inf) -> np.ndarray:
    r"""The attractive force :math:`F_{att} = -\nabla U_{att}(q)` (see :func:`attractive_potential`).

    Graded: minus the finite-difference gradient of the potential in both zones, shape (n,);
    the tests of functions that use it check it first.

    .. math::

        F_{att}(q) = \begin{cases}
            -k\,(q - q_g) & d \le d^*\\
            -k\, d^*\, \dfrac{q - q_g}{d} & d > d^*
        \end{cases}

    Args:
        q, q_goal: points (n,).
        gain: :math:`k`.
        threshold: :math:`d^*`.

    Returns:
        The force (n,), pointing towards the goal.
    """
    q, q_goal = np.asarray(q, dtype=float), np.asarray(q_goal, dtype=float)
    # BEGIN SOLUTION hint: minus the gradient of each part of the potential: downhill, towards the goal
    error = q - q_goal
    d = float(error @ error) ** 0.5  # ‖error‖ (np.linalg.norm is slower for a 1 kHz loop)
    if d <= threshold:
        return -gain * error
    return error * (-gain * threshold / d)
    # END SOLUTION


def repulsive_potential(distance: float, gain: float, influence: float) -> float:
    r"""The repulsive potential of a point at signed distance :math:`D` from an obstacle.

    Graded: its value inside and beyond the influence distance.

    .. math::

        U_{rep} = \begin{cases}
            \tfrac12 k \left(\dfrac1D - \dfrac1{Q^*}\right)^2 & D \le Q^*\\
            0 & D > Q^*
        \end{cases}

    where :math:`Q^*` (``influence``) is the distance beyond which the
    obstacle is ignored. It grows without bound as :math:`D \to 0`; a
    ``distance`` below :data:`MIN_DISTANCE` counts as :data:`MIN_DISTANCE`.

    Args:
        distance: :math:`D` in metres.
        gain: :math:`k > 0`.
        influence: :math:`Q^* > 0`.

    Returns:
        :math:`U_{rep}` (a float).
    """
    distance = max(float(distance), MIN_DISTANCE)
    # BEGIN SOLUTION hint: beyond the influence distance the obstacle is ignored
    if distance > influence:
        return 0.0
    return 0.5 * gain * (1.0 / distance - 1.0 / influence) ** 2
    # END SOLUTION


def repulsive_force(distance: float, gradient, gain: float, influence: float) -> np.ndarray:
    r"""The repulsive force :math:`F_{rep} = -\nabla U_{rep}(q)` (see :func:`repulsive_potential`).

    Graded: minus the finite-difference gradient near a disc and a box, pointing away,
    exactly 0 beyond Q*; the tests of functions that use it check it first.

    By the chain rule, with :math:`\nabla D(q)` the gradient of the distance
    (a unit vector pointing away from the obstacle):

    .. math::

        F_{rep}(q) = \begin{cases}
            k \left(\dfrac1D - \dfrac1{Q^*}\right) \dfrac{1}{D^2}\, \nabla D(q) & D \le Q^*\\
            0 & D > Q^*
        \end{cases}

    A ``distance`` below :data:`MIN_DISTANCE` counts as :data:`MIN_DISTANCE`.

    Args:
        distance: :math:`D` (m).
        gradient: :math:`\nabla D` (n,), e.g. from ``World2D.gradient`` or
            ``Proximity.gradient``.
        gain: :math:`k`.
        influence: :math:`Q^*`.

    Returns:
        The force (n,), pointing away from the obstacle.
    """
    gradient = np.asarray(gradient, dtype=float)
    distance = max(float(distance), MIN_DISTANCE)
    # BEGIN SOLUTION hint: the chain rule: how the potential changes with D, times the gradient of D; nothing beyond Q*
    if distance > influence:
        return np.zeros_like(gradient)
    return gain * (1.0 / distance - 1.0 / influence) / distance**2 * gradient
    # END SOLUTION


# ------------------------------------------------------------------ 2-D
def field_2d(
    world,
    p,
    goal,
    *,
    attractive_gain: float = 1.0,
    threshold: float = 2.0,
    repulsive_gain: float = 1.0,
    influence: float = 1.0,
) -> np.ndarray:
    r"""The total force at the point ``p`` of a 2-D world.

    Graded: minus the gradient of the total potential at 12 free points of a forest world.

    .. math:: F(p) = F_{att}(p) + \sum_{O} F_{rep}\big(D_O(p), \nabla D_O(p)\big)

    with one repulsive term per obstacle :math:`O` of ``world.obstacles``
    (each has ``distance_and_gradient(points)`` for an (N, 2) array of points,
    returning distances (N,) and gradients (N, 2)). Summing over obstacles
    rather than using only the nearest one keeps the field continuous where
    two obstacles are equally near.

    Args:
        world: a :class:`labkit.world2d.World2D`.
        p, goal: points (2,).
        attractive_gain, threshold: of :func:`attractive_force`.
        repulsive_gain, influence: of :func:`repulsive_force`.

    Returns:
        The force (2,).
    """
    p = np.asarray(p, dtype=float)
    # BEGIN SOLUTION hint: the attraction plus one repulsion for every obstacle, each with its own distance and gradient
    force = attractive_force(p, goal, attractive_gain, threshold)
    for obstacle in world.obstacles:
        distance, gradient = obstacle.distance_and_gradient(p[None])
        force = force + repulsive_force(distance[0], gradient[0], repulsive_gain, influence)
    return force
    # END SOLUTION


def descend_2d(
    world,
    start,
    goal,
    *,
    step: float = 0.01,
    max_steps: int = 3000,
    tolerance: float = 0.05,
    max_move: float = 0.1,
    **gains,
) -> np.ndarray:
    r"""Gradient descent on the potential of a 2-D world, from ``start`` towards ``goal``.

    Graded: the path starts at ``start``, its first step follows the field, no step exceeds
    ``max_move``, and it reaches the goal around a disc without entering it.

    .. math:: p_{k+1} = p_k + \Delta p_k, \qquad
        \Delta p_k = \alpha\, F(p_k) \text{ shortened to at most } \Delta_{max}

    with :math:`F` from :func:`field_2d` (``gains`` are passed on to it),
    :math:`\alpha` = ``step`` and :math:`\Delta_{max}` = ``max_move`` (a step
    never jumps across a thin obstacle where the repulsion is huge). Stop as
    soon as :math:`\lVert p_k - p_{goal}\rVert <` ``tolerance``, or after
    ``max_steps`` steps.

    Args:
        world: a :class:`labkit.world2d.World2D`.
        start, goal: points (2,).

    Returns:
        The visited points (N, 2), ``start`` first.
    """
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    # BEGIN SOLUTION hint: follow the field one step at a time, never farther than max_move; keep every visited point
    path = [start]
    p = start
    for _ in range(max_steps):
        if np.linalg.norm(p - goal) < tolerance:
            break
        move = step * field_2d(world, p, goal, **gains)
        length = np.linalg.norm(move)
        if length > max_move:
            move *= max_move / length
        p = p + move
        path.append(p)
    return np.array(path)
    # END SOLUTION


def unicycle_constraint(q) -> np.ndarray:
    r"""The rolling constraint :math:`A(q)` (1, 3) of a unicycle ``q = (x, y, θ)``.

    The wheel cannot slide sideways: :math:`\dot x \sin\theta - \dot y \cos\theta = 0`,
    i.e. :math:`A(q)\,\dot q = 0` with :math:`A = [\sin\theta, -\cos\theta, 0]`.
    """
    theta = float(np.asarray(q, dtype=float)[2])
    return np.array([[np.sin(theta), -np.cos(theta), 0.0]])


def project_onto_constraints(A, F) -> np.ndarray:
    r"""The part of the field ``F`` that satisfies the velocity constraints ``A q̇ = 0``.

    Graded: ``A F_proj = 0`` and ``F - F_proj`` in the span of A's rows, for the unicycle
    and random 2×5 constraints.

    .. math:: F_{proj} = \left(I - A^\top (A A^\top)^{-1} A\right) F

    is the closest vector to :math:`F` with :math:`A F_{proj} = 0`. Solve
    with ``np.linalg.solve`` rather than forming the inverse. ``A`` has full
    row rank.

    Args:
        A: the constraint matrix (m, n).
        F: the field (n,).

    Returns:
        :math:`F_{proj}` (n,).
    """
    A, F = np.asarray(A, dtype=float), np.asarray(F, dtype=float)
    # BEGIN SOLUTION hint: remove the part of F that the constraints forbid, the part in the span of A's rows
    return F - A.T @ np.linalg.solve(A @ A.T, A @ F)
    # END SOLUTION


# ------------------------------------------------------ robot building blocks
def joint_limit_force(q, lower, upper, gain: float, influence: float) -> np.ndarray:
    r"""A repulsive field that keeps every joint away from its limits.

    Graded: minus the gradient of the limit potentials at three configurations.

    Each joint :math:`i` sees two obstacles, its limits, at the distances
    :math:`D^-_i = q_i - l_i` (gradient :math:`+e_i`) and
    :math:`D^+_i = u_i - q_i` (gradient :math:`-e_i`), each with the
    potential of :func:`repulsive_potential`:

    .. math:: F_i = F_{rep}(D^-_i, +1) - F_{rep}(D^+_i, +1)

    (in joint space, a torque or velocity per joint).

    Args:
        q, lower, upper: (n,) angles and limits (rad).
        gain, influence: :math:`k` and :math:`Q^*` (rad).

    Returns:
        The joint-space force (n,).
    """
    q = np.asarray(q, dtype=float)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    # BEGIN SOLUTION hint: each limit is an obstacle at the joint's distance from it: the lower one pushes up, the upper one down
    force = [0.0] * len(q)
    # Python floats: a controller calls this every millisecond, numpy scalars are slower
    limits = zip(q.tolist(), lower.tolist(), upper.tolist(), strict=True)
    for i, (angle, low, high) in enumerate(limits):
        if angle - low <= influence:
            force[i] += float(repulsive_force(angle - low, [1.0], gain, influence)[0])
        if high - angle <= influence:
            force[i] -= float(repulsive_force(high - angle, [1.0], gain, influence)[0])
    return np.array(force)
    # END SOLUTION


def point_forces_to_torques(arm, q, bodies, points, forces) -> np.ndarray:
    r"""Joint torques equivalent to forces :math:`f_i` at points :math:`p_i` on the robot.

    Graded: against the grader's own sum at three random configurations of the Franka.

    By virtual work, :math:`\tau = \sum_i J_{p_i}(q)^\top f_i`, where
    :math:`J_{p_i}` is the (3, 7) Jacobian of the point :math:`p_i` fixed on
    the body ``bodies[i]`` (``arm.point_jacobian(q, body, point)``).

    Args:
        arm: a :class:`labkit.FrankaArm`.
        q: the 7 joint angles.
        bodies: m body names (``"link4"``, ``"hand"``, ...).
        points: (m, 3) world points.
        forces: (m, 3) forces (N).

    Returns:
        The torques (7,).
    """
    points, forces = np.asarray(points, dtype=float), np.asarray(forces, dtype=float)
    # BEGIN SOLUTION hint: virtual work: each force reaches the joints through the Jacobian of its own point
    torque = np.zeros(7)
    for body, point, force in zip(bodies, points, forces, strict=True):
        torque += arm.point_jacobian(q, body, point).T @ force
    return torque
    # END SOLUTION


def time_to_collision(distance: float, gradient, obstacle_velocity) -> float:
    r"""How long until an obstacle moving with ``obstacle_velocity`` closes the gap ``D``.

    Graded (with :func:`predicted_distance`): an approaching and a receding obstacle.

    The gap shrinks at :math:`-\dot D = \nabla D \cdot v_{obs}` (the
    obstacle's velocity towards the robot; :math:`\nabla D` points from the
    obstacle to the robot). If it shrinks,

    .. math:: t_c = \frac{D}{\nabla D \cdot v_{obs}},

    otherwise ``inf`` (the obstacle stays or moves away).
    """
    closing = float(np.dot(np.asarray(gradient, dtype=float), np.asarray(obstacle_velocity, float)))
    # BEGIN SOLUTION hint: an obstacle that does not approach never arrives
    if closing <= 0:
        return float("inf")
    return max(float(distance), 0.0) / closing
    # END SOLUTION


def predicted_distance(distance: float, gradient, obstacle_velocity, horizon: float) -> float:
    r"""The gap to a moving obstacle ``horizon`` seconds ahead, if it keeps approaching.

    Graded (with :func:`time_to_collision`): an approaching and a receding obstacle.

    .. math:: D_{pred} = D - T\, \max(0,\ \nabla D \cdot v_{obs})

    (:math:`T` = ``horizon``). Used in place of :math:`D` in the repulsive
    force, the field reacts to an approaching obstacle before it is close —
    the *time-to-collision* view: :math:`D_{pred} \le 0` exactly when
    :func:`time_to_collision` :math:`\le T`. A receding obstacle is not
    predicted (``D`` is returned as it is).
    """
    closing = float(np.dot(np.asarray(gradient, dtype=float), np.asarray(obstacle_velocity, float)))
    # BEGIN SOLUTION hint: only an approaching obstacle shrinks the gap
    return float(distance) - horizon * max(closing, 0.0)
    # END SOLUTION


# -------------------------------------------------------------- controllers
def velocity_controller(
    arm,
    q,
    x_goal,
    obstacle_points,
    *,
    attractive_gain: float = 30.0,
    threshold: float = 0.15,
    repulsive_gain: float = 0.005,
    influence: float = 0.2,
) -> np.ndarray:
    r"""Joint velocities that take the end effector to ``x_goal`` around point obstacles.

    Graded: in the closed loop (2 s) the end effector reaches the goal within 2 cm past a
    ball without touching it.

    The end effector position :math:`x = x_{ee}(q)` (``arm.fk``) feels the
    task-space force

    .. math:: f = F_{att}(x) + \sum_j F_{rep}\big(D_j, \nabla D_j\big),\qquad
        D_j = \lVert x - o_j\rVert,\ \nabla D_j = \frac{x - o_j}{D_j},

    and the command is the joint-space gradient step
    :math:`\dot q = J(q)^\top f`, with :math:`J` the (3, 7) position rows of
    ``arm.jacobian(q)``. A velocity command needs no damping: the robot's own
    servos turn it into motion.

    Args:
        arm: a :class:`labkit.FrankaArm` (your own copy).
        q: the current joint angles (7,).
        x_goal: the goal position (3,).
        obstacle_points: point obstacles (m, 3) (m may be 0).

    Returns:
        :math:`\dot q` (7,) in rad/s.
    """
    q = np.asarray(q, dtype=float)
    obstacle_points = np.asarray(obstacle_points, dtype=float).reshape(-1, 3)
    # BEGIN SOLUTION hint: a task-space force on the end effector, mapped to the joints through its Jacobian
    x, _ = arm.fk(q)
    force = attractive_force(x, x_goal, attractive_gain, threshold)
    for o in obstacle_points:
        offset = x - o
        distance = float(np.linalg.norm(offset))
        force += repulsive_force(distance, offset / distance, repulsive_gain, influence)
    return arm.jacobian(q)[:3].T @ force
    # END SOLUTION


def torque_controller(
    arm,
    q,
    qd,
    x_goal,
    obstacle_points,
    *,
    attractive_gain: float = 600.0,
    threshold: float = 0.15,
    repulsive_gain: float = 0.1,
    influence: float = 0.2,
    damping: float = 10.0,
) -> np.ndarray:
    r"""Joint torques that take the end effector to ``x_goal`` around point obstacles.

    Graded: at rest at its goal it returns exactly ``g(q)``, moving it adds the damping
    against the motion; in the closed loop (1.5 s) it reaches the goal past a ball without
    touching it and comes to rest.

    The same task-space force :math:`f` as in :func:`velocity_controller`
    (now in newtons) acts on the arm's dynamics, so the command adds gravity
    compensation and joint damping :math:`B = b I`:

    .. math:: \tau = g(q) + J(q)^\top f - B\,\dot q

    Without damping the arm would oscillate about the goal for ever (the
    potential is a spring); without :math:`g(q)` it would sag
    (``arm.gravity_torques(q)``). The damping term carries a minus sign: it
    must oppose the velocity (a slide that writes :math:`u = F + B\dot q`
    with :math:`B > 0` feeds energy in instead).

    Args:
        arm: a :class:`labkit.FrankaArm` (your own copy).
        q, qd: the current joint angles and velocities (7,).
        x_goal: the goal position (3,).
        obstacle_points: point obstacles (m, 3).
        damping: :math:`b` (N m s/rad).

    Returns:
        :math:`\tau` (7,) in N m.
    """
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    obstacle_points = np.asarray(obstacle_points, dtype=float).reshape(-1, 3)
    # BEGIN SOLUTION hint: the force of velocity_controller as torques, plus holding the arm up and damping its motion
    x, _ = arm.fk(q)
    force = attractive_force(x, x_goal, attractive_gain, threshold)
    for o in obstacle_points:
        offset = x - o
        distance = float(np.linalg.norm(offset))
        force += repulsive_force(distance, offset / distance, repulsive_gain, influence)
    return arm.gravity_torques(q) + arm.jacobian(q)[:3].T @ force - damping * qd
    # END SOLUTION


def box_controller(
    arm,
    q,
    x_goal,
    box_lower,
    box_upper,
    *,
    attractive_gain: float = 30.0,
    threshold: float = 0.15,
    repulsive_gain: float = 0.001,
    influence: float = 0.1,
) -> np.ndarray:
    r"""Joint velocities towards ``x_goal`` that keep the end effector inside a box.

    Graded: the end effector never leaves the box and ends within 8 cm of the box point
    nearest to a goal outside it.

    Each of the six faces of the box ``[box_lower, box_upper]`` repels the end
    effector :math:`x` from the inside: along axis :math:`i` the distances are
    :math:`D^-_i = x_i - l_i` (gradient :math:`+e_i`) and
    :math:`D^+_i = u_i - x_i` (gradient :math:`-e_i`). With
    :math:`f = F_{att}(x) + \sum_{faces} F_{rep}(D, \nabla D)`, the command is
    :math:`\dot q = J(q)^\top f`. The goal may lie outside the box: the end
    effector then stops at the wall.

    Returns:
        :math:`\dot q` (7,) in rad/s.
    """
    q = np.asarray(q, dtype=float)
    box_lower, box_upper = np.asarray(box_lower, dtype=float), np.asarray(box_upper, dtype=float)
    # BEGIN SOLUTION hint: each face is an obstacle: the distance to it along its axis, the gradient pointing into the box
    x, _ = arm.fk(q)
    force = attractive_force(x, x_goal, attractive_gain, threshold)
    for axis in range(3):
        unit = np.eye(3)[axis]
        force += repulsive_force(x[axis] - box_lower[axis], unit, repulsive_gain, influence)
        force += repulsive_force(box_upper[axis] - x[axis], -unit, repulsive_gain, influence)
    return arm.jacobian(q)[:3].T @ force
    # END SOLUTION


def whole_body_controller(
    arm,
    q,
    x_goal,
    obstacles=None,
    *,
    attractive_gain: float = 30.0,
    threshold: float = 0.15,
    repulsive_gain: float = 0.002,
    influence: float = 0.15,
    joint_limit_gain: float = 0.01,
    joint_limit_influence: float = 0.2,
) -> np.ndarray:
    r"""Joint velocities towards ``x_goal`` that keep the whole arm away from the obstacles.

    Graded: the command equals the grader's sum at poses where a ball is closest to the
    forearm (not the hand); closed loops above the table and under a ball without contact.

    Every pair :math:`i` of a robot geom (link capsules, hand, fingers) and an
    obstacle geom closer than :math:`Q^*` contributes a repulsive force at the
    robot's closest point :math:`p_i`, mapped to the joints by that point's
    own Jacobian :math:`J_{p_i}`; the end effector is attracted to the goal,
    and the joints are kept from their limits (:func:`joint_limit_force`):

    .. math:: \dot q = J_{ee}^\top F_{att}(x_{ee})
        + \sum_i J_{p_i}^\top F_{rep}(D_i, \nabla D_i)
        + F_{limits}(q)

    ``labkit.reactive.closest_points(arm, q, obstacles, influence)`` gives
    :math:`D_i` (``.distance``), :math:`\nabla D_i` (``.gradient``) and
    :math:`J_{p_i}` (``.jacobian``) of every pair within the influence distance,
    from MuJoCo's geometry, and also the end effector's position ``.ee`` and
    Jacobian ``.ee_jacobian`` (cheaper than separate ``arm.fk`` and
    ``arm.jacobian`` calls: a controller has 1 ms).

    Args:
        arm: a :class:`labkit.FrankaArm` (your own copy).
        q: joint angles (7,).
        x_goal: end-effector goal (3,).
        obstacles: obstacle geom names (default: all but the floor).

    Returns:
        :math:`\dot q` (7,) in rad/s.
    """
    q = np.asarray(q, dtype=float)
    # BEGIN SOLUTION hint: every close pair repels at its own robot point, through that point's Jacobian
    near = reactive.closest_points(arm, q, obstacles, influence)
    qdot = near.ee_jacobian.T @ attractive_force(near.ee, x_goal, attractive_gain, threshold)
    # repulsive_force for all pairs at once (every pair is within Q*): a loop over
    # the pairs gives the same result, this is faster within the 1 ms period
    d = np.maximum(near.distance, MIN_DISTANCE)
    forces = near.gradient * (repulsive_gain * (1 / d - 1 / influence) / (d * d))[:, None]
    # Σ_i J_iᵀ f_i as one product: the (P, 3, 7) Jacobians stacked into (3P, 7)
    qdot += forces.ravel() @ near.jacobian.reshape(-1, 7)
    limits = joint_limit_force(q, arm.lower, arm.upper, joint_limit_gain, joint_limit_influence)
    return qdot + limits
    # END SOLUTION


def moving_obstacle_controller(
    arm,
    q,
    x_goal,
    obstacle_position,
    obstacle_velocity,
    *,
    obstacle: str = "moving_obstacle",
    attractive_gain: float = 30.0,
    threshold: float = 0.15,
    repulsive_gain: float = 0.002,
    influence: float = 0.15,
    horizon: float = 0.2,
    joint_limit_gain: float = 0.01,
    joint_limit_influence: float = 0.2,
) -> np.ndarray:
    r""":func:`whole_body_controller` with an obstacle that moves on a known path.

    Graded: the arm dodges a ball thrown at 2 m/s (within the Franka's acceleration limits)
    and is back within 5 cm; with ``horizon=0`` the ball must come at least 3 cm closer.

    Put the obstacle where it is now in your copy of the arm
    (``arm.set_obstacle_position(obstacle, obstacle_position)``) so that the
    distance queries see it. For the pairs with the moving obstacle, repel with
    the :func:`predicted_distance` ``horizon`` seconds ahead instead of
    :math:`D`: an obstacle that approaches at speed :math:`v` is felt as if
    :math:`vT` closer, so the arm starts to get out of its way while it is
    still far (an arm needs time to speed up: the Franka's joints accelerate at
    7.5–20 rad/s², so ~0.2 s to full speed). Static obstacles (the table)
    repel as in :func:`whole_body_controller`.

    An obstacle at :math:`D` whose predicted distance is within :math:`Q^*` must
    be seen: query the pairs up to :math:`Q^* + T \lVert v \rVert` (the
    ``influence`` argument of ``closest_points``), and keep :math:`Q^*` in the
    repulsive force (pairs with :math:`D > Q^*`, or :math:`D_{pred} > Q^*`, give no force).
    ``horizon=0`` is :func:`whole_body_controller`: the distance only.

    Returns:
        :math:`\dot q` (7,) in rad/s.
    """
    q = np.asarray(q, dtype=float)
    obstacle_velocity = np.asarray(obstacle_velocity, dtype=float)
    # BEGIN SOLUTION hint: put the obstacle where it is, look far enough to see it in time, repel with the predicted gap
    arm.set_obstacle_position(obstacle, obstacle_position)
    # look further for the moving obstacle: it may close the gap within the horizon
    reach = influence + horizon * float(np.linalg.norm(obstacle_velocity))
    near = reactive.closest_points(arm, q, None, reach)
    qdot = near.ee_jacobian.T @ attractive_force(near.ee, x_goal, attractive_gain, threshold)
    # predicted_distance and repulsive_force for all pairs at once (a loop over the
    # pairs gives the same result, this is faster within the 1 ms period)
    moving = np.array([name == obstacle for name in near.obstacle_geom], dtype=bool)
    closing = np.maximum(near.gradient @ obstacle_velocity, 0.0)
    d = np.maximum(near.distance - horizon * closing * moving, MIN_DISTANCE)
    magnitude = np.where(d <= influence, repulsive_gain * (1 / d - 1 / influence) / (d * d), 0.0)
    qdot += (near.gradient * magnitude[:, None]).ravel() @ near.jacobian.reshape(-1, 7)
    return qdot + joint_limit_force(
        q, arm.lower, arm.upper, joint_limit_gain, joint_limit_influence
    )
    # END SOLUTION


# ---------------------------------------------------- planner + reactive layer
def path_attractor(waypoints, q, lookahead: float) -> np.ndarray:
    r"""The moving attractor on a planned path: the path point ``lookahead`` ahead of the robot.

    Graded: against the grader's own on a 2-D and a 7-D path, at points on it, beside it and
    past its end; the planned-path tests check it first.

    The waypoints :math:`w_0, \dots, w_{N-1}` make a polyline :math:`\gamma(s)`,
    parametrised by arc length :math:`s \in [0, S]`. The robot's *progress*
    :math:`s^*` is the arc length of the polyline point closest to ``q``. On
    segment :math:`k` the closest point is :math:`w_k + t_k\,(w_{k+1} - w_k)` with

    .. math:: t_k = \operatorname{clip}\left(
        \frac{(q - w_k)\cdot(w_{k+1} - w_k)}{\lVert w_{k+1} - w_k\rVert^2},\ 0,\ 1\right)

    and :math:`s^*` belongs to the closest of these points (the first segment on a tie).
    The attractor (the "carrot") is

    .. math:: q_c = \gamma\big(\min(s^* + L,\ S)\big), \qquad L = \text{lookahead}.

    Why: it runs :math:`L` ahead of the robot along the path, waits while something
    holds the robot back (its progress does not grow), and stops at the end of the
    path, the goal. An attractor that advanced with time instead would run away from a
    robot that is held back, and the pull would point straight at a far point again —
    the pure field and its local minima.

    Args:
        waypoints: the path (N, n), e.g. ``Path.waypoints`` of a planner (joint angles).
        q: the robot's configuration (n,).
        lookahead: :math:`L \ge 0`, in the units of ``q`` (rad for joint angles).

    Returns:
        :math:`q_c` (n,), a new array.
    """
    waypoints, q = np.asarray(waypoints, dtype=float), np.asarray(q, dtype=float)
    if waypoints.ndim != 2 or len(waypoints) < 1 or q.shape != waypoints.shape[1:]:
        raise ValueError(
            f"waypoints must be an (N, n) array and q an (n,) point, got shapes "
            f"{waypoints.shape} and {q.shape}"
        )
    if len(waypoints) == 1:
        return waypoints[0].copy()
    # BEGIN SOLUTION hint: project q onto every segment (t clipped to [0, 1]), keep the closest, then walk lookahead further by arc length
    starts, steps = waypoints[:-1], np.diff(waypoints, axis=0)
    squared = np.einsum("ij,ij->i", steps, steps)
    t = np.clip(np.einsum("ij,ij->i", q - starts, steps) / np.maximum(squared, 1e-300), 0.0, 1.0)
    gaps = q - (starts + t[:, None] * steps)
    k = int(np.argmin(np.einsum("ij,ij->i", gaps, gaps)))
    lengths = np.sqrt(squared)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    s = min(arc[k] + t[k] * lengths[k] + lookahead, arc[-1])
    j = min(int(np.searchsorted(arc, s, side="right")) - 1, len(steps) - 1)
    along = (s - arc[j]) / lengths[j] if lengths[j] > 0 else 1.0
    return waypoints[j] + along * steps[j]
    # END SOLUTION


def planned_controller(
    arm,
    q,
    waypoints,
    obstacle_position,
    obstacle_velocity,
    *,
    lookahead: float = 0.3,
    attractive_gain: float = 20.0,
    threshold: float = 0.15,
    obstacle: str = "moving_obstacle",
    repulsive_gain: float = 0.002,
    influence: float = 0.15,
    horizon: float = 0.2,
    joint_limit_gain: float = 0.01,
    joint_limit_influence: float = 0.2,
) -> np.ndarray:
    r"""Joint velocities that follow a planned path and react to what the plan did not know.

    Graded: in the closed loop (the Franka's acceleration limits) the arm follows a stored
    RRT-Connect path past a wall, where the pure field stalls, to the goal without touching
    the wall, the balls or a ball that sweeps across the path.

    .. math:: \dot q = F_{att}\big(q;\ q_c(q)\big) + \dot q_{react}(q)

    * The attraction acts in **joint space**, towards the moving attractor
      :math:`q_c` = :func:`path_attractor` ``(waypoints, q, lookahead)``: it is
      :func:`attractive_force` ``(q, q_c, attractive_gain, threshold)`` on the 7 joint
      angles (rad/s). So the arm follows the planned *posture*, not only the hand's
      position: the planner checked the whole arm against the obstacles along the path,
      and a field that pulls the hand alone can push the elbow into a trap.
    * The reactive part is :func:`moving_obstacle_controller` with ``attractive_gain=0``
      (its goal then plays no part): the whole body repelled from the static obstacles by
      distance and from the moving one by its predicted distance, and the joints kept from
      their limits. It takes care of what the planner did not know: the moving obstacle,
      and the gap between the planner's model and the real obstacles.

    Neither layer is enough alone: the field without the path stalls in front of the wall,
    the path without the field is hit by the moving ball.

    Args:
        arm: a :class:`labkit.FrankaArm` (your own copy).
        q: joint angles (7,).
        waypoints: the planned path (N, 7), from the start to the goal configuration.
        obstacle_position, obstacle_velocity: of the moving obstacle ``obstacle`` (3,).
        lookahead: :math:`L` of :func:`path_attractor` (rad).

    Returns:
        :math:`\dot q` (7,) in rad/s.
    """
    q = np.asarray(q, dtype=float)
    # BEGIN SOLUTION hint: the joint-space pull towards path_attractor's point, plus moving_obstacle_controller with its attraction switched off
    carrot = path_attractor(waypoints, q, lookahead)
    pull = attractive_force(q, carrot, attractive_gain, threshold)
    return pull + moving_obstacle_controller(
        arm,
        q,
        np.zeros(3),
        obstacle_position,
        obstacle_velocity,
        obstacle=obstacle,
        attractive_gain=0.0,
        repulsive_gain=repulsive_gain,
        influence=influence,
        horizon=horizon,
        joint_limit_gain=joint_limit_gain,
        joint_limit_influence=joint_limit_influence,
    )
    # END SOLUTION
