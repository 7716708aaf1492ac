"""Graded tests of the warm-up: ``panda_fk``, ``numerical_jacobian``, ``gravity_compensation``.

The reference values come from MuJoCo through :class:`labkit.FrankaArm`, which
is never handed to the submission: the submission gets arms of its own and
everything it returns is converted and checked by ``returned_array`` first.
All configurations come from fixed seeds. No test uses another function of the
submission: the Jacobian is graded on the grader's own (MuJoCo) kinematics.

The thresholds carry their measured margins (reference vs known-wrong answers,
``tests/fixtures/wrong/warmup/``); the time limits are at least 10 s and about
5x what the reference needs (2 shared cores, isolated worker: about 1 s for the
hold test, under 0.3 s for each of the others; the hold test gets 20 s, as its
1000 round trips to the worker per start slow down most on a loaded machine).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import labkit
from labkit.grading.checks import difference_quotient, fmt, returned_array
from labkit.robots.snapshots import DATA_FIELDS, MODEL_FIELDS

#: the Panda's modified DH rows (a_{i-1}, d_i, alpha_{i-1}) as printed in notebook 00; used
#: only to recognise a chain built in the classic convention
PANDA_DH = np.array(
    [
        [0.0, 0.333, 0.0],
        [0.0, 0.0, -np.pi / 2],
        [0.0, 0.316, np.pi / 2],
        [0.0825, 0.0, np.pi / 2],
        [-0.0825, 0.384, -np.pi / 2],
        [0.0, 0.0, np.pi / 2],
        [0.088, 0.0, np.pi / 2],
    ]
)
FLANGE_OFFSET, HAND_ANGLE, TCP_OFFSET = 0.107, -np.pi / 4, 0.1034

# FK: the reference is off by at most 8.3e-16 m (position) and 2.4e-9 (rotation entries)
# over the 42 graded configurations; the nearest wrong answer of the fixtures (no TCP
# offset) is off by 0.1034 m: 1e-6 keeps a factor of 400 to the reference.
FK_TOLERANCE = 1e-6
# Jacobians with eps = 1e-6: the reference is off by at most 3.3e-10 (TCP position, 200
# random configurations; 4.0e-11 and 2.8e-11 on the two test functions); a one-sided
# difference by at least 1.0e-7 (TCP, same 200) and 1.0e-6 / 1.0e-6 on the test
# functions. 1e-8 keeps a factor of 30 to the reference and 10 to the one-sided error.
JACOBIAN_TOLERANCE = 1e-8
# Gravity: the reference matches MuJoCo's bias forces to 1.4e-14 N m at the 20 graded
# configurations; leaving out the lightest body (a finger, 15 g) costs 2.5e-2 N m or more.
GRAVITY_TOLERANCE = 1e-6
# Holding still: the reference drifts at most 1.0e-6 rad in 1 s (both starts); without
# one finger's 15 g the arm drifts 2.0e-2 rad or more, with 1 % too little torque 5.4e-2.
DRIFT_TOLERANCE = 1e-3
# 1 s of simulation is 1000 calls per start: each is a round trip to the student worker,
# which under load costs milliseconds (2000 calls took over 10 s with 4 agents on 2 cores)
HOLD_SECONDS = 1.0


def _exceeds(value: float, allowed: float) -> str:
    """``value`` with enough digits that it never reads as ``allowed`` (which it exceeds)."""
    for digits in range(4, 18):
        text = f"{value:.{digits}g}"
        if text != f"{allowed:.{digits}g}":
            return text
    return repr(value)


@pytest.fixture
def warmup():
    """The implementation being graded (``LABKIT_SUBMISSION``)."""
    return labkit.exercise("warmup")


@pytest.fixture
def arm():
    """The grader's own arm: the reference, never passed to the submission."""
    return labkit.load_arm("empty")


def _student_arm(actuation: str = "position") -> labkit.FrankaArm:
    """A fresh arm for the submission, without the library's gravity shortcut."""
    student = labkit.load_arm("empty", actuation=actuation)

    def forbidden(q):
        raise AssertionError(
            "gravity_compensation must compute the torques from the masses and COM Jacobians, "
            "not call arm.gravity_torques"
        )

    student.gravity_torques = forbidden
    return student


def _configurations(arm: labkit.FrankaArm, seed: int, count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [arm.random_configuration(rng) for _ in range(count)]


def _near_limits(arm: labkit.FrankaArm, seed: int, count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    span = arm.upper - arm.lower
    return [arm.lower + span * rng.choice([0.01, 0.99], size=7) for _ in range(count)]


# ----------------------------------------------------------------- panda_fk
def _reference_pose(arm: labkit.FrankaArm, q: np.ndarray) -> np.ndarray:
    """MuJoCo's ``ee`` site pose in the frame of ``link0`` as a (4, 4) transform."""
    pos, rot = arm.fk(q)
    base_pos, base_rot = arm.body_pose(q, "link0")
    pose = np.eye(4)
    pose[:3, :3] = base_rot.T @ rot
    pose[:3, 3] = base_rot.T @ (pos - base_pos)
    return pose


def _classic_dh_pose(q: np.ndarray) -> np.ndarray:
    """The pose a chain in the *classic* DH order gives with the Panda's modified table."""

    def screw(axis: int, angle: float, shift: float) -> np.ndarray:
        # rotation about, then translation along, the x (axis 0) or z (axis 2) axis
        c, s = np.cos(angle), np.sin(angle)
        i, j = (1, 2) if axis == 0 else (0, 1)
        out = np.eye(4)
        out[[i, i, j, j], [i, j, i, j]] = c, -s, s, c
        out[axis, 3] = shift
        return out

    pose = np.eye(4)
    for (a, d, alpha), theta in zip(PANDA_DH, q, strict=True):
        pose = pose @ screw(2, theta, d) @ screw(0, alpha, a)
    return pose @ screw(2, HAND_ANGLE, FLANGE_OFFSET) @ screw(2, 0.0, TCP_OFFSET)


def _fk_mistake(q: np.ndarray, got: np.ndarray, expected: np.ndarray) -> str:
    """A hint for the common mistakes, judged from the error (empty if none fits)."""
    relative = expected[:3, :3].T @ got[:3, :3]
    about_z = abs(relative[2, 2] - 1) < 1e-6
    angle = np.degrees(np.arctan2(relative[1, 0], relative[0, 0]))
    # the error of the position along the TCP z axis, and what is left of it across that axis
    error = expected[:3, 3] - got[:3, 3]
    along = float(error @ expected[:3, 2])
    across = np.linalg.norm(error - along * expected[:3, 2])
    missing = {
        TCP_OFFSET: "the TCP offset",
        FLANGE_OFFSET: "the flange offset",
        FLANGE_OFFSET + TCP_OFFSET: "the flange and the TCP offsets",
    }
    for length, what in missing.items():
        if across < 1e-6 and abs(along - length) < 1e-6:
            return f" The position is {length:g} m short along the TCP z axis: is {what} missing?"
    if np.allclose(got, _classic_dh_pose(q), atol=1e-6):
        return (
            " Your pose is what the classic (distal) DH convention gives with this table, but the"
            " Panda's parameters are in the modified (proximal, Craig) convention: revisit the"
            " order of the four elementary transforms of a joint."
        )
    if about_z and abs(abs(angle) - 45) < 1e-3:
        return " The rotation is off by 45° about the TCP z axis: check the hand's rotation."
    if about_z and abs(abs(angle) - 90) < 1e-3:
        return (
            " The rotation is off by 90° about the TCP z axis: check the sign of the hand's"
            " rotation."
        )
    return ""


def _check_fk(warmup, arm: labkit.FrankaArm, configurations: list[np.ndarray]) -> None:
    for q in configurations:
        got = returned_array(warmup.panda_fk(q.copy()), "panda_fk", (4, 4))
        expected = _reference_pose(arm, q)
        position_error = np.linalg.norm(got[:3, 3] - expected[:3, 3])
        rotation_error = np.abs(got[:3, :3] - expected[:3, :3]).max()
        if position_error >= FK_TOLERANCE:
            raise AssertionError(
                f"at q = {fmt(q)} the TCP position is off by "
                f"{_exceeds(position_error, FK_TOLERANCE)} m (allowed {FK_TOLERANCE:g} m; "
                f"expected {fmt(expected[:3, 3])}, got {fmt(got[:3, 3])})."
                + _fk_mistake(q, got, expected)
            )
        if rotation_error >= FK_TOLERANCE:
            raise AssertionError(
                f"at q = {fmt(q)} the TCP rotation is off (largest entry error "
                f"{_exceeds(rotation_error, FK_TOLERANCE)}, allowed {FK_TOLERANCE:g})."
                + _fk_mistake(q, got, expected)
            )


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_fk_homogeneous_transform(warmup, arm):
    """panda_fk returns a homogeneous transform"""
    for q in (arm.home, np.zeros(7)):
        pose = returned_array(warmup.panda_fk(q.copy()), "panda_fk", (4, 4))
        assert np.allclose(pose[3], [0, 0, 0, 1], atol=1e-12), (
            f"the last row of a homogeneous transform is [0, 0, 0, 1]; panda_fk gave {fmt(pose[3])}"
        )
        rotation = pose[:3, :3]
        assert (
            np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) and np.linalg.det(rotation) > 0
        ), (
            f"the top-left 3 x 3 block of panda_fk(q) at q = {fmt(q)} is not a rotation matrix "
            "(its columns must be orthonormal and its determinant +1)"
        )


@pytest.mark.points(3)
@pytest.mark.time_limit(10)
def test_fk_matches_mujoco(warmup, arm):
    """panda_fk matches MuJoCo's TCP pose at 22 configurations"""
    _check_fk(warmup, arm, [np.zeros(7), arm.home, *_configurations(arm, seed=0, count=20)])


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_fk_hidden_configurations(warmup, arm):
    """panda_fk matches MuJoCo's TCP pose near the joint limits"""
    _check_fk(
        warmup, arm, _near_limits(arm, seed=10, count=10) + _configurations(arm, seed=11, count=10)
    )


# ------------------------------------------------------- numerical_jacobian
def _tracked(f, n: int, calls: list):
    """``f`` that records its calls and insists on (n,) arrays (what the docstring promises)."""

    def wrapped(x):
        assert isinstance(x, np.ndarray) and x.shape == (n,), (
            f"numerical_jacobian must call f with ({n},) arrays, got {type(x).__name__} "
            f"of shape {getattr(x, 'shape', None)}"
        )
        calls.append(np.array(x, dtype=float))
        return f(np.array(x, dtype=float))

    return wrapped


def _check_calls(calls: list[np.ndarray], q: np.ndarray) -> None:
    """Every evaluation of f steps one coordinate of q at most: a q stepped in place and not
    put back shows here, column after column (a few ulps of drift are let through; the q
    left at the end is :func:`_check_kept`'s)."""
    for x in calls:
        moved = np.flatnonzero(np.abs(x - q) > 1e-12)
        if len(moved) > 1:
            raise AssertionError(
                f"numerical_jacobian called f at a point that differs from q = {fmt(q)} in "
                f"coordinates {', '.join(str(i) for i in moved)} (by "
                f"{', '.join(f'{x[i] - q[i]:+.3g}' for i in moved)}):"
                " each evaluation should move one coordinate of q and leave the others as they"
                " are. Is q changed in place and not put back?"
            )


def _check_kept(given, q: np.ndarray) -> None:
    """The q numerical_jacobian was given is as it was (in place changes of an array argument
    come back from the student worker, so this holds isolated and in-process alike)."""
    if isinstance(given, np.ndarray) and not np.array_equal(given, q):
        moved = np.flatnonzero(given != q)
        raise AssertionError(
            f"numerical_jacobian changed the q it was given (coordinates "
            f"{', '.join(str(i) for i in moved)}, by "
            f"{', '.join(f'{given[i] - q[i]:+.3g}' for i in moved)}): q must stay as it is;"
            " step a copy of it"
        )


def _jacobian_mistake(f, q: np.ndarray, got: np.ndarray, expected: np.ndarray, step: float) -> str:
    """A hint for the common mistakes of a numerical Jacobian (empty if none fits)."""
    for direction in (1, -1):
        if np.abs(got - difference_quotient(f, q, step, direction)).max() < JACOBIAN_TOLERANCE:
            return (
                " It matches a one-sided difference: a one-sided difference is only first-order"
                " accurate (its error shrinks only in proportion to the step); revisit the"
                " central difference."
            )
    scale = float(np.sum(got * expected) / max(np.sum(expected * expected), 1e-300))
    proportional = np.abs(got - scale * expected).max() < 1e-6 * max(1.0, np.abs(expected).max())
    if proportional and abs(scale) > 1e-9 and abs(scale - 1) > 1e-3:
        times = "twice" if abs(scale - 2) < 1e-3 else f"{scale:.3g} times"
        return (
            f" Every entry is {times} what it should be: the points whose values you difference"
            " and the distance you divide by do not agree; both come from the eps you are given."
        )
    return ""


def _check_jacobian(
    warmup, f, q: np.ndarray, expected: np.ndarray, label: str, eps: float | None = None, given=None
) -> np.ndarray:
    calls: list = []
    keywords = {} if eps is None else {"eps": eps}
    given = q.copy() if given is None else given
    got = returned_array(
        warmup.numerical_jacobian(_tracked(f, len(q), calls), given, **keywords),
        "numerical_jacobian",
        expected.shape,
    )
    _check_calls(calls, q)
    _check_kept(given, q)
    error = np.abs(got - expected).max()
    mistake = _jacobian_mistake(f, q, got, expected, 1e-6 if eps is None else eps)
    assert error < JACOBIAN_TOLERANCE, (
        f"the Jacobian of {label} at q = {fmt(q)} is off by up to "
        f"{_exceeds(error, JACOBIAN_TOLERANCE)} (allowed {JACOBIAN_TOLERANCE:g}).{mistake} "
        f"Expected\n{fmt(expected, 8)}\ngot\n{fmt(got, 8)}"
    )
    return got


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_jacobian_shape_and_values(warmup):
    """numerical_jacobian of a function from R^4 to R^3"""

    def f(x):
        return np.array([x[0] * x[1], np.sin(x[2]), x[0] + x[3] ** 2])

    x = np.array([0.3, -0.7, 1.1, 0.5])
    expected = np.array(
        [[x[1], x[0], 0, 0], [0, 0, np.cos(x[2]), 0], [1, 0, 0, 2 * x[3]]],
    )
    _check_jacobian(warmup, f, x, expected, "f(x) = (x0 x1, sin x2, x0 + x3²)")


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_jacobian_of_fk(warmup, arm):
    """numerical_jacobian of the TCP position matches MuJoCo's Jacobian"""
    for q in _configurations(arm, seed=2, count=5):
        expected = arm.jacobian(q)[:3]
        _check_jacobian(warmup, lambda x: arm.fk(x)[0], q, expected, "the TCP position")


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_jacobian_central_differences(warmup):
    """numerical_jacobian uses central differences with the step eps"""

    def cubes(x):
        return np.array([x[0] ** 3, x[1] ** 3, x[0] ** 3 + 2 * x[1] ** 3])

    x, eps = np.array([0.8, -1.3]), 1e-3
    exact = np.array([[3 * x[0] ** 2, 0], [0, 3 * x[1] ** 2], [3 * x[0] ** 2, 6 * x[1] ** 2]])
    # The central difference of x³ with a step h is exactly 3x² + h²: with eps = 1e-3 it
    # differs from the derivative by 1e-6 in this pattern, which the reference reproduces
    # to 1.4e-12; a step of 1e-5 instead of eps is 2.0e-6 away, a one-sided one 7.8e-3.
    pattern = np.array([[1, 0], [0, 1], [1, 2]])
    central = exact + eps**2 * pattern
    calls: list = []
    given = x.copy()
    got = returned_array(
        warmup.numerical_jacobian(_tracked(cubes, 2, calls), given, eps=eps),
        "numerical_jacobian",
        (3, 2),
    )
    _check_calls(calls, x)
    _check_kept(given, x)
    error = np.abs(got - central).max()
    if error < JACOBIAN_TOLERANCE:
        return
    mistake = _jacobian_mistake(cubes, x, got, central, eps)
    implied = np.sqrt(max(got[0, 0] - exact[0, 0], 0.0))  # the step h of a central difference
    if not mistake and np.abs(got - (exact + implied**2 * pattern)).max() < JACOBIAN_TOLERANCE:
        # below a step of 1e-4 (h² = 1e-8) the step cannot be told from round-off here
        size = (
            f"of about {implied:.1g}, not"
            if implied**2 > JACOBIAN_TOLERANCE
            else "much smaller than"
        )
        mistake = (
            f" It is a central difference, but with a step {size} the eps you are given"
            f" ({eps:g}): step by eps to each side."
        )
    raise AssertionError(
        f"with eps = {eps:g} the result differs from the central difference by "
        f"{_exceeds(error, JACOBIAN_TOLERANCE)} (allowed {JACOBIAN_TOLERANCE:g}).{mistake}"
        f" Expected\n{fmt(central, 8)}\ngot\n{fmt(got, 8)}"
    )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_jacobian_hidden_tall(warmup):
    """numerical_jacobian of a function from R^1 to R^5, with q given as a list"""

    def f(x):
        return np.array([np.cos(x[0]), np.sin(x[0]), x[0], x[0] ** 2, np.exp(x[0])])

    x = 0.4
    expected = np.array([[-np.sin(x)], [np.cos(x)], [1.0], [2 * x], [np.exp(x)]])
    _check_jacobian(
        warmup,
        f,
        np.array([x]),
        expected,
        "a function from R^1 to R^5 (q given as a list)",
        given=[x],
    )


# ----------------------------------------------------- gravity_compensation
def _state(robot) -> dict[str, np.ndarray]:
    """What a call may change on a robot and what comes back to the grader's copy of it
    from the student worker: the simulation state of ``data`` and the model's changeable
    fields (``labkit.robots.snapshots``), plus the joint angles ``arm.q``."""
    data, model = robot.data, robot.model
    fields = {f"arm.data.{name}": getattr(data, name) for name in DATA_FIELDS}
    fields.update({f"arm.model.{name}": getattr(model, name) for name in MODEL_FIELDS})
    fields["arm.model.opt.gravity"] = model.opt.gravity
    fields["arm.model.opt.timestep"] = model.opt.timestep
    fields["arm.data.time"] = data.time
    fields["arm.q"] = robot.q
    return {name: np.array(value, dtype=float, copy=True) for name, value in fields.items()}


def _check_unchanged(before: dict[str, np.ndarray], student: labkit.FrankaArm) -> None:
    after = _state(student)
    changed = [name for name in before if not np.array_equal(before[name], after[name])]
    if changed:
        raise AssertionError(
            f"gravity_compensation changed {', '.join(changed)}: arm.data is the simulation"
            " state of the arm it is given and must stay as it was; do the computation on"
            " scratch_data(arm)"
        )


def _gravity_without(arm: labkit.FrankaArm, q: np.ndarray, bodies: tuple[str, ...]) -> np.ndarray:
    """MuJoCo's gravity torques with the mass of ``bodies`` left out."""
    ids = [arm.model.body(name).id for name in bodies]
    masses = arm.model.body_mass[ids].copy()
    try:
        arm.model.body_mass[ids] = 0.0
        return arm.gravity_torques(q)
    finally:
        arm.model.body_mass[ids] = masses


def _gravity_mistake(arm: labkit.FrankaArm, q: np.ndarray, got: np.ndarray, expected) -> str:
    """A hint for the common mistakes, judged from the torques (empty if none fits)."""
    if np.abs(got + expected).max() < GRAVITY_TOLERANCE:
        return " The sign is flipped: these torques would pull the arm down twice as hard."
    moving = [arm.model.body(b).name for b in range(2, arm.model.nbody)]  # link1 … fingers
    groups = [("hand", "left_finger", "right_finger"), ("left_finger", "right_finger")]
    for bodies in [*groups, *((name,) for name in moving)]:
        if np.abs(got - _gravity_without(arm, q, bodies)).max() < GRAVITY_TOLERANCE:
            return (
                f" They are the torques without the weight of {' and '.join(bodies)}: count every"
                " body that moves with the arm (links, hand and fingers)."
            )
    return ""


def _check_gravity(warmup, arm: labkit.FrankaArm, configurations: list[np.ndarray]) -> None:
    student = _student_arm()
    for q in configurations:
        before = _state(student)
        got = returned_array(
            warmup.gravity_compensation(student, q.copy()), "gravity_compensation", (7,)
        )
        _check_unchanged(before, student)
        expected = arm.gravity_torques(q)
        error = np.abs(got - expected).max()
        if error >= GRAVITY_TOLERANCE:
            raise AssertionError(
                f"at q = {fmt(q)} the torques are off by up to "
                f"{_exceeds(error, GRAVITY_TOLERANCE)} N m (allowed {GRAVITY_TOLERANCE:g} N m; "
                f"expected {fmt(expected)}, got {fmt(got)})."
                + _gravity_mistake(arm, q, got, expected)
            )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_gravity_matches_mujoco(warmup, arm):
    """gravity_compensation matches MuJoCo's gravity torques and leaves arm.data alone"""
    _check_gravity(warmup, arm, [arm.home, *_configurations(arm, seed=3, count=10)])


def _free_configuration(arm: labkit.FrankaArm, seed: int) -> np.ndarray:
    """A random configuration with a margin from collisions (contacts would move the arm)."""
    rng = np.random.default_rng(seed)
    while True:
        q = arm.random_configuration(rng)
        floor = [
            d.distance
            for d in arm.distances(q, obstacles=["floor"])
            if d.robot_body not in ("link0", "link1")
        ]
        if not arm.in_collision(q) and min(floor) > 0.05:
            return q


@pytest.mark.points(3)
@pytest.mark.time_limit(20)
def test_gravity_holds_arm_still(warmup):
    """the torque-controlled arm stays where it is for 1 s under gravity_compensation"""
    sim = labkit.load_arm("empty", actuation="torque")
    student = _student_arm("torque")
    home = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_KEY, "home")
    steps = round(HOLD_SECONDS / sim.model.opt.timestep)
    for start in (sim.home, _free_configuration(sim, seed=4)):
        mujoco.mj_resetDataKeyframe(sim.model, sim.data, home)
        sim.set_q(start)
        for step in range(steps):
            torque = returned_array(
                warmup.gravity_compensation(student, sim.q), "gravity_compensation", (7,)
            )
            sim.data.ctrl[:7] = torque
            mujoco.mj_step(sim.model, sim.data)
            drift = np.abs(sim.q - start)
            assert drift.max() < DRIFT_TOLERANCE, (
                f"starting at rest at q = {fmt(start)}, joint {int(drift.argmax()) + 1} moved "
                f"{_exceeds(drift.max(), DRIFT_TOLERANCE)} rad within "
                f"{(step + 1) * sim.model.opt.timestep:.3f} s (allowed: {DRIFT_TOLERANCE:g} rad"
                f" in {HOLD_SECONDS:g} s): the torques do not hold the arm"
            )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_gravity_hidden_configurations(warmup, arm):
    """gravity_compensation matches MuJoCo's gravity torques near the joint limits"""
    stretched = np.array([0.0, 1.5, 0.0, -0.1, 0.0, 1.6, 0.0])
    _check_gravity(warmup, arm, [stretched, *_near_limits(arm, seed=12, count=8)])
