"""Contact-implicit trajectory optimisation: the single-rigid-body quadruped.

The robot is one rigid body (:class:`labkit.cito.SrbModel`) with four feet. State and input:

    x = [c, θ, ċ, ω, r₁…r₄, ṙ₁…ṙ₄]   (36,),     u = [f₁…f₄, r̈₁…r̈₄]   (24,),

``c`` the centre of mass, ``θ`` = (yaw, pitch, roll), ``ω`` the angular velocity in world axes,
``r_i`` the feet, ``f_i`` the ground's force on foot i (all world frame, SI units). You write:

- ``srb_dynamics``: ``ẋ = f(x, u)``, for numpy arrays and CasADi symbols alike (use
  :mod:`labkit.cito.algebra` and :func:`labkit.cito.rotation`);
- ``srb_step``: one step of the semi-implicit Euler scheme the optimiser uses as its
  dynamics constraint;
- the contact physics the optimiser needs, at one knot: ``contact_invariant_cost`` (motion
  discovery's smooth contact term), ``friction_pyramid`` (the friction cone, linearised) and
  ``complementarity`` (motion refinement's big-M rows). ``labkit.cito.discover`` and
  ``labkit.cito.refine`` take your functions as arguments and build the whole problem.

Time-stepping index: u(k) acts over [k·dt, (k + 1)·dt] and x(k + 1) = step(x(k), u(k)), so
the force f_i(k) is paired with the gap φ_i and the tangential velocity v_i^T of the state
x(k + 1) at the end of its interval; the functions below take that ``x_next``.

No function changes the arrays it is given (graded: the grader compares every array argument
with its own copy after the call); work on copies and return new arrays.
"""

from __future__ import annotations

from labkit.cito import SrbModel, euler_rates, rotation
from labkit.cito.algebra import concat, cross, dot, solve

__all__ = [
    "complementarity",
    "contact_invariant_cost",
    "friction_pyramid",
    "srb_dynamics",
    "srb_step",
]


def srb_dynamics(model: SrbModel, x, u):
    """``ẋ = [ċ, θ̇, c̈, ω̇, ṙ, r̈]`` (36,) of the single rigid body at state ``x`` (36,) under
    input ``u`` (24,):

        c̈ = Σ_i f_i / m + g,
        ω̇ = I_W⁻¹ (Σ_i (r_i − c) × f_i − ω × I_W ω),     I_W = R(θ) I_B R(θ)ᵀ,
        θ̇ = T(θ) ω,

    with ``m = model.mass``, ``g = model.gravity``, ``I_B = model.inertia``,
    ``R = labkit.cito.rotation(θ)``, ``T = labkit.cito.euler_rates(θ)``; the feet move as
    the input says (``d ṙ/dt = r̈``). Works on numpy arrays and on CasADi symbols: build it
    from ``labkit.cito.algebra`` (``cross``, ``solve``, ``dot``, ``concat``) and slices.

    (The lecture's slide writes the torque as f_i × (r_i − c): the opposite sign.)

    Graded: equal to the grader's dynamics at random states; integrated, equal to MuJoCo's
    free body under the same forces; the same function on CasADi symbols.
    """
    # BEGIN SOLUTION hint: slice x into c, θ, ċ, ω, feet, foot velocities and u into forces and foot accelerations; sum the forces and the torques (r_i − c) × f_i over the four feet
    c, theta, c_dot, omega = x[0:3], x[3:6], x[6:9], x[9:12]
    feet_dot = x[24:36]
    forces, feet_acc = u[0:12], u[12:24]
    total = forces[0:3] + forces[3:6] + forces[6:9] + forces[9:12]
    torque = cross(x[12:15] - c, forces[0:3])
    for i in range(1, 4):
        torque = torque + cross(x[12 + 3 * i : 15 + 3 * i] - c, forces[3 * i : 3 * i + 3])
    r = rotation(theta)
    inertia = dot(dot(r, model.inertia), r.T)
    c_ddot = total / model.mass + model.gravity
    omega_dot = solve(inertia, torque - cross(omega, dot(inertia, omega)))
    theta_dot = dot(euler_rates(theta), omega)
    return concat(c_dot, theta_dot, c_ddot, omega_dot, feet_dot, feet_acc)
    # END SOLUTION


def srb_step(model: SrbModel, x, u, dt: float):
    """The next state after ``dt`` seconds by semi-implicit (symplectic) Euler: velocities
    first, positions with the new velocities,

        v⁺ = v + dt · v̇(x, u),     p⁺ = p + dt · ṗ(v⁺),

    with ``v = [ċ, ω, ṙ]`` and ``p = [c, θ, r]``: ``c⁺ = c + dt ċ⁺``, ``θ⁺ = θ + dt T(θ) ω⁺``,
    ``r⁺ = r + dt ṙ⁺``, the accelerations ``c̈, ω̇, r̈`` from ``srb_dynamics`` at ``(x, u)``.
    For numpy and CasADi alike.

    Graded: equal to the grader's step; energy-like drift of a free flight smaller than
    explicit Euler's.
    """
    # BEGIN SOLUTION hint: evaluate the continuous dynamics once at (x, u); step the velocities with their rates first, then the positions with the new velocities
    rates = srb_dynamics(model, x, u)
    c_dot = x[6:9] + dt * rates[6:9]
    omega = x[9:12] + dt * rates[9:12]
    feet_dot = x[24:36] + dt * rates[24:36]
    c = x[0:3] + dt * c_dot
    theta = x[3:6] + dt * dot(euler_rates(x[3:6]), omega)
    feet = x[12:24] + dt * feet_dot
    return concat(c, theta, c_dot, omega, feet, feet_dot)
    # END SOLUTION


def contact_invariant_cost(x_next, u, gaps):
    """The contact-invariant cost of one knot, ``Σ_i f_i^N (φ_i² + ‖v_i^T‖²)`` (a scalar):

    ``f_i^N = u[3i + 2]`` the normal (vertical) force on foot i, ``φ_i = gaps[i]`` its gap
    above the ground in ``x_next`` and ``v_i^T = (ṙ_i,x, ṙ_i,y)`` its tangential velocity in
    ``x_next`` (``x_next[24 + 3i]`` and ``x_next[25 + 3i]``). A foot that pushes must touch
    the ground and stand still; a foot that does not push costs nothing wherever it is. For
    numpy arrays and CasADi symbols alike.

    Graded: the value at the grader's numbers and on CasADi symbols; discovery with it finds
    plans that reach the task.
    """
    # BEGIN SOLUTION hint: a loop over the four feet; the normal force times (the gap squared plus the two tangential velocities squared)
    total = 0.0
    for i in range(4):
        sliding = x_next[24 + 3 * i] ** 2 + x_next[25 + 3 * i] ** 2
        total = total + u[3 * i + 2] * (gaps[i] ** 2 + sliding)
    return total
    # END SOLUTION


def friction_pyramid(u, mu: float):
    """The friction pyramid ``|f^x| ≤ μ f^N``, ``|f^y| ≤ μ f^N`` of each foot as rows that must
    be ≥ 0: a vector (16,), for foot i = 0 … 3 the four rows

        μ f_i^N − f_i^x,   μ f_i^N + f_i^x,   μ f_i^N − f_i^y,   μ f_i^N + f_i^y,

    in this order or any other (the optimiser takes the rows as a set of constraints ≥ 0),
    ``f_i = u[3i : 3i + 3]`` = (f^x, f^y, f^N). The pyramid is the friction cone
    ‖f^T‖ ≤ μ f^N with its circle replaced by the square around it: linear rows, but at the
    square's corners ‖f^T‖ reaches √2 μ f^N (pass μ/√2 for the square inside the circle,
    where every force is one the ground can give). For numpy arrays and CasADi symbols
    alike.

    Graded: the rows at the grader's forces, as a set (in any order); every plan the
    optimiser returns keeps inside.
    """
    # BEGIN SOLUTION hint: four rows per foot, μ times the normal force plus or minus each tangential force; labkit.cito.algebra.concat stacks them
    rows = []
    for i in range(4):
        fx, fy, fn = u[3 * i], u[3 * i + 1], u[3 * i + 2]
        rows += [mu * fn - fx, mu * fn + fx, mu * fn - fy, mu * fn + fy]
    return concat(*rows)
    # END SOLUTION


def complementarity(x_next, u, z, gaps, big_m):
    """Motion refinement's big-M complementarity of one knot as rows that must be ≥ 0: a
    vector (24,), for foot i = 0 … 3 the six rows

        M_f z_i − f_i^N,
        M_φ (1 − z_i) − φ_i,
        M_v (1 − z_i) − v_i^x,   M_v (1 − z_i) + v_i^x,
        M_v (1 − z_i) − v_i^y,   M_v (1 − z_i) + v_i^y,

    ``z_i = z[i]`` ∈ [0, 1] the (relaxed) contact variable of foot i, ``f_i^N = u[3i + 2]``,
    ``φ_i = gaps[i]``, ``v_i = (x_next[24 + 3i], x_next[25 + 3i])``, and
    ``(M_f, M_φ, M_v) = (big_m.force, big_m.gap, big_m.speed)``. At z_i = 1 (contact) the
    foot may push but must touch the ground and stand still; at z_i = 0 (swing) it may
    leave and move but not push. For numpy arrays and CasADi symbols alike.

    Graded: the rows at the grader's numbers; refined plans have f^N φ near zero.
    """
    # BEGIN SOLUTION hint: six rows per foot: the force bound uses z, the gap and the two speed bounds (each with both signs) use 1 − z
    rows = []
    for i in range(4):
        free = 1 - z[i]
        vx, vy = x_next[24 + 3 * i], x_next[25 + 3 * i]
        rows += [
            big_m.force * z[i] - u[3 * i + 2],
            big_m.gap * free - gaps[i],
            big_m.speed * free - vx,
            big_m.speed * free + vx,
            big_m.speed * free - vy,
            big_m.speed * free + vy,
        ]
    return concat(*rows)
    # END SOLUTION
