"""Drake's ``KinematicTrajectoryOptimization`` on a labkit Franka ``TrajectoryProblem``: a peer
for ``benchmarks/trajopt.py``.

The programme (Drake's, not the lab's transcription)
----------------------------------------------------
The path is a clamped B-spline ``r(s) = Σ_i B_i(s) c_i``, ``s ∈ [0, 1]``, of order 4 (cubic)
with ``control_points`` control points ``c_i ∈ R⁷``, and the trajectory is
``q(t) = r(t / T)`` with the duration ``T`` fixed to ``problem.duration``. Drake's
``KinematicTrajectoryOptimization`` writes, over the ``c_i``:

    minimise    Σ_i ‖c_{i+1} − c_i‖²                       (AddPathEnergyCost)
    subject to  r(0) = start,  ṙ(0) = ṙ(1) = 0             (rest to rest)
                lower ≤ c_i ≤ upper                        (AddPositionBounds)
                |q̇| ≤ velocity limits                       (AddVelocityBounds)
                hand position at s = 1 in the goal box, shrunk by ``goal_inset``
                angle(hand z, goal axis) ≤ angle − ``goal_inset`` rad  at s = 1
                |M q̈ + c − τ_passive| ≤ (1 − torque_margin) τ_max  at the knot times
                                                           (AddEffortBoundsAtNormalizedTimes)
                signed distance of every collision pair ≥ ``margin`` at ``samples``
                points per knot interval (MinimumDistanceLowerBoundConstraint)

The position and velocity bounds hold for all ``t`` (the convex hull property of
B-splines, Drake applies them to the control points); the goal, torque and clearance
constraints only at their sample points. The torque rates of the lab's model have no Drake
counterpart and are left to the duration. The knots ``q_k = q(t_k)``, ``t_k = k·T/N``, are the
answer handed to :func:`labkit.trajopt.verify_trajectory`.

The model
---------
The arm and its scene are the lab's own MJCF (``labkit.robots.scenes.scene_spec`` of the
recipe ``labkit.load_arm`` recorded), flattened by ``MjSpec.to_xml`` and converted in memory
(:func:`converted_mjcf`) for Drake's MuJoCo parser, which reads the kinematics, inertias,
armature, damping and primitive geoms: the fingers are welded at their current opening
(their slide joints, coupling equality and actuator removed), the floor plane becomes a
10 m × 10 m × 1 m box under ``z = 0`` (Drake has no signed distance between a half space and
a capsule), the position servos become torque motors with the problem's torque limits, and
what Drake ignores with a warning (sites, cameras, lights, textures, ``contype``) is dropped.
Drake's collision filter is then set to MuJoCo's own (:func:`_mujoco_robot_pairs`: the
contact bits, the weld and parent filters and the ``<exclude>`` list).

Usage: python benchmarks/drake_peer.py [--scenes table_clutter shelf narrow_passage]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path as FilePath

import mujoco
import numpy as np

try:  # Drake is an optional peer (the `bench` extra): everything else works without it
    import pydrake  # noqa: F401

    DRAKE_MISSING: str | None = None
except ImportError:
    DRAKE_MISSING = (
        "the Drake peer needs pydrake, which is not installed "
        "(pip install drake, or the project's `bench` extra)"
    )

ROOT = FilePath(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # `solutions` is not an installed package

from labkit.robots.scenes import scene_spec  # noqa: E402
from labkit.trajopt.problem import TrajectoryProblem  # noqa: E402

__all__ = [
    "DRAKE_MISSING",
    "DrakeResult",
    "DrakeScene",
    "converted_mjcf",
    "drake_scene",
    "solve_with_drake",
]

#: MJCF elements Drake's parser ignores (with a warning) or that the conversion replaces
_DROPPED_TAGS = (
    "keyframe",
    "equality",
    "actuator",
    "visual",
    "sensor",
    "light",
    "camera",
    "texture",
    "site",
    "option",
)
_DROPPED_ATTRIBUTES = ("contype", "conaffinity", "actuatorfrcrange")
#: bodies whose distance to the environment does not depend on the configuration
_FIXED_DISTANCE_BODIES = ("link0", "link1")
#: the half thickness of the box that stands in for a floor plane, m
_FLOOR_HALF_THICKNESS = 0.5


def _require_drake() -> None:
    if DRAKE_MISSING is not None:
        raise ImportError(DRAKE_MISSING)


# ------------------------------------------------------------------ the model
def _number_list(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def converted_mjcf(arm) -> str:
    """The MJCF of ``arm``'s scene as Drake's MuJoCo parser should read it (module docstring).

    ``arm`` must come from ``labkit.load_arm`` (its recipe names the scene and obstacles);
    the fingers are welded at their opening in ``arm.data``.
    """
    recipe = getattr(arm, "_recipe", None)
    if recipe is None:
        raise ValueError(
            "the Drake peer rebuilds the scene's MJCF from how the arm was loaded: pass a "
            "problem whose arm comes from labkit.load_arm(scene, obstacles)"
        )
    spec = scene_spec("franka", recipe.scene, recipe.obstacles, recipe.actuation)
    root = ElementTree.fromstring(spec.to_xml())
    model = arm.model
    for element in root.iter():
        for child in list(element):
            if child.tag in _DROPPED_TAGS:
                element.remove(child)
        for key in _DROPPED_ATTRIBUTES:
            element.attrib.pop(key, None)
        if element.tag == "geom" and element.get("type") == "plane":
            if element.get("quat") or element.get("zaxis") or element.get("axisangle"):
                raise ValueError("the Drake peer only converts horizontal floor planes")
            x, y, z = (float(v) for v in element.get("pos", "0 0 0").split())
            element.set("type", "box")
            element.set("size", f"10 10 {_FLOOR_HALF_THICKNESS}")
            element.set("pos", _number_list([x, y, z - _FLOOR_HALF_THICKNESS]))
    for body in root.iter("body"):
        for joint in body.findall("joint"):
            if joint.get("name", "").startswith("finger_joint"):
                j = model.joint(joint.get("name")).id
                b = int(model.jnt_bodyid[j])
                opening = float(arm.data.qpos[model.jnt_qposadr[j]])
                shift = np.zeros(3)
                mujoco.mju_rotVecQuat(shift, model.jnt_axis[j] * opening, model.body_quat[b])
                body.set("pos", _number_list(model.body_pos[b] + shift))
                body.remove(joint)
    motors = ElementTree.SubElement(root, "actuator")
    for name in arm.joint_names:
        limit = float(arm.torque_limits[arm.joint_names.index(name)])
        ElementTree.SubElement(
            motors,
            "motor",
            name=name,
            joint=name,
            ctrllimited="true",
            ctrlrange=f"{-limit} {limit}",
        )
    return ElementTree.tostring(root, encoding="unicode")


def _mujoco_robot_pairs(arm) -> set[tuple[str, str]]:
    """The robot geom pairs (names, sorted) that MuJoCo's collision pass may report: their
    ``contype``/``conaffinity`` bits match, they are on different weld groups, neither weld
    group is the other's parent (unless one is the world's) and the bodies are not on the
    ``<exclude>`` list (MuJoCo's filters, ``engine_collision_driver.c``). Every robot–robot
    contact MuJoCo reported at 20 000 random configurations (34 pairs) is one of these 62."""
    model = arm.model
    weld, parent = model.body_weldid, model.body_parentid
    excluded = set(model.exclude_signature.tolist())
    parent_filter = not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
    geoms = [int(g) for g in arm.robot_geoms]
    pairs = set()
    for i, g1 in enumerate(geoms):
        for g2 in geoms[i + 1 :]:
            if not (
                model.geom_contype[g1] & model.geom_conaffinity[g2]
                or model.geom_contype[g2] & model.geom_conaffinity[g1]
            ):
                continue
            b1, b2 = int(model.geom_bodyid[g1]), int(model.geom_bodyid[g2])
            w1, w2 = int(weld[b1]), int(weld[b2])
            if w1 == w2:
                continue
            if parent_filter and w1 and w2 and (w1 == weld[parent[w2]] or w2 == weld[parent[w1]]):
                continue
            if (min(b1, b2) << 16) + max(b1, b2) in excluded:
                continue
            pairs.add(tuple(sorted((model.geom(g1).name, model.geom(g2).name))))
    return pairs


@dataclass(eq=False)
class DrakeScene:
    """Drake's plant and scene graph of one arm's scene, and what the constraints need."""

    diagram: object
    plant: object
    scene_graph: object
    context: object
    plant_context: object
    hand: object  # the Drake frame of the body the ``ee`` site is on
    ee_offset: np.ndarray  # the site's position in that frame (3,)
    ee_axis: np.ndarray  # the site's z axis in that frame (3,)
    filtered_pairs: int  # robot geom pairs Drake would check and MuJoCo does not
    build_seconds: float


def drake_scene(arm) -> DrakeScene:
    """Parse :func:`converted_mjcf` of ``arm`` into a ``MultibodyPlant`` with a ``SceneGraph``
    and give it MuJoCo's collision filter (module docstring)."""
    _require_drake()
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Role
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    started = time.perf_counter()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    Parser(plant).AddModelsFromString(converted_mjcf(arm), "xml")
    plant.Finalize()
    if plant.num_positions() != 7:
        raise ValueError(f"the converted model has {plant.num_positions()} positions, not 7")

    inspector = scene_graph.model_inspector()
    robot = set(arm.geom_names(arm.robot_geoms))
    ids = {
        inspector.GetName(g).split("::")[-1]: g
        for g in inspector.GetGeometryIds(
            GeometrySet(inspector.GetAllGeometryIds()), Role.kProximity
        )
    }
    missing = sorted(robot - set(ids))
    if missing:
        raise ValueError(f"Drake's parse of the scene lost the robot geoms {missing}")
    allowed = _mujoco_robot_pairs(arm)
    declaration = CollisionFilterDeclaration()
    names = sorted(robot)
    filtered = 0
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if (a, b) not in allowed:
                declaration.ExcludeBetween(GeometrySet(ids[a]), GeometrySet(ids[b]))
                filtered += 1
    # link1's capsule lies on joint 1's axis: 5 mm above the floor in every configuration,
    # so a clearance margin above 5 mm could never hold against the world (the clearance of
    # labkit.trajopt.report leaves link0 and link1 out for the same reason)
    world = GeometrySet(plant.GetCollisionGeometriesForBody(plant.world_body()))
    for body in _FIXED_DISTANCE_BODIES:
        geoms = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(body))
        declaration.ExcludeBetween(GeometrySet(geoms), world)
    scene_graph.collision_filter_manager().Apply(declaration)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)

    model = arm.model
    site = model.site("ee").id
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, model.site_quat[site])
    hand = plant.GetBodyByName(model.body(int(model.site_bodyid[site])).name).body_frame()
    return DrakeScene(
        diagram,
        plant,
        scene_graph,
        context,
        plant_context,
        hand,
        model.site_pos[site].copy(),
        rotation.reshape(3, 3)[:, 2].copy(),
        filtered,
        time.perf_counter() - started,
    )


# ------------------------------------------------------------------ the solve
@dataclass(frozen=True, eq=False)
class DrakeResult:
    """What :func:`solve_with_drake` found.

    ``positions`` (N+1, 7) are the B-spline at the problem's knot times; ``success`` and
    ``status`` are the solver's own verdict (SNOPT's info code or IPOPT's status), not the
    grader's; ``build_seconds`` covers parsing the scene and writing the programme,
    ``solve_seconds`` the solver alone.
    """

    positions: np.ndarray
    success: bool
    status: str
    solver: str
    build_seconds: float
    solve_seconds: float
    control_points: int
    constraints: int
    rounds: int  # 2 where the torque bounds were added after a first solve without

    @property
    def seconds(self) -> float:
        """Build and solve together, s."""
        return self.build_seconds + self.solve_seconds


def _basis_matrix(basis, times: np.ndarray) -> np.ndarray:
    """``A[k, i] = B_i(times[k])`` of a Drake ``BsplineBasis``."""
    return np.array(
        [[basis.EvaluateBasisFunctionI(i, float(t)) for i in range(basis.num_basis_functions())]
         for t in times]
    )  # fmt: skip


def _initial_spline(problem: TrajectoryProblem, initial, control_points: int, order: int):
    """The B-spline whose control points fit the knots ``initial`` best in least squares
    (the first pinned to the start); ``initial`` None: the arm held at the start."""
    from pydrake.math import BsplineBasis, KnotVectorType
    from pydrake.trajectories import BsplineTrajectory

    basis = BsplineBasis(
        order, control_points, KnotVectorType.kClampedUniform, 0.0, problem.duration
    )
    if initial is None:
        points = np.tile(problem.start, (control_points, 1))
    else:
        knots = problem.check_positions(initial, "initial")
        fit = _basis_matrix(basis, problem.times)
        points = np.linalg.lstsq(fit, knots, rcond=None)[0]
        points[0] = problem.start
        points = np.clip(points, problem.lower, problem.upper)
    return BsplineTrajectory(basis, [p.reshape(7, 1) for p in points])


@dataclass(frozen=True)
class _Settings:
    control_points: int
    margin: float
    samples: int
    torque_margin: float
    goal_inset: float
    solver: str
    max_iterations: int
    tolerance: float


@dataclass(frozen=True, eq=False)
class _Round:
    positions: np.ndarray
    spline: object
    success: bool
    status: str
    build_seconds: float
    solve_seconds: float
    constraints: int


def _solve_round(
    problem: TrajectoryProblem, scene: DrakeScene, guess, settings: _Settings, torques: bool
) -> _Round:
    """One ``KinematicTrajectoryOptimization`` (module docstring) from the B-spline ``guess``."""
    from pydrake.multibody.inverse_kinematics import (
        AngleBetweenVectorsConstraint,
        MinimumDistanceLowerBoundConstraint,
        PositionConstraint,
    )
    from pydrake.planning import KinematicTrajectoryOptimization
    from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

    started = time.perf_counter()
    plant, context = scene.plant, scene.plant_context
    trajopt = KinematicTrajectoryOptimization(guess)
    prog = trajopt.get_mutable_prog()
    trajopt.AddPathEnergyCost()
    trajopt.AddDurationConstraint(problem.duration, problem.duration)
    trajopt.AddPositionBounds(problem.lower, problem.upper)
    trajopt.AddVelocityBounds(-problem.velocity_limits, problem.velocity_limits)
    trajopt.AddPathPositionConstraint(problem.start, problem.start, 0.0)
    zeros = np.zeros(7)
    trajopt.AddPathVelocityConstraint(zeros, zeros, 0.0)
    trajopt.AddPathVelocityConstraint(zeros, zeros, 1.0)

    goal = problem.goal
    world = plant.world_frame()
    inset = np.minimum(settings.goal_inset, 0.5 * goal.half_extents)
    trajopt.AddPathPositionConstraint(
        PositionConstraint(
            plant, world, goal.lower + inset, goal.upper - inset, scene.hand, scene.ee_offset,
            context,
        ),
        1.0,
    )  # fmt: skip
    if goal.axis is not None:
        trajopt.AddPathPositionConstraint(
            AngleBetweenVectorsConstraint(
                plant, world, goal.unit_axis, scene.hand, scene.ee_axis, 0.0,
                max(goal.angle - settings.goal_inset, 0.5 * goal.angle), context,
            ),
            1.0,
        )  # fmt: skip
    if torques:
        limit = (1 - settings.torque_margin) * np.asarray(problem.torque_limits)
        trajopt.AddEffortBoundsAtNormalizedTimes(
            plant, np.linspace(0.0, 1.0, problem.knots + 1), -limit, limit, context
        )
    clearance = MinimumDistanceLowerBoundConstraint(plant, settings.margin, context, None, 0.01)
    for s in np.linspace(0.0, 1.0, problem.knots * settings.samples + 1):
        trajopt.AddPathPositionConstraint(clearance, float(s))

    options = SolverOptions()
    if settings.solver == "snopt":
        engine = SnoptSolver()
        options.SetOption(engine.id(), "Major iterations limit", settings.max_iterations)
        options.SetOption(engine.id(), "Major optimality tolerance", settings.tolerance)
    else:
        engine = IpoptSolver()
        options.SetOption(engine.id(), "max_iter", settings.max_iterations)
        options.SetOption(engine.id(), "tol", settings.tolerance)
        options.SetOption(engine.id(), "print_level", 0)
    build = time.perf_counter() - started

    started = time.perf_counter()
    result = engine.Solve(prog, None, options)
    solve = time.perf_counter() - started
    details = result.get_solver_details()
    code = f"info {details.info}" if settings.solver == "snopt" else f"status {details.status}"
    spline = trajopt.ReconstructTrajectory(result)
    times = np.minimum(problem.times, spline.end_time())
    return _Round(
        positions=np.array([spline.value(float(t)).ravel() for t in times]),
        spline=spline,
        success=bool(result.is_success()),
        status=f"{result.get_solution_result().name} ({code})",
        build_seconds=build,
        solve_seconds=solve,
        constraints=len(prog.GetAllConstraints()),
    )


def _whole(value, least: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
        raise ValueError(f"{what} must be a whole number >= {least}, got {value!r}")
    return int(value)


def solve_with_drake(
    problem: TrajectoryProblem,
    initial=None,
    *,
    control_points: int = 20,
    margin: float = 0.01,
    samples: int = 2,
    torques: str = "auto",
    torque_margin: float = 0.05,
    goal_inset: float = 1e-3,
    solver: str = "snopt",
    tolerance: float = 1e-6,
    max_iterations: int = 1000,
    scene: DrakeScene | None = None,
) -> DrakeResult:
    """Solve ``problem`` with Drake's ``KinematicTrajectoryOptimization`` (module docstring).

    ``initial``: knots (N+1, 7) the initial B-spline is fitted to (None: held at the start);
    ``margin``: the least signed distance, m, of every collision pair at ``samples`` points
    per knot interval (s = k/(N·samples)); ``torques``: ``"always"`` bounds the knot torques
    by ``(1 − torque_margin)`` of the limits in the programme, ``"never"`` leaves them out,
    ``"auto"`` solves without and again from that solution with them where a knot's torque
    (``problem.torques``, MuJoCo) is over that bound (Drake binds every torque constraint to
    every control point: 1 ms an evaluation, 20× the 101 clearance constraints together);
    ``goal_inset``: m inside the goal box and rad inside the approach cone; ``solver``:
    ``"snopt"`` or ``"ipopt"`` (both ship with pydrake), ``tolerance`` its optimality
    tolerance; ``scene``: a :func:`drake_scene` of ``problem.arm`` to reuse (its build
    time is then not counted).
    """
    _require_drake()
    if not isinstance(problem, TrajectoryProblem):
        raise ValueError(f"problem must be a TrajectoryProblem, got {type(problem).__name__}")
    if solver not in ("snopt", "ipopt"):
        raise ValueError(f"unknown solver {solver!r}; valid: snopt, ipopt")
    if torques not in ("auto", "always", "never"):
        raise ValueError(f"unknown torques {torques!r}; valid: auto, always, never")
    for value, what in ((margin, "margin"), (goal_inset, "goal_inset"), (tolerance, "tolerance")):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{what} must be a number >= 0, got {value!r}")
    if not (0 <= torque_margin < 1):
        raise ValueError(f"torque_margin must be a fraction in [0, 1), got {torque_margin!r}")
    settings = _Settings(
        control_points=_whole(control_points, 5, "control_points"),
        margin=float(margin),
        samples=_whole(samples, 1, "samples (points per knot interval)"),
        torque_margin=float(torque_margin),
        goal_inset=float(goal_inset),
        solver=solver,
        max_iterations=_whole(max_iterations, 1, "max_iterations"),
        tolerance=float(tolerance),
    )

    started = time.perf_counter()
    if scene is None:
        scene = drake_scene(problem.arm)
        build = scene.build_seconds
    else:
        build = 0.0
    guess = _initial_spline(problem, initial, settings.control_points, 4)
    build += time.perf_counter() - started
    rounds = [_solve_round(problem, scene, guess, settings, torques == "always")]
    if torques == "auto":
        bound = (1 - settings.torque_margin) * np.asarray(problem.torque_limits)
        if np.any(np.abs(problem.torques(rounds[0].positions)) > bound):
            rounds.append(_solve_round(problem, scene, rounds[0].spline, settings, True))
    last = rounds[-1]
    return DrakeResult(
        positions=last.positions,
        success=last.success,
        status=last.status,
        solver=solver,
        build_seconds=build + sum(r.build_seconds for r in rounds),
        solve_seconds=sum(r.solve_seconds for r in rounds),
        control_points=settings.control_points,
        constraints=last.constraints,
        rounds=len(rounds),
    )


# ---------------------------------------------------------------- the problems
def _resampled(waypoints: np.ndarray, count: int) -> np.ndarray:
    """``count`` configurations evenly spaced by arc length along a joint-space polyline."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    stations = np.linspace(0.0, arc[-1], count)
    return np.stack([np.interp(stations, arc, waypoints[:, j]) for j in range(7)], axis=1)


def franka_trajectory_problem(scene: str, duration_scale: float = 1.0, knots: int = 50):
    """(problem, goal configuration, resampled RRT-Connect path) for ``scene``'s notebook query.

    Until ``labkit.trajopt.franka`` names the problems: the goal is the query's goal hand
    pose (box ± 2 cm, approach cone 10°), the duration ``max(2 s, 1.5 s/rad × path length)``
    of the reference RRT-Connect + shortcut path (seed 0), resampled by arc length, times
    ``duration_scale``.
    """
    import labkit
    import solutions.planning as planning
    from labkit.planning import FRANKA_QUERIES, PlanningProblem
    from labkit.trajopt import GoalRegion

    arm = labkit.load_arm(scene)
    start, goal_q = (np.array(q) for q in FRANKA_QUERIES[scene])
    query = PlanningProblem.from_arm(arm, start, goal_q)
    path = planning.shortcut(
        query, planning.rrt_connect(query, np.random.default_rng(0)), np.random.default_rng(0)
    )
    warm = _resampled(np.asarray(path.waypoints, dtype=float), knots + 1)
    length = float(np.linalg.norm(np.diff(warm, axis=0), axis=1).sum())
    position, rotation = arm.fk(goal_q)
    goal = GoalRegion(position, np.full(3, 0.02), axis=rotation[:, 2], angle=math.radians(10))
    problem = TrajectoryProblem(
        arm, start, goal, duration_scale * max(2.0, 1.5 * length), knots=knots, name=scene
    )
    return problem, goal_q, warm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["table_clutter", "shelf", "narrow_passage"])
    parser.add_argument("--guesses", nargs="+", default=["cold", "line", "rrt"])
    parser.add_argument("--control-points", type=int, default=20)
    parser.add_argument("--solver", default="snopt", choices=("snopt", "ipopt"))
    parser.add_argument("--torques", default="auto", choices=("auto", "always", "never"))
    parser.add_argument("--tolerance", type=float, default=1e-6, help="the solver's optimality")
    parser.add_argument("--duration-scale", type=float, default=1.0, help="× each duration")
    args = parser.parse_args()
    if DRAKE_MISSING is not None:
        print(f"skipped: {DRAKE_MISSING}")
        return
    from labkit.trajopt import trajectory_report, verify_trajectory

    print(
        f"Drake KinematicTrajectoryOptimization ({args.solver}, {args.control_points} control "
        f"points, torques {args.torques}); the grader's verdict on the 51 knots. Guesses: cold "
        "= held at the start, line = the straight joint line to the query's goal, rrt = the "
        "reference RRT-Connect + shortcut path resampled by arc length"
    )
    print(
        f"{'scene':15} {'guess':5} {'parse s':>7} {'build s':>7} {'solve s':>7} {'rounds':>6} "
        f"{'solver says':36} {'rad':>5} {'mm':>5}  grader"
    )
    for name in args.scenes:
        problem, goal_q, warm = franka_trajectory_problem(name, args.duration_scale)
        scene = drake_scene(problem.arm)
        guesses = {"cold": None, "line": problem.straight_line(goal_q), "rrt": warm}
        for label in args.guesses:
            result = solve_with_drake(
                problem, guesses[label], control_points=args.control_points,
                solver=args.solver, torques=args.torques, tolerance=args.tolerance,
                scene=scene,
            )  # fmt: skip
            verdict = verify_trajectory(problem, result.positions)
            report = trajectory_report(problem, result.positions)
            said = "valid" if not verdict else f"{len(verdict)} problems: {verdict[0]}"
            print(
                f"{name:15} {label:5} {scene.build_seconds:7.2f} {result.build_seconds:7.2f} "
                f"{result.solve_seconds:7.2f} {result.rounds:6} {result.status[:36]:36} "
                f"{report.path_length:5.2f} {1000 * report.min_clearance:5.1f}  {said}",
                flush=True,
            )


if __name__ == "__main__":
    main()
