"""Contact-implicit trajectory optimisation: the single-rigid-body quadruped.

The robot is one rigid body (:class:`labkit.cito.SrbModel`) with four feet. State and input:

    x = [c, θ, ċ, ω, r₁…r₄, ṙ₁…ṙ₄]   (36,),     u = [f₁…f₄, r̈₁…r̈₄]   (24,),

``c`` the centre of mass, ``θ`` = (yaw, pitch, roll), ``ω`` the angular velocity in world axes,
``r_i`` the feet, ``f_i`` the ground's force on foot i (all world frame, SI units). You write:

- ``srb_dynamics``: ``ẋ = f(x, u)``, for numpy arrays and CasADi symbols alike (use
  :mod:`labkit.cito.algebra` and :func:`labkit.cito.rotation`);
- ``srb_step``: one step of the semi-implicit Euler scheme the optimiser uses as its
  dynamics constraint.
"""

from __future__ import annotations

from labkit.cito import SrbModel, euler_rates, rotation
from labkit.cito.algebra import concat, cross, dot, solve

__all__ = ["srb_dynamics", "srb_step"]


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
    # BEGIN SOLUTION hint: rates = srb_dynamics(model, x, u); the new velocities from rates[6:12] and rates[24:36]; then the positions from them
    rates = srb_dynamics(model, x, u)
    c_dot = x[6:9] + dt * rates[6:9]
    omega = x[9:12] + dt * rates[9:12]
    feet_dot = x[24:36] + dt * rates[24:36]
    c = x[0:3] + dt * c_dot
    theta = x[3:6] + dt * dot(euler_rates(x[3:6]), omega)
    feet = x[12:24] + dt * feet_dot
    return concat(c, theta, c_dot, omega, feet, feet_dot)
    # END SOLUTION
