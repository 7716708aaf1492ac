"""The sphere model in CasADi (labkit.geometry.symbolic) against the numpy model and MuJoCo.

The numpy model (ArmSphereModel, itself tested against MuJoCo in test_geometry.py) is
the reference for values; finite differences of it for the CasADi Jacobians; MuJoCo
for the kinematics and for the trajectory IPOPT finds with the symbolic clearances.
"""

from __future__ import annotations

import time

import casadi as ca
import mujoco
import numpy as np
import pytest

import labkit
from labkit.geometry import configurations_near_obstacles, distance, point_box_sdf
from labkit.geometry.chain import _quat_to_rot
from labkit.geometry.symbolic import (
    FUNCTIONS,
    SymbolicArm,
    box_sdf,
    sphere_box,
    sphere_plane,
    sphere_sphere,
)

#: a block on the table between the two hand positions of the IPOPT test
BLOCK = labkit.Box((0.5, 0.0, 0.35), (0.05, 0.05, 0.1), name="block")
# ee at (0.5, -0.22, 0.33) and (0.5, 0.22, 0.33), beside the block (IK from home)
HAND_LEFT = [-0.1772, -0.0684, -0.2029, -2.1769, -0.1697, 2.2273, 0.7854]
HAND_RIGHT = [0.1772, -0.0684, 0.2029, -2.1769, 0.1697, 2.2273, 0.7854]


def rotated_scene():
    """The table with a rotated box, a ball and a slanted capsule in reach."""
    quat = np.array([0.9, 0.2, -0.3, 0.25])
    return labkit.load_arm(
        "table",
        obstacles=[
            labkit.Box((0.5, 0.2, 0.5), (0.06, 0.03, 0.1), quat=quat / np.linalg.norm(quat)),
            labkit.Sphere((0.35, -0.3, 0.55), 0.06),
            labkit.Capsule((0.45, -0.1, 0.3), (0.6, 0.15, 0.7), 0.03),
        ],
    )


@pytest.fixture(scope="module")
def clutter():
    arm = labkit.load_arm("table_clutter")
    return arm, SymbolicArm.from_arm(arm, self_pairs=True)


@pytest.fixture(scope="module")
def rotated():
    arm = rotated_scene()
    return arm, SymbolicArm.from_arm(arm, self_pairs=True)


def test_function_names_are_the_attributes(clutter):
    _, sym = clutter
    for name in FUNCTIONS:
        function = sym.function(name)
        assert isinstance(function, ca.Function) and function.name() == name
        assert function.size1_in(0) == 7


def reference(sym: SymbolicArm, qs: np.ndarray) -> np.ndarray:
    """The clearance rows (N, size) from the numpy model's sphere centres and obstacles."""
    model = sym.model
    sp, ob = sym.rows.obstacle_pairs.T
    pairs = sym.rows.self_pairs
    centres = model.spheres.world_centres(model.chain, qs)
    env = model.obstacles.distances(centres)[:, sp, ob] - model.spheres.radius[sp]
    gaps = np.linalg.norm(centres[:, pairs[:, 0]] - centres[:, pairs[:, 1]], axis=-1)
    own = gaps - model.spheres.radius[pairs].sum(axis=1)
    return np.concatenate([env, own], axis=1) if sym.self_pairs else env


def probes(arm, seed: int, count: int = 20) -> np.ndarray:
    """Configurations near or in contact with obstacles, and uniform ones (beyond limits)."""
    rng = np.random.default_rng(seed)
    near = configurations_near_obstacles(arm, count, rng)
    return np.concatenate([near, rng.uniform(arm.lower - 0.3, arm.upper + 0.3, (count, 7))])


# ------------------------------------------------------------------ kinematics
def test_symbolic_fk_equals_chain_frames_and_mujoco():
    arm = labkit.load_arm("table")
    sym = SymbolicArm.from_arm(arm, obstacles=["table"])
    rng = np.random.default_rng(0)
    qs = rng.uniform(arm.lower - 0.5, arm.upper + 0.5, size=(100, 7))
    positions, rotations = sym.frames(qs)
    chain_positions, chain_rotations = sym.chain.frames(qs)
    # measured 2.2e-16 and 3.3e-16
    assert np.abs(positions - chain_positions).max() < 1e-9
    assert np.abs(rotations - chain_rotations).max() < 1e-9
    data = mujoco.MjData(arm.model)
    ids = sym.chain.body_ids
    worst = 0.0
    for q, x, r, ee in zip(qs, positions, rotations, sym.ee_positions(qs), strict=True):
        data.qpos[:7], data.qpos[7:9] = q, 0.0
        mujoco.mj_kinematics(arm.model, data)
        ee_pos, ee_rot = sym.ee_pose(q)
        worst = max(
            worst,
            np.abs(x - data.xpos[ids]).max(),
            np.abs(r - data.xmat[ids].reshape(-1, 3, 3)).max(),
            np.abs(ee - data.site_xpos[arm.ee_site]).max(),
            np.abs(np.array(ee_pos).ravel() - data.site_xpos[arm.ee_site]).max(),
            np.abs(np.array(ee_rot) - data.site_xmat[arm.ee_site].reshape(3, 3)).max(),
        )
    assert worst < 1e-9, worst  # measured 1.8e-15
    centres = sym.centres(qs)
    assert np.abs(centres - sym.spheres.world_centres(sym.chain, qs)).max() < 1e-9


# ------------------------------------------------------------------ distances
@pytest.mark.parametrize("scene", ["clutter", "rotated"])
def test_clearances_equal_the_numpy_model(scene, request):
    arm, sym = request.getfixturevalue(scene)
    qs = probes(arm, seed=3)
    values = sym.clearances(qs)
    assert values.shape == (len(qs), sym.size)
    assert sym.size == len(sym.rows.obstacle_pairs) + len(sym.rows.self_pairs)
    # per pair; measured 7.1e-15 (the floor, a 100 m box in the numpy model)
    assert np.abs(values - reference(sym, qs)).max() < 1e-9
    # and the numpy model's own answer: the nearest obstacle per sphere, the self pairs
    numpy = sym.model.clearance(qs)
    k = len(sym.rows.obstacle_pairs)
    nearest = np.full(numpy.obstacle.shape, np.inf)
    for (s, _), column in zip(sym.rows.obstacle_pairs, values[:, :k].T, strict=True):
        nearest[:, s] = np.minimum(nearest[:, s], column)
    for s, value in zip(sym.rows.fixed_pairs[:, 0], sym.rows.fixed_values, strict=True):
        nearest[:, s] = np.minimum(nearest[:, s], value)
    assert np.array_equal(np.isinf(nearest), np.isinf(numpy.obstacle))
    finite = np.isfinite(nearest)
    assert np.abs(nearest[finite] - numpy.obstacle[finite]).max() < 1e-9
    assert np.abs(values[:, k:] - numpy.self_pairs).max() < 1e-9
    # the probes reach into obstacles: the inside branch is compared too
    assert (numpy.obstacle < -0.01).any()


def test_rows_no_joint_moves_are_left_out_with_their_value(clutter):
    arm, sym = clutter
    fixed = sym.rows.fixed_pairs
    # link1 turns about the vertical (its spheres keep their height over the floor); one
    # sphere of link2 sits where the axes of joints 1 and 2 cross
    names = {sym.chain.names[sym.spheres.body[s]] for s in fixed[:, 0]}
    assert names == {"link1", "link2"} and len(fixed) == 19
    qs = probes(arm, seed=4)
    model = sym.model
    centres = model.spheres.world_centres(model.chain, qs)
    distances = model.obstacles.distances(centres)[:, fixed[:, 0], fixed[:, 1]]
    distances -= model.spheres.radius[fixed[:, 0]]
    assert np.abs(distances - sym.rows.fixed_values).max() < 1e-12  # measured 5.9e-15
    # link1's lowest sphere is 3 mm above the floor: "clearance >= 1 cm" must not hold it
    assert sym.rows.fixed_values.min() < 0.01
    assert not (sym.rows.obstacle_pairs[:, None] == fixed[None]).all(axis=2).any()


def test_box_sdf_is_exact_and_its_derivative_finite_at_the_kinks():
    half = np.array([0.3, 0.2, 0.1])
    p = ca.SX.sym("p", 1, 3)
    phi = box_sdf(p, half)
    value = ca.Function("phi", [p], [phi])
    grad = ca.Function("grad", [p], [ca.jacobian(phi, p)])
    rng = np.random.default_rng(5)
    points = rng.uniform(-0.6, 0.6, size=(500, 3))
    exact = point_box_sdf(points, half)
    got = np.array([float(value(x)) for x in points])
    assert np.abs(got - exact).max() < 1e-12  # measured 0 (the same operations)
    # gradient: the numpy SDF's central differences off the kinks (|∇φ| = 1)
    h = 1e-7
    fd = np.stack(
        [
            (point_box_sdf(points + h * e, half) - point_box_sdf(points - h * e, half)) / (2 * h)
            for e in np.eye(3)
        ],
        axis=1,
    )
    grads = np.array([np.array(grad(x)).ravel() for x in points])
    u = np.sort(np.abs(points) - half, axis=1)
    smooth = (u[:, 2] - u[:, 1] > 1e-5) | (u[:, 2] > 1e-5)
    assert smooth.sum() > 450
    assert np.abs(grads[smooth] - fd[smooth]).max() < 1e-6  # measured 9.3e-10
    # the kinks: the centre, the medial planes, a face, an edge, a corner (outside and on)
    kinks = np.array(
        [
            [0.25, 0.15, 0.0],  # u_x = u_y inside
            [0.3, 0.0, 0.0],
            [0.3, 0.2, 0.0],
            [0.3, 0.2, 0.1],
            [-0.3, 0.2, -0.1],
            [0.31, 0.2, 0.1],
        ]
    )
    for x in kinks:
        g = np.array(grad(x)).ravel()
        assert np.isfinite(g).all(), (x, g)
        # a convex combination of outward normals of the nearest faces: unit-or-shorter,
        # pointing out of the box (away from the centre) — a Clarke subgradient
        assert 0.0 < np.linalg.norm(g) <= 1.0 + 1e-12
        assert g @ x > 0
    # the centre is the minimum of the convex φ (on the mid-plane of the nearest faces):
    # zero, the documented subgradient there
    assert np.array_equal(np.array(grad(np.zeros(3))).ravel(), np.zeros(3))
    # the known-wrong answer: a plain square root gives 0/0 on the surface
    u_naive = ca.fabs(p) - ca.DM(half).T
    naive = ca.sqrt(ca.sum2(ca.fmax(u_naive, 0) ** 2)) + ca.fmin(
        ca.fmax(ca.fmax(u_naive[0], u_naive[1]), u_naive[2]), 0
    )
    naive_grad = ca.Function("naive", [p], [ca.jacobian(naive, p)])
    assert not np.isfinite(np.array(naive_grad(kinks[1]))).all()  # on a face


def test_sphere_distance_helpers_match_numpy():
    rng = np.random.default_rng(6)
    centres, radii = rng.uniform(-1, 1, (40, 3)), rng.uniform(0.01, 0.1, 40)
    quat = rng.normal(size=4)
    rot = _quat_to_rot(quat / np.linalg.norm(quat))
    pos, half = np.array([0.1, -0.2, 0.3]), np.array([0.2, 0.1, 0.3])
    got = np.array(sphere_box(centres, radii, pos, rot, half)).ravel()
    assert np.abs(got - distance.sphere_box(centres, radii, pos, rot, half)).max() < 1e-12
    others = rng.uniform(-1, 1, (40, 3))
    got = np.array(sphere_sphere(centres, radii, others, 0.05)).ravel()
    assert np.abs(got - distance.sphere_sphere(centres, radii, others, 0.05)).max() < 1e-12
    normal = np.array([0.0, 0.6, 0.8])
    got = np.array(sphere_plane(centres, radii, pos, normal)).ravel()
    assert np.abs(got - distance.sphere_plane(centres, radii, pos, normal)).max() < 1e-12
    # one centre as a (3, 1) column
    single = float(sphere_sphere(ca.DM(centres[0]), radii[0], ca.DM(others[0]), 0.05))
    assert abs(single - (np.linalg.norm(centres[0] - others[0]) - radii[0] - 0.05)) < 1e-12


# ------------------------------------------------------------------ derivatives
@pytest.mark.parametrize("scene", ["clutter", "rotated"])
def test_clearance_jacobian_equals_finite_differences(scene, request):
    arm, sym = request.getfixturevalue(scene)
    qs = probes(arm, seed=8, count=10)
    jac = sym.clearance_jacobians(qs)
    assert jac.shape == (len(qs), sym.size, 7)
    h = 1e-6
    fd = np.stack(
        [(reference(sym, qs + h * e) - reference(sym, qs - h * e)) / (2 * h) for e in np.eye(7)],
        axis=-1,
    )
    # rows whose centre is within 0.1 mm of a kink (the surface, a medial plane) differ
    # legitimately (none of 13260 and 10820 here, 1 of 26520 with other probes)
    model = sym.model
    sp, ob = sym.rows.obstacle_pairs.T
    centres = model.spheres.world_centres(model.chain, qs)[:, sp]
    local = np.einsum("nkj,kji->nki", centres - model.obstacles.pos[ob], model.obstacles.rot[ob])
    u = np.sort(np.abs(local) - model.obstacles.half[ob], axis=-1)
    kink = ((u[..., 2] < 0) & (u[..., 2] - u[..., 1] < 1e-4)) | (np.abs(u[..., 2]) < 1e-4)
    smooth = np.ones(jac.shape[:2], dtype=bool)
    smooth[:, : len(sp)] = ~kink
    assert smooth.mean() > 0.99
    error = np.abs(jac - fd).max(axis=-1)
    # measured 6.9e-9 (the numpy floor, a 100 m box: 1e-14 rounding / h); the entries are
    # up to 0.79, so a wrong term in the chain rule is off by ~0.1
    assert error[smooth].max() < 1e-6
    assert np.isfinite(jac).all()


# ------------------------------------------------------------------ trajectories
def test_mapped_functions_evaluate_a_trajectory_in_one_call(clutter):
    arm, sym = clutter
    qs = probes(arm, seed=9, count=4)  # 8 knots
    knots = qs.T
    mapped = sym.trajectory("clearance", knots)
    assert mapped.shape == (sym.size, len(qs))
    single = np.column_stack([np.array(sym.clearance(q)).ravel() for q in qs])
    assert np.abs(np.array(mapped) - single).max() == 0.0
    # symbolic knots (an Opti variable is MX): the same map, differentiable
    X = ca.MX.sym("X", 7, len(qs))
    g = sym.trajectory("clearance", X)
    function = ca.Function("g", [X], [g, ca.jacobian(ca.vec(g), ca.vec(X))])
    values, jac = function(knots)
    assert np.abs(np.array(values) - single).max() == 0.0
    per_knot = sym.clearance_jacobians(qs)
    # rows t * size + r (vec stacks columns, one knot each), columns t * 7 + j
    jac = np.array(jac).reshape(len(qs), sym.size, len(qs), 7)
    for t in range(len(qs)):
        assert np.abs(jac[t, :, t] - per_knot[t]).max() < 1e-12
        # knot t's rows do not depend on the other knots
        assert not np.delete(jac[t], t, axis=1).any()
    positions, rotations = sym.trajectory("fk", knots)
    assert positions.shape == (sym.chain.nbody, 3 * len(qs))
    assert sym.mapped("clearance", len(qs)) is sym.mapped("clearance", len(qs))


def test_bad_input_gets_clear_errors(clutter):
    arm, sym = clutter
    with pytest.raises(ValueError, match="ArmSphereModel"):
        SymbolicArm(arm)
    with pytest.raises(ValueError, match="valid names: floor, table"):
        SymbolicArm(sym.model, obstacles=["table", "wardrobe"])
    with pytest.raises(ValueError, match="list of names"):
        SymbolicArm(sym.model, obstacles="table")
    with pytest.raises(ValueError, match=r"shape \(N, 7\)"):
        sym.clearances(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="finite"):
        sym.clearances(np.full((1, 7), np.nan))
    with pytest.raises(ValueError, match="at least one"):
        sym.clearances(np.zeros((0, 7)))
    with pytest.raises(ValueError, match=r"\(7, T\).*\(6, 4\)"):
        sym.trajectory("clearance", ca.MX.sym("X", 6, 4))
    with pytest.raises(ValueError, match=r"\(7, T\)"):
        sym.trajectory("clearance", np.zeros(7))
    with pytest.raises(ValueError, match="valid names: fk, ee_pose"):
        sym.mapped("distance", 4)
    with pytest.raises(ValueError, match=r"count \(knots\) must be a whole number >= 1"):
        sym.mapped("clearance", 0)
    with pytest.raises(ValueError, match="parallelization"):
        sym.mapped("clearance", 4, "gpu")
    with pytest.raises(ValueError, match=r"\[0, "):
        sym.label(sym.size)
    assert sym.label(0).endswith(sym.obstacles.names[sym.rows.obstacle_pairs[0, 1]])
    assert "–" in sym.label(sym.size - 1) and "sphere" in sym.label(sym.size - 1)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        box_sdf(ca.SX.sym("p", 2, 2), [0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match="unit vector"):
        sphere_plane(np.zeros((1, 3)), 0.1, np.zeros(3), [0.0, 0.0, 2.0])
    with pytest.raises(ValueError, match="radii"):
        sphere_sphere(np.zeros((2, 3)), [0.1, 0.2, 0.3], np.ones((2, 3)), 0.1)


# ------------------------------------------------------------------ IPOPT
def test_ipopt_moves_the_hand_over_a_block_without_collisions():
    """min Σ‖q_{t+1} − q_t‖² over 10 knots, joint limits, clearance ≥ 3 cm at the inner
    knots, from the straight line (which passes through the block): IPOPT's answer must
    be free under MuJoCo at the knots and at 20 points per segment."""
    arm = labkit.load_arm("table", obstacles=[BLOCK])
    sym = SymbolicArm.from_arm(arm)
    q_a, q_b = np.array(HAND_LEFT), np.array(HAND_RIGHT)
    assert not arm.in_collision(q_a) and not arm.in_collision(q_b)
    n = 10
    line = q_a + np.linspace(0.0, 1.0, n)[:, None] * (q_b - q_a)
    straight = q_a + np.linspace(0.0, 1.0, 200)[:, None] * (q_b - q_a)
    assert arm.in_collision_batch(straight).sum() > 100  # the guess is deep in the block

    opti = ca.Opti()
    X = opti.variable(7, n)
    opti.minimize(ca.sumsqr(X[:, 1:] - X[:, :-1]))
    opti.subject_to(X[:, 0] == q_a)
    opti.subject_to(X[:, -1] == q_b)
    inner = X[:, 1:-1]
    lower, upper = np.tile(arm.lower[:, None], n - 2), np.tile(arm.upper[:, None], n - 2)
    opti.subject_to(opti.bounded(lower, inner, upper))
    # 3 cm: with 1 cm MuJoCo found 6 of 180 in-between points colliding, with 2 cm none;
    # at 3 cm MuJoCo's closest approach along the 181 points is 2.2 cm (floor aside, where
    # link1 sits 5 mm above it at every q) — the room this test has. The spheres travel
    # up to 17 cm per step (ArmSphereModel.motion_bound), so knots alone prove nothing.
    opti.subject_to(ca.vec(sym.trajectory("clearance", inner)) >= 0.03)
    opti.set_initial(X, line.T)
    opti.solver("ipopt", {"expand": False, "print_time": False}, {"print_level": 0, "sb": "yes"})
    start = time.perf_counter()
    solution = opti.solve()
    elapsed = time.perf_counter() - start
    # measured: 25 iterations, 0.7 s on an idle core, 1.5 s on a loaded one (419 rows x 8
    # inner knots, 56 free variables)
    stats = solution.stats()
    print(f"IPOPT: {stats['iter_count']} iterations, {elapsed:.2f} s")
    assert stats["return_status"] == "Solve_Succeeded"
    knots = np.array(solution.value(X)).T
    assert np.abs(knots[0] - q_a).max() < 1e-9 and np.abs(knots[-1] - q_b).max() < 1e-9
    assert (knots >= arm.lower - 1e-6).all() and (knots <= arm.upper + 1e-6).all()
    assert sym.clearances(knots[1:-1]).min() > 0.03 - 1e-6
    ts = np.linspace(0.0, 1.0, 21)[:-1, None]
    dense = np.concatenate(
        [knots[k] + ts * (knots[k + 1] - knots[k]) for k in range(n - 1)] + [knots[-1:]]
    )
    assert len(dense) == 181
    assert not arm.in_collision_batch(knots).any()
    assert not arm.in_collision_batch(dense).any()
    # every segment is also certified free under the sphere model (not only sampled)
    assert all(sym.model.edge_free(knots[k], knots[k + 1]).free for k in range(n - 1))
    # the hand went over the block (top at 0.45 m): the ee up to 0.487 m, measured
    assert sym.ee_positions(knots)[:, 2].max() > 0.46
