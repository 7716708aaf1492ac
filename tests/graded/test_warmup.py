"""Graded tests of the warm-up: ``panda_fk``, ``numerical_jacobian``, ``gravity_compensation``.

The reference values come from MuJoCo through :class:`labkit.FrankaArm`, which
is never handed to the submission: the submission gets arms of its own and
everything it returns is converted and checked by ``returned_array`` first.
All configurations come from fixed seeds.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import labkit
from labkit.grading.checks import fmt, returned_array

TCP_OFFSET = 0.1034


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


def _reference_pose(arm: labkit.FrankaArm, q: np.ndarray) -> np.ndarray:
    """MuJoCo's ``ee`` site pose in the frame of ``link0`` as a (4, 4) transform."""
    pos, rot = arm.fk(q)
    base_pos, base_rot = arm.body_pose(q, "link0")
    pose = np.eye(4)
    pose[:3, :3] = base_rot.T @ rot
    pose[:3, 3] = base_rot.T @ (pos - base_pos)
    return pose


def _fk_mistake(got: np.ndarray, expected: np.ndarray) -> str:
    """A hint for the common mistakes, judged from the error (empty if none fits)."""
    relative = expected[:3, :3].T @ got[:3, :3]
    about_z = abs(relative[2, 2] - 1) < 1e-6
    angle = np.degrees(np.arctan2(relative[1, 0], relative[0, 0]))
    flange = expected[:3, 3] - TCP_OFFSET * expected[:3, 2]
    if np.allclose(got[:3, 3], flange, atol=1e-6):
        return " The position is that of the hand frame: is the TCP offset missing?"
    if about_z and abs(abs(angle) - 45) < 1e-3:
        return " The rotation is off by 45° about the TCP z axis: check the hand's rotation."
    if about_z and abs(abs(angle) - 90) < 1e-3:
        return " The rotation is off by 90° about the TCP z axis: check the sign of the hand's rotation."
    return ""


def _check_fk(warmup, arm: labkit.FrankaArm, configurations: list[np.ndarray]) -> None:
    for q in configurations:
        got = returned_array(warmup.panda_fk(q.copy()), "panda_fk", (4, 4))
        expected = _reference_pose(arm, q)
        position_error = np.linalg.norm(got[:3, 3] - expected[:3, 3])
        rotation_error = np.abs(got[:3, :3] - expected[:3, :3]).max()
        assert position_error < 1e-6, (
            f"at q = {fmt(q)} the TCP position is off by {position_error:.3g} m "
            f"(expected {fmt(expected[:3, 3])}, got {fmt(got[:3, 3])}).{_fk_mistake(got, expected)}"
        )
        assert rotation_error < 1e-6, (
            f"at q = {fmt(q)} the TCP rotation is off (largest entry error {rotation_error:.3g})."
            f"{_fk_mistake(got, expected)}"
        )


# ----------------------------------------------------------------- panda_fk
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
            f"the top-left 3 x 3 block of panda_fk(q) at q = {fmt(q)} is not a rotation matrix (RᵀR ≠ I or det R < 0)"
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


def _check_jacobian(
    warmup, f, q: np.ndarray, expected: np.ndarray, tolerance: float, label: str, **kwargs
):
    calls: list = []
    given = q.copy()
    got = returned_array(
        warmup.numerical_jacobian(_tracked(f, len(q), calls), given, **kwargs),
        "numerical_jacobian",
        expected.shape,
    )
    assert np.array_equal(given, q), "numerical_jacobian must not modify q"
    error = np.abs(got - expected).max()
    assert error < tolerance, (
        f"the Jacobian of {label} at q = {fmt(q)} is off by up to {error:.3g} (allowed {tolerance:g}); "
        f"expected\n{fmt(expected)}\ngot\n{fmt(got)}"
    )
    return got, calls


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
    _check_jacobian(warmup, f, x, expected, 1e-6, "f(x) = (x0 x1, sin x2, x0 + x3²)")


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_jacobian_of_fk(warmup, arm):
    """numerical_jacobian of the TCP position matches MuJoCo's Jacobian"""
    for q in _configurations(arm, seed=2, count=5):
        expected = arm.jacobian(q)[:3]
        _check_jacobian(warmup, lambda x: arm.fk(x)[0], q, expected, 1e-6, "the TCP position")


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_jacobian_central_differences(warmup):
    """numerical_jacobian uses central differences with the step eps"""

    def cubes(x):
        return np.array([x[0] ** 3, x[1] ** 3, x[0] ** 3 + 2 * x[1] ** 3])

    x, eps = np.array([0.8, -1.3]), 1e-3
    # The central difference of x³ is exactly 3x² + eps²; a forward one adds 3 x eps.
    central = np.array(
        [[3 * x[0] ** 2, 0], [0, 3 * x[1] ** 2], [3 * x[0] ** 2, 6 * x[1] ** 2]]
    ) + eps**2 * np.array([[1, 0], [0, 1], [1, 2]])
    calls: list = []
    got = returned_array(
        warmup.numerical_jacobian(_tracked(cubes, 2, calls), x.copy(), eps=eps),
        "numerical_jacobian",
        (3, 2),
    )
    error = np.abs(got - central).max()
    assert error < 1e-8, (
        f"with eps = {eps:g} the result differs from the central difference by {error:.3g}: "
        "use (f(q + eps e_j) - f(q - eps e_j)) / (2 eps), with the eps you are given"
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
    got = returned_array(
        warmup.numerical_jacobian(_tracked(f, 1, []), [x]), "numerical_jacobian", (5, 1)
    )
    error = np.abs(got - expected).max()
    assert error < 1e-6, f"the Jacobian of a function from R^1 to R^5 is off by up to {error:.3g}"


# ----------------------------------------------------- gravity_compensation
def _check_gravity(warmup, arm: labkit.FrankaArm, configurations: list[np.ndarray]) -> None:
    student = _student_arm()
    for q in configurations:
        state = student.data.qpos.copy()
        got = returned_array(
            warmup.gravity_compensation(student, q.copy()), "gravity_compensation", (7,)
        )
        assert np.array_equal(student.data.qpos, state), (
            "gravity_compensation changed arm.data (the simulation state): work on scratch_data(arm)"
        )
        expected = arm.gravity_torques(q)
        error = np.abs(got - expected).max()
        hint = ""
        if np.allclose(got, -expected, atol=1e-6):
            hint = " The sign is flipped: these torques would pull the arm down twice as hard."
        assert error < 1e-6, (
            f"at q = {fmt(q)} the torques are off by up to {error:.3g} N m "
            f"(expected {fmt(expected)}, got {fmt(got)}).{hint}"
        )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_gravity_matches_mujoco(warmup, arm):
    """gravity_compensation matches MuJoCo's gravity torques"""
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
@pytest.mark.time_limit(30)
def test_gravity_holds_arm_still(warmup):
    """the torque-controlled arm stays where it is for 2 s under gravity_compensation"""
    sim = labkit.load_arm("empty", actuation="torque")
    student = _student_arm("torque")
    home = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_KEY, "home")
    steps = round(2.0 / sim.model.opt.timestep)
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
            assert drift.max() < 1e-3, (
                f"starting at rest at q = {fmt(start)}, joint {int(drift.argmax()) + 1} moved "
                f"{drift.max():.2g} rad within {(step + 1) * sim.model.opt.timestep:.3f} s (allowed: 1e-3 rad "
                "in 2 s): the torques do not hold the arm"
            )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(10)
def test_gravity_hidden_configurations(warmup, arm):
    """gravity_compensation matches MuJoCo's gravity torques near the joint limits"""
    stretched = np.array([0.0, 1.5, 0.0, -0.1, 0.0, 1.6, 0.0])
    _check_gravity(warmup, arm, [stretched, *_near_limits(arm, seed=12, count=8)])
