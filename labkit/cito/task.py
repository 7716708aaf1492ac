"""A task for the optimiser: where the body starts, what the end state must satisfy, and a
reference for the quadratic cost — no contact schedule.

The task is the terminal constraint ``A x(N) = b`` (rows of :attr:`Task.terminal`), the
start x(0) and a reference x_ref(k) for the CoM and the orientation (the straight line to the
goal at constant height; nothing about the feet). Everything else — which feet push when,
where they step — is for the optimiser to find.

- :func:`walk`: ``distance`` m forward (along x) in ``duration`` s, level, at rest at the end;
- :func:`step_up`: the same onto a raised block (all four feet on its top at the end);
- :func:`navigate`: only an (x, y, yaw) goal behind a round obstacle, with no path: the
  reference is the goal itself at every knot, and the initial guess the stand.

Obstacles are vertical cylinders (x, y, radius): the CoM keeps ``radius + BODY_CLEARANCE``
from the axis, each foot ``radius``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from labkit.cito.model import SrbModel
from labkit.cito.terrain import Terrain
from labkit.validation import whole

__all__ = ["BODY_CLEARANCE", "Task", "navigate", "standing_height", "step_up", "walk"]

#: how far (m) the CoM keeps from an obstacle beyond its radius: about half the body's width
BODY_CLEARANCE = 0.25


def standing_height(model: SrbModel, ground: float = 0.0) -> float:
    """The CoM height (m) at which the stand's feet touch ground at height ``ground``."""
    return float(ground + model.foot_radius - model.feet[:, 2].max())


@dataclass(frozen=True, eq=False)
class Task:
    """``name``; ``knots`` N and ``dt`` (s); ``initial`` x(0) (36,); ``terminal`` A (m, 36)
    and ``target`` b (m,) of ``A x(N) = b``; ``reference`` (N + 1, 12), the [c, θ, ċ, ω] the
    quadratic cost pulls towards; ``terrain``; ``mu`` the friction coefficient; ``force_max``
    f_max (N) per foot; ``obstacles`` (k, 3) cylinders (x, y, radius); ``weights``, the
    task's own cost weights (over :data:`~labkit.cito.discovery.DISCOVERY_WEIGHTS`, under a
    caller's)."""

    name: str
    knots: int
    dt: float
    initial: np.ndarray
    terminal: np.ndarray
    target: np.ndarray
    reference: np.ndarray
    terrain: Terrain = field(default_factory=Terrain)
    mu: float = 0.7
    force_max: float = 600.0
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    weights: dict = field(default_factory=dict)

    def __post_init__(self):
        knots = whole(self.knots, "knots", 2)
        if not self.dt > 0:
            raise ValueError(f"dt must be positive (s), got {self.dt!r}")
        initial = np.array(self.initial, dtype=float)
        terminal = np.atleast_2d(np.array(self.terminal, dtype=float))
        target = np.array(self.target, dtype=float).reshape(-1)
        reference = np.array(self.reference, dtype=float)
        obstacles = np.array(self.obstacles, dtype=float).reshape(-1, 3)
        if np.any(obstacles[:, 2] <= 0):
            raise ValueError("obstacles are (x, y, radius) rows with a positive radius")
        if initial.shape != (36,):
            raise ValueError(f"initial must be a state (36,), got {initial.shape}")
        if terminal.shape[1] != 36 or target.shape != (terminal.shape[0],):
            raise ValueError(
                f"terminal must be (m, 36) and target (m,), got {terminal.shape} and {target.shape}"
            )
        if reference.shape != (self.knots + 1, 12):
            raise ValueError(
                f"reference must be (N + 1, 12) = ({self.knots + 1}, 12), got {reference.shape}"
            )
        if not (self.mu > 0 and self.force_max > 0):
            raise ValueError(f"mu and force_max must be positive, got {self.mu}, {self.force_max}")
        for name, value in (
            ("initial", initial),
            ("terminal", terminal),
            ("target", target),
            ("reference", reference),
            ("obstacles", obstacles),
        ):
            value.flags.writeable = False
            object.__setattr__(self, name, value)
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "dt", float(self.dt))

    @property
    def duration(self) -> float:
        return self.knots * self.dt

    def terminal_residual(self, state: np.ndarray) -> np.ndarray:
        """A x − b at ``state`` (36,)."""
        return self.terminal @ np.asarray(state, dtype=float) - self.target


def _rows(indices) -> np.ndarray:
    a = np.zeros((len(indices), 36))
    a[np.arange(len(indices)), indices] = 1.0
    return a


def walk(
    model: SrbModel,
    distance: float = 1.0,
    *,
    duration: float = 2.0,
    knots: int = 20,
    height: float | None = None,
    mu: float = 0.7,
    force_max: float = 600.0,
) -> Task:
    """Walk ``distance`` m forward from the stand in ``duration`` s (``knots`` intervals):
    at the end the CoM is ``distance`` ahead at the start's height, the body level and at
    rest, the four feet on the ground and still (c, θ, ċ, ω, the feet's heights and
    velocities fixed: 28 rows). ``height`` is the CoM height (default: the stand's).

    ``force_max`` f_max (N) per foot is a handle on the gait: below half the weight no two
    feet can carry the body for long, so mostly three stay down (a walk, not a trot), and
    each of three then carries at least 1 − 2 f_max/(m g) of the weight, which keeps the CoM
    inside the support triangle with a margin; a smaller ``mu`` bounds the tangential forces
    and with them the hip torques. Measured (1 m in 3 s, N = 24, the 50 kg robot, with
    f_max = 0.4 m g, μ = 0.4): three or more feet loaded in 18 of 24 intervals, quasi-static
    joint torques ≤ 67 N·m (the default 2 s walk: 209 N·m), and the 12-joint robot in MuJoCo
    followed it to the end (``labkit.cito.track``); the defaults give a trot on one or two
    feet that falls.
    """
    if not isinstance(model, SrbModel):
        raise TypeError(f"model must be an SrbModel, got {type(model).__name__}")
    height = standing_height(model) if height is None else float(height)
    start = model.stand_state(height)
    # the stand's feet on the ground whatever the height: the body is lowered over them
    start[14:24:3] = model.foot_radius
    goal = np.zeros(12)
    goal[0:3] = [float(distance), 0.0, height]
    s = np.linspace(0.0, 1.0, knots + 1)
    reference = np.zeros((knots + 1, 12))
    reference[:, 0] = s * float(distance)
    reference[:, 2] = height
    reference[1:-1, 6] = float(distance) / duration
    return Task(
        name=f"walk {distance:g} m",
        knots=knots,
        dt=duration / knots,
        initial=start,
        terminal=_rows(np.r_[0:12, 14:24:3, 24:36]),
        target=np.concatenate([goal, np.full(4, model.foot_radius), np.zeros(12)]),
        reference=reference,
        mu=mu,
        force_max=float(force_max),
    )


def step_up(
    model: SrbModel,
    top: float = 0.1,
    *,
    distance: float = 1.0,
    edge: float = 0.5,
    duration: float = 2.0,
    knots: int = 20,
) -> Task:
    """Walk ``distance`` m forward onto a block ``top`` m high whose edge is at x = ``edge``
    (it reaches 3 m on and 1 m to each side): at the end the CoM is ``distance`` ahead and
    ``top`` higher, at rest, all four feet on the block's top."""
    base = walk(model, distance, duration=duration, knots=knots)
    terrain = Terrain(block=(float(edge), float(edge) + 3.0, -1.0, 1.0, float(top)))
    hind = distance + model.feet[[2, 3], 0].min()
    if hind < edge + 0.05 or model.feet[:, 0].max() > edge - 0.05:
        raise ValueError(
            f"the block's edge at {edge} m must lie between the start's front feet and the "
            f"end's hind feet (at {hind:.2f} m) with 5 cm to spare"
        )
    target = np.array(base.target)
    target[2] += top
    target[12:16] += top  # the feet's heights
    reference = np.array(base.reference)
    reference[:, 2] += top * np.linspace(0.0, 1.0, knots + 1)
    return replace(
        base, name=f"step up {top:g} m", target=target, reference=reference, terrain=terrain
    )


def navigate(
    model: SrbModel,
    goal=(1.6, 0.2, 0.4),
    obstacle=(0.8, -0.2, 0.15),
    *,
    duration: float = 3.0,
    knots: int = 30,
) -> Task:
    """Reach ``goal`` = (x, y, yaw) (m, m, rad) past the cylinder ``obstacle`` = (x, y,
    radius) in ``duration`` s, at rest, feet down. The reference is the goal at every knot
    (no path through or around the obstacle); the optimiser finds the way. The default
    obstacle blocks the straight line to the goal (the CoM must pass it at y ≥ 0.2 m).
    Measured: an obstacle on the line of a left-right symmetric problem (y = 0 or −0.05)
    made IPOPT report a locally infeasible problem within 20-35 iterations: no gradient
    says which side to take."""
    goal = np.asarray(goal, dtype=float)
    if goal.shape != (3,):
        raise ValueError(f"goal must be (x, y, yaw), got shape {goal.shape}")
    base = walk(model, 0.0, duration=duration, knots=knots)
    target = np.array(base.target)
    target[0:2] = goal[0:2]
    target[3] = goal[2]
    reference = np.zeros((knots + 1, 12))
    reference[:, 0:3] = [goal[0], goal[1], base.initial[2]]
    reference[:, 3] = goal[2]
    return replace(
        base,
        name=f"navigate to ({goal[0]:g}, {goal[1]:g}, {goal[2]:g})",
        target=target,
        reference=reference,
        obstacles=np.array([obstacle], dtype=float),
        # measured: at the walk's weights (10) the goal-as-reference pulls the body to 2 m/s
        # and discovery leaves 150 N·m of f^N φ (feet pushing from the air); at 0.3, 19 N·m
        weights={"com": 0.3, "orientation": 0.3},
    )
