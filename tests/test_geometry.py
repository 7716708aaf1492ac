"""The sphere model of the Franka (labkit.geometry) against MuJoCo, the real arm model.

MuJoCo is the reference everywhere: the numpy kinematics must reproduce its frames,
the covering must contain its collision geoms, the distances must equal its
``mj_geomDistance``, the self pairs must include every self contact it reports, and
the model must never call a configuration free where MuJoCo finds a contact.
"""

from __future__ import annotations

import pickle

import mujoco
import numpy as np
import pytest

import labkit
from labkit.geometry import (
    ArmSphereModel,
    KinematicChain,
    Spheres,
    collides_with,
    configurations_near_obstacles,
    cover_capsule,
    segment_distance,
    sphere_box,
    sphere_capsule,
    sphere_plane,
    sphere_sphere,
)
from labkit.geometry.spheres import DEFAULT_SLACK

PILLAR = labkit.Box((0.6, 0.14, 0.55), (0.03, 0.03, 0.3), name="pillar")
# the issue's example: the hand is 3.4 mm inside the pillar halfway along this edge
GRAZE_A = [0.9721, -0.2666, -0.4509, -1.4137, -0.9281, 2.5834, 0.1761]
GRAZE_B = [0.7294, -0.1244, -0.7682, -1.3765, -1.1111, 2.3966, 0.1548]


def random_box_scene(seed: int = 7):
    """The table with rotated boxes, a sphere and a capsule scattered over the workspace."""
    rng = np.random.default_rng(seed)
    obstacles = []
    for k in range(6):
        quat = rng.normal(size=4)
        obstacles.append(
            labkit.Box(
                (rng.uniform(0.3, 0.7), rng.uniform(-0.5, 0.5), rng.uniform(0.3, 0.9)),
                rng.uniform(0.02, 0.08, size=3),
                quat=quat / np.linalg.norm(quat),
                name=f"random_box_{k}",
            )
        )
    obstacles.append(labkit.Sphere((0.35, 0.35, 0.6), 0.05, name="random_ball"))
    obstacles.append(
        labkit.Capsule((0.4, -0.4, 0.4), (0.5, -0.2, 0.8), 0.03, name="random_capsule")
    )
    return labkit.load_arm("table", obstacles=obstacles)


@pytest.fixture(scope="module")
def clutter():
    arm = labkit.load_arm("table_clutter")
    return arm, ArmSphereModel.from_arm(arm)


# ------------------------------------------------------------------ kinematics
def test_chain_frames_match_mujoco_xpos_and_xmat():
    arm = labkit.load_arm("table")
    chain = KinematicChain.from_arm(arm)
    assert chain.names[0] == "link0" and chain.names[8] == "hand"
    assert chain.parent.tolist() == [-1, 0, 1, 2, 3, 4, 5, 6, 7, 8, 8]
    rng = np.random.default_rng(0)
    qs = rng.uniform(arm.lower - 0.5, arm.upper + 0.5, size=(200, 7))  # beyond limits too
    slides = rng.uniform(0.0, 0.04, size=(200, 2))
    positions, rotations = chain.frames(qs, slides)
    data = mujoco.MjData(arm.model)
    worst = 0.0
    for q, s, x, r in zip(qs, slides, positions, rotations, strict=True):
        data.qpos[:7], data.qpos[7:9] = q, s
        mujoco.mj_kinematics(arm.model, data)
        worst = max(
            worst,
            np.abs(x - data.xpos[chain.body_ids]).max(),
            np.abs(r - data.xmat[chain.body_ids].reshape(-1, 3, 3)).max(),
        )
    # measured 1.4e-15: rounding; a wrong offset or axis is off by centimetres
    assert worst < 1e-9


def test_chain_rejects_bad_input():
    chain = KinematicChain.from_arm(labkit.load_arm())
    with pytest.raises(ValueError, match=r"shape \(N, 7\)"):
        chain.frames(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="finite"):
        chain.frames(np.full((2, 7), np.nan))
    with pytest.raises(ValueError, match="slides"):
        chain.frames(np.zeros((2, 7)), slides=np.zeros(3))
    with pytest.raises(ValueError, match="no body 'wrist'"):
        KinematicChain.from_model(labkit.load_arm().model, ("link0", "wrist"))


# ------------------------------------------------------------------ covering
def _points_in_geom(model, geom, rng, count, opening=0.0):
    """Points (count, 3) in the body frame (slide at ``opening``) inside and on ``geom``."""
    size, pos = model.geom_size[geom], model.geom_pos[geom]
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.geom_quat[geom])
    rot = rot.reshape(3, 3)
    if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_CAPSULE:
        direction = rng.normal(size=(count, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        radius = size[0] * np.where(rng.random(count) < 0.5, 1.0, rng.random(count) ** (1 / 3))
        axis = np.zeros((count, 3))
        axis[:, 2] = rng.uniform(-size[1], size[1], count)
        local = axis + direction * radius[:, None]
    else:  # box: half on the surface (one coordinate at a face), half inside
        local = rng.uniform(-1, 1, size=(count, 3))
        face = rng.integers(0, 3, count)
        on = rng.random(count) < 0.5
        local[on, face[on]] = np.sign(local[on, face[on]])
        local *= size
    return pos + local @ rot.T + opening


def test_spheres_cover_every_geom_at_every_finger_opening():
    arm = labkit.load_arm()
    model = arm.model
    chain = KinematicChain.from_arm(arm)
    spheres = Spheres.from_arm(arm, chain)
    rng = np.random.default_rng(1)
    worst = -np.inf
    for geom in arm.robot_geoms:
        body = chain.names.index(model.body(model.geom_bodyid[geom]).name)
        members = spheres.of_geom(geom)
        assert len(members), f"no spheres for {model.geom(geom).name}"
        host_body = int(spheres.body[members[0]])
        for opening in (0.0, 0.013, 0.04) if chain.joint_kind[body] == "slide" else (0.0,):
            axis = chain.joint_axis[body] * opening
            points = _points_in_geom(model, geom, rng, 4000, axis)
            if host_body != body:  # a finger pad covered by the hand: into the hand frame
                rot = np.zeros(9)
                mujoco.mju_quat2Mat(rot, chain.offset_quat[body])
                points = chain.offset_pos[body] + points @ rot.reshape(3, 3).T
            gap = np.linalg.norm(points[:, None] - spheres.centre[members], axis=-1)
            outside = (gap - spheres.radius[members]).min(axis=1)
            worst = max(worst, outside.max())
    # every sampled point is inside a sphere (measured: the worst 7.6 µm inside, on the
    # capsule surface halfway between two centres; without the (s/2)² term it is outside)
    assert worst <= 0.0
    # the fingers are nested in hand_c1: no spheres of their own
    assert {model.geom(g).name for g, _ in spheres.nested} == {
        "left_finger_c0",
        "right_finger_c0",
    }


def test_a_covering_without_the_pythagoras_term_misses_points():
    """The check above catches a covering that forgets the (s/2)² term."""
    centres, radius = cover_capsule(0.06, 0.109, DEFAULT_SLACK)
    rng = np.random.default_rng(2)
    direction = rng.normal(size=(20000, 2))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    points = np.column_stack([0.06 * direction, rng.uniform(-0.109, 0.109, 20000)])
    gap = np.linalg.norm(points[:, None] - centres, axis=-1).min(axis=1)
    assert (gap <= radius).all()
    assert (gap > 0.06 + 1e-6).any()  # radius r alone leaves the surface between centres


def test_slack_is_small_and_what_it_says():
    arm = labkit.load_arm()
    spheres = Spheres.from_arm(arm)
    model = arm.model
    assert spheres.slack.max() <= DEFAULT_SLACK + 1e-8
    # sample each sphere's surface: no point is farther than its slack from the capsule
    rng = np.random.default_rng(3)
    worst = 0.0
    for s in range(len(spheres)):
        geom = int(spheres.geom[s])
        size, pos = model.geom_size[geom], model.geom_pos[geom]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[geom])
        direction = rng.normal(size=(500, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        surface = spheres.centre[s] + spheres.radius[s] * direction
        local = (surface - pos) @ rot.reshape(3, 3)
        local[:, 2] = np.maximum(np.abs(local[:, 2]) - size[1], 0.0)
        beyond = np.linalg.norm(local, axis=1) - size[0]
        assert beyond.max() <= spheres.slack[s] + 1e-9
        worst = max(worst, beyond.max())
    # measured worst reach beyond a capsule: 1.99 mm (link1_c0's spheres), 0.4-1.99 mm per geom
    assert worst > 0.5 * DEFAULT_SLACK


# ------------------------------------------------------------------ distances
def _pair_model(other: dict):
    spec = mujoco.MjSpec()
    ball = spec.worldbody.add_body(name="ball", mocap=True)
    ball.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0])
    body = spec.worldbody.add_body(name="other", mocap=True)
    body.add_geom(name="other", **other)
    model = spec.compile()
    return model, mujoco.MjData(model)


def _quat(rng):
    quat = rng.normal(size=4)
    return quat / np.linalg.norm(quat)


@pytest.mark.parametrize("kind", ["box", "capsule", "sphere"])
def test_sphere_distances_equal_mj_geom_distance(kind):
    rng = np.random.default_rng(4)
    shapes = {
        "box": dict(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.05, 0.2]),
        "capsule": dict(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.04, 0.15, 0]),
        "sphere": dict(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.08, 0, 0]),
    }
    model, data = _pair_model(shapes[kind])
    size = model.geom_size[1]
    centres, others, quats = [], [], []
    for _ in range(300):
        centres.append(rng.uniform(-0.2, 0.2, 3))
        others.append(rng.uniform(-0.05, 0.05, 3))
        quats.append(_quat(rng))
    centres, others, quats = map(np.array, (centres, others, quats))
    rots = np.array([_rot(q) for q in quats])
    if kind == "box":
        ours = sphere_box(centres, 0.05, others, rots, size)
    elif kind == "capsule":
        axis = rots[:, :, 2] * size[1]
        ours = sphere_capsule(centres, 0.05, others - axis, others + axis, size[0])
    else:
        ours = sphere_sphere(centres, 0.05, others, size[0])
    theirs = []
    fromto = np.zeros(6)
    for c, o, q in zip(centres, others, quats, strict=True):
        data.mocap_pos[0], data.mocap_pos[1], data.mocap_quat[1] = c, o, q
        mujoco.mj_kinematics(model, data)
        theirs.append(mujoco.mj_geomDistance(model, data, 0, 1, 10.0, fromto))
    theirs = np.array(theirs)
    assert (theirs < 0).sum() > 20 and (theirs > 0).sum() > 20  # both sides sampled
    # measured at most 8e-17 apart, separated and penetrating alike; a wrong inside term
    # (penetration) is off by centimetres
    assert np.abs(ours - theirs).max() < 1e-9


def _rot(quat):
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    return rot.reshape(3, 3)


def test_sphere_plane_equals_mj_geom_distance_and_broadcasts():
    model, data = _pair_model(dict(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1]))
    rng = np.random.default_rng(5)
    quat = _quat(rng)
    data.mocap_quat[1], data.mocap_pos[1] = quat, [0.1, -0.2, 0.05]
    centres = rng.uniform(-0.3, 0.3, size=(100, 3))
    ours = sphere_plane(centres, 0.05, data.mocap_pos[1], _rot(quat)[:, 2])
    theirs = []
    for c in centres:
        data.mocap_pos[0] = c
        mujoco.mj_kinematics(model, data)
        theirs.append(mujoco.mj_geomDistance(model, data, 0, 1, 10.0, np.zeros(6)))
    assert np.abs(ours - np.array(theirs)).max() < 1e-9
    # broadcasting over leading axes: (4, 1, 3) spheres against (5, 3) boxes
    grid = sphere_box(
        rng.normal(size=(4, 1, 3)), 0.1, rng.normal(size=(5, 3)), np.eye(3), [0.1, 0.2, 0.3]
    )
    assert grid.shape == (4, 5)


def test_segment_distance_equals_brute_force():
    rng = np.random.default_rng(6)
    p1, q1, p2, q2 = (rng.normal(size=(3, 240)) for _ in range(4))
    q1[:, :40] = p1[:, :40]  # points
    q2[:, 40:80] = p2[:, 40:80] + 0.5 * (q1 - p1)[:, 40:80]  # parallel
    ours = segment_distance(p1, q1, p2, q2)
    s = np.linspace(0, 1, 201)
    brute = np.empty(240)
    for k in range(0, 240, 20):
        cut = slice(k, k + 20)
        a = p1[:, None, None, cut] + (q1 - p1)[:, None, None, cut] * s[None, :, None, None]
        b = p2[:, None, None, cut] + (q2 - p2)[:, None, None, cut] * s[None, None, :, None]
        brute[cut] = np.sqrt(np.square(a - b).sum(axis=0)).min(axis=(0, 1))
    # never above the true distance (it prunes pairs), and within the brute grid of it
    # (measured: 2e-16 above at most, 1.0 mm below; a wrong clamp is off by decimetres)
    assert (ours <= brute + 1e-12).all()
    assert (brute - ours).max() < 1e-2


# ------------------------------------------------------------------ pairs
def test_every_contact_mujoco_reports_is_a_pair_the_model_checks():
    arm = random_box_scene()
    model = ArmSphereModel.from_arm(arm)
    covered = model.spheres.covered()
    # within the joint limits only the active pairs are checked: the others are proven apart
    self_pairs = {
        tuple(sorted((g, h)))
        for i, j in model.pairs[model.pair_active]
        for g in covered[i]
        for h in covered[j]
    }
    env = {
        (g, int(o))
        for s, row in enumerate(model.allowed)
        for o in model.obstacles.geoms[row]
        for g in covered[s]
    }
    robot = set(arm.robot_geoms.tolist())
    data = mujoco.MjData(arm.model)
    rng = np.random.default_rng(8)
    seen_self = seen_env = 0
    for q in rng.uniform(arm.lower, arm.upper, size=(4000, 7)):
        data.qpos[:7] = q
        mujoco.mj_kinematics(arm.model, data)
        mujoco.mj_collision(arm.model, data)
        for c in data.contact[: data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            assert collides_with(arm.model, g1, g2)
            if g1 in robot and g2 in robot:
                assert tuple(sorted((g1, g2))) in self_pairs
                seen_self += 1
            else:
                g, o = (g1, g2) if g1 in robot else (g2, g1)
                assert (g, o) in env
                seen_env += 1
    assert seen_self > 100 and seen_env > 100
    # and only pairs MuJoCo tests are checked (none across a joint, say)
    for i, j in model.pairs:
        assert any(collides_with(arm.model, g, h) for g in covered[i] for h in covered[j])


# ------------------------------------------------------------------ conservative
@pytest.mark.parametrize("scene", ["table_clutter", "shelf", "narrow_passage", "random_boxes"])
def test_never_free_where_mujoco_collides_near_obstacles(scene):
    arm = random_box_scene() if scene == "random_boxes" else labkit.load_arm(scene)
    model = ArmSphereModel.from_arm(arm)
    qs = configurations_near_obstacles(arm, 2600, np.random.default_rng(9))  # 4 scenes: 10,400
    mujoco_hit = arm.in_collision_batch(qs)
    ours = model.in_collision_batch(qs)
    assert mujoco_hit.mean() > 0.2  # near obstacles: many collide, many do not
    assert not (mujoco_hit & ~ours).any(), "the sphere model called a MuJoCo collision free"
    false_collision = (ours & ~mujoco_hit).sum() / (~mujoco_hit).sum()
    # measured 0.6-1.2 % of the MuJoCo-free configurations within 2 cm (slack 2 mm);
    # 1.6-2.2 % with 4 mm of slack; with 1 cm every configuration (link1 meets the floor)
    assert false_collision < 0.05
    # the fast pass and the dense exact distances agree
    assert np.array_equal(ours, model.clearance(qs).minimum <= 0)


def test_beyond_the_joint_limits_every_self_pair_is_checked(clutter):
    arm, model = clutter
    assert 0 < (~model.pair_active).sum() < len(model.pairs)  # some proven apart, not all
    rng = np.random.default_rng(13)
    qs = rng.uniform(arm.lower - 1.5, arm.upper + 1.5, size=(3000, 7))
    dense = model.clearance(qs)
    apart = dense.self_pairs[:, ~model.pair_active].min(axis=1)
    inside = ((qs >= arm.lower) & (qs <= arm.upper)).all(axis=1)
    assert (apart[inside] > 0).all()  # within the limits the proof holds
    assert (apart[~inside] <= 0).any()  # beyond them those pairs do touch ...
    assert np.array_equal(model.in_collision_batch(qs), dense.minimum <= 0)  # ... and count
    assert not (arm.in_collision_batch(qs) & ~model.in_collision_batch(qs)).any()


def test_the_model_pickles_without_its_grid(clutter):
    arm, model = clutter
    blob = pickle.dumps(model)
    assert len(blob) < 2_000_000  # measured 0.2 MB; with the grid 8.6 MB
    again = pickle.loads(blob)
    qs = np.random.default_rng(14).uniform(arm.lower, arm.upper, size=(500, 7))
    assert np.array_equal(again.in_collision_batch(qs), model.in_collision_batch(qs))


def test_first_collision_and_single_checks(clutter):
    arm, model = clutter
    rng = np.random.default_rng(10)
    qs = rng.uniform(arm.lower, arm.upper, size=(300, 7))
    flags = model.in_collision_batch(qs)
    assert model.first_collision(qs) == int(np.argmax(flags))
    free = qs[~flags]
    assert model.first_collision(free) == -1
    assert model.first_collision(np.vstack([free[:37], qs[flags][:1]])) == 37
    assert [model.in_collision(q) for q in qs[:20]] == flags[:20].tolist()


def test_bad_input_gets_clear_errors(clutter):
    _, model = clutter
    with pytest.raises(ValueError, match=r"shape \(N, 7\)"):
        model.in_collision_batch(np.zeros(7))
    with pytest.raises(ValueError, match="finite"):
        model.first_collision(np.full((3, 7), np.inf))
    with pytest.raises(ValueError, match=r"q_b must have shape \(7,\)"):
        model.edge_free(np.zeros(7), np.zeros(6))
    with pytest.raises(ValueError, match="resolution"):
        model.edge_free(np.zeros(7), np.ones(7), resolution=0)
    with pytest.raises(ValueError, match="slack"):
        ArmSphereModel.from_arm(labkit.load_arm(), slack=-1)


def test_moving_obstacles_are_read_when_synced():
    arm = labkit.load_arm("moving_obstacle")
    model = ArmSphereModel.from_arm(arm)
    q = arm.home
    hand, _ = arm.body_pose(q, "hand")
    assert not model.in_collision(q)
    arm.set_obstacle_position("moving_obstacle", hand)
    assert not model.in_collision(q)  # not synced yet: the old pose
    model.sync()
    assert model.in_collision(q) and arm.in_collision(q)


# ------------------------------------------------------------------ edges
def test_motion_bound_bounds_how_far_every_centre_travels(clutter):
    arm, model = clutter
    rng = np.random.default_rng(11)
    ts = np.linspace(0, 1, 201)[:, None]
    worst = 0.0
    for _ in range(40):
        q = rng.uniform(arm.lower, arm.upper)
        dq = rng.normal(scale=0.3, size=7)
        centres = model.sphere_centres(q + ts * dq)  # (201, S, 3)
        travelled = np.linalg.norm(np.diff(centres, axis=0), axis=-1).sum(axis=0)
        bound = model.motion_bound(dq)
        assert (travelled[bound == 0] < 1e-12).all()  # on the joint-1 axis, or the base
        worst = max(worst, (travelled[bound > 0] / bound[bound > 0]).max())
    # measured worst ratio 1 - 3e-11: a sphere on joint 2's axis turning about joint 1
    # travels exactly its bound (a polyline is never longer than the arc); a bound
    # missing the first segment's reach would fail by a factor
    assert 0.9 < worst <= 1.0 + 1e-9


def test_certified_edges_are_free_under_mujoco_at_1000_points():
    arm = labkit.load_arm("table_clutter")
    model = ArmSphereModel.from_arm(arm)
    rng = np.random.default_rng(12)
    starts = configurations_near_obstacles(arm, 400, rng, within=0.05)
    starts = starts[~model.in_collision_batch(starts)]
    ts = np.linspace(0, 1, 1000)[:, None]
    certified = rejected = 0
    for q in starts[:120]:
        goal = np.clip(q + rng.normal(scale=0.25, size=7), arm.lower, arm.upper)
        check = model.edge_free(q, goal)
        assert check.checked >= 2
        if check.free:
            certified += 1
            assert not arm.in_collision_batch(q + ts * (goal - q)).any()
        else:
            rejected += 1
    # measured 105 certified, 15 not: both answers exercised near obstacles
    assert certified > 20 and rejected > 5


def test_the_issue_grazing_edge_is_not_free():
    arm = labkit.load_arm("table", obstacles=[PILLAR])
    model = ArmSphereModel.from_arm(arm)
    assert not arm.in_collision(GRAZE_A) and not arm.in_collision(GRAZE_B)
    ts = np.linspace(0, 1, 1001)[:, None]
    a, b = np.array(GRAZE_A), np.array(GRAZE_B)
    assert arm.in_collision_batch(a + ts * (b - a)).any()  # MuJoCo: 3.4 mm inside
    free, checked = model.edge_free(a, b)
    assert not free and checked > 2
    # both ends are free under the spheres too: the interior decides
    assert not model.in_collision(a) and not model.in_collision(b)
