"""The Franka's sphere model in CasADi: symbolic forward kinematics and signed distances.

:class:`SymbolicArm` writes the same model as :class:`~labkit.geometry.arm_model.ArmSphereModel`
— the chain of :mod:`~labkit.geometry.chain`, the spheres of
:mod:`~labkit.geometry.spheres`, the scene's obstacles and the pairs MuJoCo checks —
as ``casadi.Function`` objects of the joint angles ``q`` (7,):

    x_b(q), R_b(q)            the chain's composition, in SX (symbolic_kinematics)
    c_s(q) = x_b(s) + R_b(s) p_s                       sphere centres
    g_so(q) = φ_o(c_s(q)) − r_s                        sphere s – obstacle o
    g_st(q) = ‖c_s(q) − c_t(q)‖ − r_s − r_t            sphere s – sphere t (self pairs)

with ``φ_o`` the exact signed distance function of obstacle ``o`` (the same numbers
as the numpy model, 7e-15 apart measured). Every Function maps over a trajectory in one call
(``Function.map``): a (7, T) matrix of knots gives a (K, T) matrix of clearances,
for ``casadi.Opti`` constraints or a CHOMP/STOMP cost.

**What a clearance proves.** ``φ_o`` is exact, not an approximation (its kinks and
their derivatives: :mod:`~labkit.geometry.symbolic_distance`): ``g(q) ≥ margin`` at a
configuration proves the sphere, and the robot geom it covers, at least ``margin`` away
from the obstacle there (the spheres contain the geoms). Between knots nothing is proved:
take a margin larger than the spheres travel between knots (:meth:`ArmSphereModel.motion_bound
<labkit.geometry.arm_model.ArmSphereModel.motion_bound>` of the step) or check the
segments (:meth:`ArmSphereModel.edge_free
<labkit.geometry.arm_model.ArmSphereModel.edge_free>`). Measured on the test problem
(the hand over a block, 10 knots, up to 17 cm of sphere travel per step): with
``clearance ≥ 1 cm`` MuJoCo found 6 of 180 in-between points colliding; with 2 cm
and 3 cm none, every segment certified free, and at 3 cm MuJoCo's closest approach
between knots was 2.2 cm.

Why SX: every expression is a few thousand scalar operations on seven inputs; SX
evaluates them in one flat virtual machine with no per-node overhead (MX graphs
were ~12× slower to evaluate in this project's CITO prototype) and differentiates
them exactly, so IPOPT gets exact Hessians. With ``casadi.Opti`` call the mapped
Functions on the ``opti.variable(7, T)`` and keep ``{"expand": False}``: they are
SX already, and expanding the whole problem into one SX graph only adds set-up
(test problem, consecutive runs: 1.5 s to solve with ``expand=False``, 5.6 s with ``True``,
the same 25 iterations and 0.5 s of CPU in the solver itself in both)::

    opti = casadi.Opti()
    X = opti.variable(7, T)
    opti.subject_to(casadi.vec(arm.trajectory("clearance", X[:, 1:-1])) >= 0.03)
    opti.solver("ipopt", {"expand": False})

The obstacles are read when the :class:`~labkit.geometry.arm_model.ArmSphereModel`
was built (or last :meth:`synced <labkit.geometry.arm_model.ArmSphereModel.sync>`);
build a new :class:`SymbolicArm` after a moving obstacle moves.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import mujoco
import numpy as np

from labkit.geometry.arm_model import ArmSphereModel
from labkit.geometry.chain import KinematicChain, _quat_to_rot
from labkit.geometry.spheres import DEFAULT_SLACK
from labkit.geometry.symbolic_distance import (
    box_sdf,
    sphere_box,
    sphere_plane,
    sphere_rounded_box,
    sphere_sphere,
)
from labkit.geometry.symbolic_kinematics import body_frames
from labkit.robots.arm import DOF
from labkit.validation import as_configurations, frozen, whole

__all__ = [
    "SymbolicArm",
    "mapped_function",
    "FUNCTIONS",
    "ClearanceRows",
    "box_sdf",
    "sphere_rounded_box",
    "sphere_box",
    "sphere_sphere",
    "sphere_plane",
]

#: the Functions a SymbolicArm holds, by name (see SymbolicArm)
FUNCTIONS = (
    "fk",
    "ee_pose",
    "ee_position",
    "sphere_centres",
    "obstacle_clearance",
    "self_clearance",
    "clearance",
    "clearance_jacobian",
)


# ------------------------------------------------------------------ the arm
@dataclass(frozen=True)
class ClearanceRows:
    """What the rows of :attr:`SymbolicArm.clearance` are.

    - ``obstacle_pairs`` (K, 2): (sphere, obstacle) of the first K rows (obstacle indices
      into :attr:`SymbolicArm.obstacles`), grouped by obstacle;
    - ``self_pairs`` (P, 2): the sphere pairs of the next P rows when self pairs are on
      (always the rows of ``self_clearance``);
    - ``fixed_pairs`` (F, 2), ``fixed_values`` (F,): sphere–obstacle pairs MuJoCo checks
      whose distance no joint changes (``link1``'s spheres above the floor: ``link1``
      turns about the vertical; a sphere on the axes of joints 1 and 2), left out of
      :attr:`SymbolicArm.clearance` with their constant distance: as a constraint each
      would be always met or never (link1's lowest sphere is 3 mm above the floor, so
      ``clearance ≥ 1 cm`` would be infeasible at every configuration).
    """

    obstacle_pairs: np.ndarray
    self_pairs: np.ndarray
    fixed_pairs: np.ndarray
    fixed_values: np.ndarray


class SymbolicArm:
    """The sphere model of an :class:`~labkit.geometry.arm_model.ArmSphereModel` as CasADi
    Functions of the arm joints ``q`` (7,) (SX; the finger slides held at 0).

    Functions (attributes, ``casadi.Function``):

    - ``fk``: q → positions (B, 3), rotations (3B, 3) of the chain's bodies (rows
      ``3b … 3b+2`` are ``R_b``), equal to ``chain.frames``;
    - ``ee_pose``: q → position (3,), rotation (3, 3) of the ``ee`` site;
      ``ee_position``: q → (3,);
    - ``sphere_centres``: q → (S, 3) world centres;
    - ``obstacle_clearance``: q → (K,) signed distances of the sphere–obstacle pairs
      MuJoCo checks (:attr:`ArmSphereModel.allowed`) among the ``obstacles`` named,
      except those no joint moves (:class:`ClearanceRows`: :attr:`rows` says which
      pair each row is);
    - ``self_clearance``: q → (P,) distances of the self pairs (:attr:`ArmSphereModel.pairs`);
    - ``clearance``: q → (K,), or (K + P,) with ``self_pairs=True``: the constraint
      vector, ``clearance(q) ≥ margin`` (:attr:`size` rows; :meth:`label` names one);
    - ``clearance_jacobian``: q → (size, 7), ``casadi.jacobian`` of ``clearance``.

    :meth:`mapped` gives any of them over T knots in one call ((7, T) in, outputs
    side by side); :meth:`trajectory` applies it to a CasADi (7, T) matrix (an
    ``Opti`` variable); :meth:`frames`, :meth:`centres`, :meth:`clearances`,
    :meth:`clearance_jacobians`, :meth:`ee_positions` take numpy (N, 7) batches,
    validated, and return numpy arrays in the numpy model's layout.

    Other attributes: ``model`` (the :class:`ArmSphereModel`), its ``chain``, ``spheres``
    and ``obstacles``; ``rows`` (:class:`ClearanceRows`), ``size`` (rows of
    ``clearance``), ``self_pairs`` (whether ``clearance`` includes them).
    """

    def __init__(
        self,
        model: ArmSphereModel,
        obstacles: Sequence[str] | None = None,
        self_pairs: bool = False,
    ):
        if not isinstance(model, ArmSphereModel):
            raise ValueError(
                f"model must be an ArmSphereModel (ArmSphereModel.from_arm(arm)), got "
                f"{type(model).__name__}"
            )
        self.model = model
        self.chain: KinematicChain = model.chain
        self.spheres = model.spheres
        self.obstacles = model.obstacles
        self.self_pairs = bool(self_pairs)
        use = self._obstacle_mask(obstacles)
        # obstacle-major: each obstacle's spheres in one vectorised expression
        obstacle, spheres = np.nonzero((model.allowed & use[None, :]).T)
        self._cache: dict[tuple[str, int, str], ca.Function] = {}
        self._build(np.column_stack([spheres, obstacle]).reshape(-1, 2))

    @classmethod
    def from_arm(
        cls,
        arm,
        slack: float = DEFAULT_SLACK,
        obstacles: Sequence[str] | None = None,
        self_pairs: bool = False,
    ) -> SymbolicArm:
        """The symbolic model of ``arm`` (``labkit.load_arm(...)``) in its scene: spheres
        reaching at most ``slack`` beyond the capsules, the ``obstacles`` named (default:
        all environment geoms), self pairs in :attr:`clearance` when ``self_pairs``."""
        return cls(ArmSphereModel.from_arm(arm, slack), obstacles, self_pairs)

    def _obstacle_mask(self, names: Sequence[str] | None) -> np.ndarray:
        known = self.obstacles.names
        if names is None:
            return np.ones(len(known), dtype=bool)
        if isinstance(names, str):
            raise ValueError(f"obstacles must be a list of names, got the string {names!r}")
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(
                f"unknown obstacles {', '.join(map(repr, unknown))}; valid names: "
                f"{', '.join(known)}"
            )
        wanted = set(names)
        return np.array([name in wanted for name in known], dtype=bool)

    # ---------------------------------------------------------------- build
    def _build(self, candidates: np.ndarray) -> None:
        """The Functions, for the (sphere, obstacle) ``candidates`` the model allows."""
        chain, spheres = self.chain, self.spheres
        q = ca.SX.sym("q", DOF)
        positions, rotations = body_frames(chain, q)
        self.fk = ca.Function(
            "fk",
            [q],
            [ca.vertcat(*[x.T for x in positions]), ca.vertcat(*rotations)],
            ["q"],
            ["positions", "rotations"],
        )

        site = self.model.arm.model.site("ee")
        body = chain.body_ids.tolist().index(int(site.bodyid[0]))
        ee_pos = positions[body] + rotations[body] @ ca.DM(site.pos)
        ee_rot = rotations[body] @ ca.DM(_quat_to_rot(site.quat))
        self.ee_pose = ca.Function(
            "ee_pose", [q], [ee_pos, ee_rot], ["q"], ["position", "rotation"]
        )
        self.ee_position = ca.Function("ee_position", [q], [ee_pos], ["q"], ["position"])

        # (S, 3): row s is (x_b + R_b p_s)ᵀ, one matrix product per body
        blocks, order = [], []
        for b in np.unique(spheres.body):
            members = np.flatnonzero(spheres.body == b)
            local = ca.DM(spheres.centre[members])  # (k, 3)
            blocks.append(local @ rotations[b].T + ca.repmat(positions[b].T, len(members), 1))
            order.extend(members.tolist())
        centres = ca.vertcat(*blocks)[np.argsort(order).tolist(), :]
        self.sphere_centres = ca.Function("sphere_centres", [q], [centres], ["q"], ["centres"])

        env = self._obstacle_distances(centres, candidates)
        # rows no joint moves: structurally constant expressions (zero Jacobian rows)
        moving = np.zeros(env.shape[0], dtype=bool)
        moving[np.array(ca.jacobian(env, q).sparsity().row(), dtype=int)] = True
        fixed_values = np.array(ca.Function("fixed", [q], [env])(np.zeros(DOF))).ravel()
        env = env[np.flatnonzero(moving).tolist(), 0]
        pairs = self.model.pairs
        if len(pairs):
            own = sphere_sphere(
                centres[pairs[:, 0].tolist(), :],
                spheres.radius[pairs[:, 0]],
                centres[pairs[:, 1].tolist(), :],
                spheres.radius[pairs[:, 1]],
            )
        else:
            own = ca.SX(0, 1)
        self.rows = ClearanceRows(
            obstacle_pairs=frozen(candidates[moving], int),
            self_pairs=frozen(pairs.reshape(-1, 2), int),
            fixed_pairs=frozen(candidates[~moving], int),
            fixed_values=frozen(fixed_values[~moving], float),
        )
        self.obstacle_clearance = ca.Function(
            "obstacle_clearance", [q], [env], ["q"], ["clearance"]
        )
        self.self_clearance = ca.Function("self_clearance", [q], [own], ["q"], ["clearance"])
        everything = ca.vertcat(env, own) if self.self_pairs else env
        self.size = int(everything.shape[0])
        self.clearance = ca.Function("clearance", [q], [everything], ["q"], ["clearance"])
        self.clearance_jacobian = ca.Function(
            "clearance_jacobian", [q], [ca.jacobian(everything, q)], ["q"], ["jacobian"]
        )

    def _obstacle_distances(self, centres, pairs: np.ndarray):
        """(len(pairs), 1) distances of the (sphere, obstacle) ``pairs``, grouped by
        obstacle: each obstacle's spheres in one expression."""
        obstacles, spheres = self.obstacles, self.spheres
        kinds = self.model.arm.model.geom_type[obstacles.geoms]
        out = []
        for o in np.unique(pairs[:, 1]):
            members = pairs[pairs[:, 1] == o, 0]
            rows, radii = centres[members.tolist(), :], spheres.radius[members]
            if kinds[o] == mujoco.mjtGeom.mjGEOM_PLANE:
                # Obstacles keeps a plane as the box behind it; its face is the plane
                normal = obstacles.rot[o][:, 2]
                point = obstacles.pos[o] + obstacles.half[o][2] * normal
                out.append(sphere_plane(rows, radii, point, normal))
            else:
                out.append(
                    sphere_rounded_box(
                        rows,
                        radii,
                        obstacles.pos[o],
                        obstacles.rot[o],
                        obstacles.half[o],
                        obstacles.rounding[o],
                    )
                )
        return ca.vertcat(*out) if out else ca.SX(0, 1)

    # ---------------------------------------------------------------- maps
    def function(self, name: str) -> ca.Function:
        """The Function called ``name`` (one of :data:`FUNCTIONS`)."""
        if name not in FUNCTIONS:
            raise ValueError(f"unknown function {name!r}; valid names: {', '.join(FUNCTIONS)}")
        return getattr(self, name)

    def mapped(self, name: str, count: int, parallelization: str = "serial") -> ca.Function:
        """Function ``name`` over ``count`` knots in one call: input (7, count), each output
        its per-knot outputs side by side (a (K, 1) output becomes (K, count)). Cached."""
        return mapped_function(self._cache, name, self.function(name), count, parallelization)

    def trajectory(self, name: str, knots):
        """Function ``name`` applied to every column of ``knots`` (7, T), a CasADi
        matrix (``opti.variable(7, T)``) or numpy array, in one mapped call; the
        outputs side by side (one output: returned alone, else a tuple)."""
        if isinstance(knots, ca.MX | ca.SX | ca.DM):
            rows, count = knots.shape
        else:
            knots = np.asarray(knots, dtype=float)
            if knots.ndim != 2:
                raise ValueError(f"knots must be a (7, T) matrix, got shape {knots.shape}")
            rows, count = knots.shape
        if rows != DOF or count < 1:
            raise ValueError(
                f"knots must be a (7, T) matrix with one knot per column, got shape "
                f"({rows}, {count})"
            )
        out = self.mapped(name, int(count))(knots)
        return out

    def _batch(self, name: str, qs) -> list[np.ndarray]:
        qs = as_configurations(qs, DOF)
        if not len(qs):
            raise ValueError("qs must hold at least one configuration, got shape (0, 7)")
        out = self.mapped(name, len(qs))(qs.T)
        out = out if isinstance(out, tuple | list) else [out]
        return [np.asarray(o) for o in out]

    # ---------------------------------------------------------------- numpy
    def frames(self, qs) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, B, 3) and rotations (N, B, 3, 3) of the bodies at ``qs`` (N, 7),
        as :meth:`KinematicChain.frames <labkit.geometry.chain.KinematicChain.frames>`."""
        positions, rotations = self._batch("fk", qs)
        n, nb = positions.shape[1] // 3, self.chain.nbody
        positions = positions.reshape(nb, n, 3).transpose(1, 0, 2)
        rotations = rotations.reshape(nb, 3, n, 3).transpose(2, 0, 1, 3)
        return positions, rotations

    def ee_positions(self, qs) -> np.ndarray:
        """Positions (N, 3) of the ``ee`` site at ``qs`` (N, 7)."""
        return self._batch("ee_position", qs)[0].T

    def centres(self, qs) -> np.ndarray:
        """Sphere centres (N, S, 3) at ``qs`` (N, 7)."""
        qs = as_configurations(qs, DOF)
        (centres,) = self._batch("sphere_centres", qs)
        return centres.reshape(len(self.spheres), len(qs), 3).transpose(1, 0, 2)

    def clearances(self, qs) -> np.ndarray:
        """:attr:`clearance` (N, rows) at ``qs`` (N, 7), in one mapped call."""
        return self._batch("clearance", qs)[0].T

    def clearance_jacobians(self, qs) -> np.ndarray:
        """Jacobians (N, rows, 7) of :attr:`clearance` at ``qs`` (N, 7)."""
        qs = as_configurations(qs, DOF)
        (jac,) = self._batch("clearance_jacobian", qs)
        return jac.reshape(self.size, len(qs), DOF).transpose(1, 0, 2)

    def label(self, row: int) -> str:
        """A readable name of clearance row ``row``: ``"sphere 12 (link4_c0) – table"``."""
        total = self.size
        row = whole(row, "row", 0, most=total - 1)
        model = self.model.arm.model
        k = len(self.rows.obstacle_pairs)

        def sphere(s: int) -> str:
            return f"sphere {s} ({model.geom(int(self.spheres.geom[s])).name})"

        if row < k:
            s, o = self.rows.obstacle_pairs[row]
            return f"{sphere(int(s))} – {self.obstacles.names[int(o)]}"
        s, t = self.rows.self_pairs[row - k]
        return f"{sphere(int(s))} – {sphere(int(t))}"


def mapped_function(
    cache: dict, name: str, function: ca.Function, count: int, parallelization: str = "serial"
) -> ca.Function:
    """``function`` (named ``name``) mapped over ``count`` knots (``Function.map``), kept in
    ``cache`` by name, count and ``parallelization`` ("serial", "openmp" or "thread")."""
    count = whole(count, "count (knots)")
    if parallelization not in ("serial", "openmp", "thread"):
        raise ValueError(
            f"parallelization must be 'serial', 'openmp' or 'thread', got {parallelization!r}"
        )
    key = (name, int(count), parallelization)
    if key not in cache:
        cache[key] = function.map(int(count), parallelization)
    return cache[key]
