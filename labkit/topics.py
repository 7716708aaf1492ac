"""The lab's topics, in one place: what makes each of them.

A topic is its notebook (``notebooks/<notebook>.ipynb``), its exercise module
(``solutions/<name>.py`` → generated ``exercises/<name>.py``), its graded tests
(``tests/graded/test_<name>.py``), its wrong-answer fixtures
(``tests/fixtures/wrong/<name>/``), the library modules it teaches with, its
benchmarks and its row in README's table of notebooks. ``tests/test_topics.py``
checks that every topic has all of them and that README agrees.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TOPICS", "Topic", "topic"]


@dataclass(frozen=True)
class Topic:
    """One topic of the lab (see the module docstring)."""

    name: str
    notebook: str
    library: tuple[str, ...]
    benchmarks: tuple[str, ...]

    @property
    def exercise(self) -> str:
        return f"exercises/{self.name}.py"

    @property
    def solution(self) -> str:
        return f"solutions/{self.name}.py"

    @property
    def graded_tests(self) -> str:
        return f"tests/graded/test_{self.name}.py"

    @property
    def wrong_answers(self) -> str:
        return f"tests/fixtures/wrong/{self.name}"

    @property
    def notebook_path(self) -> str:
        return f"notebooks/{self.notebook}.ipynb"


TOPICS: tuple[Topic, ...] = (
    Topic(
        "warmup",
        "00_getting_started",
        library=(
            "labkit.robots.arm",
            "labkit.robots.quadruped",
            "labkit.viz.render",
            "labkit.viz.arm_views",
        ),
        benchmarks=("benchmarks/render.py",),
    ),
    Topic(
        "planning",
        "01_sampling_planning",
        library=(
            "labkit.planning",
            "labkit.planning.stats",
            "labkit.planning.views",
            "labkit.world2d",
            "labkit.viz.plot",
        ),
        benchmarks=("benchmarks/planning.py", "benchmarks/collision.py"),
    ),
    Topic(
        "potential_fields",
        "02_potential_fields",
        library=(
            "labkit.reactive",
            "labkit.reactive.views",
            "labkit.planning",
            "labkit.world2d",
            "labkit.viz.plot",
            "labkit.viz.widgets",
        ),
        benchmarks=("benchmarks/reactive.py",),
    ),
    Topic(
        "trajopt",
        "03_trajectory_optimisation",
        library=(
            "labkit.trajopt",
            "labkit.trajopt.polynomial",
            "labkit.trajopt.cartesian",
            "labkit.trajopt.planar",
            "labkit.trajopt.costs",
            "labkit.trajopt.franka",
            "labkit.trajopt.program",
            "labkit.trajopt.convex",
            "labkit.trajopt.ipopt",
            "labkit.trajopt.ipopt_round",
            "labkit.trajopt.ipopt_callback",
            "labkit.trajopt.casadi_numpy",
            "labkit.trajopt.execute",
            "labkit.trajopt.views",
            "labkit.trajopt.views.trajectories",
            "labkit.trajopt.views.planar",
            "labkit.trajopt.views.optimisers",
        ),
        benchmarks=("benchmarks/trajopt.py",),
    ),
    Topic(
        "imitation",
        "04_imitation_learning",
        library=(
            "labkit.imitation",
            "labkit.imitation.lasa",
            "labkit.imitation.metrics",
            "labkit.imitation.dynamical_system",
            "labkit.imitation.dmp",
            "labkit.imitation.gmm",
            "labkit.imitation.lyapunov",
            "labkit.imitation.obstacles",
            "labkit.imitation.drawing",
            "labkit.imitation.correspondence",
            "labkit.imitation.what_to_imitate",
            "labkit.imitation.reaching",
            "labkit.imitation.policies",
            "labkit.imitation.dagger",
            "labkit.imitation.kinesthetic",
            "labkit.imitation.views",
            "labkit.imitation.views.fields",
            "labkit.imitation.views.drawing",
            "labkit.imitation.views.cloning",
        ),
        benchmarks=("benchmarks/imitation.py",),
    ),
    Topic(
        "rl",
        "05_reinforcement_learning",
        library=(
            "labkit.rl",
            "labkit.rl.environments",
            "labkit.rl.franka_reach",
            "labkit.rl.quadruped_walk",
            "labkit.rl.policies",
            "labkit.rl.rollouts",
            "labkit.rl.parallel",
            "labkit.rl.training",
            "labkit.rl.search",
            "labkit.rl.bandit",
            "labkit.rl.measures",
            "labkit.rl.saved",
            "labkit.rl.views",
        ),
        benchmarks=("benchmarks/rl.py",),
    ),
    Topic(
        "cito",
        "06_contact_implicit",
        library=(
            "labkit.cito",
            "labkit.cito.model",
            "labkit.cito.algebra",
            "labkit.cito.free_body",
            "labkit.cito.hop",
            "labkit.cito.plan",
            "labkit.cito.terrain",
            "labkit.cito.boxes",
            "labkit.cito.task",
            "labkit.cito.transcription",
            "labkit.cito.discovery",
            "labkit.cito.refinement",
            "labkit.cito.checks",
            "labkit.cito.tracking",
            "labkit.cito.views",
        ),
        benchmarks=("benchmarks/cito.py",),
    ),
)


def topic(name: str) -> Topic:
    """The topic called ``name``; a ``ValueError`` lists the valid names."""
    for entry in TOPICS:
        if entry.name == name:
            return entry
    raise ValueError(f"unknown topic {name!r}; topics: {', '.join(t.name for t in TOPICS)}")
