"""The lab's topics, in one place: what makes each of them.

A topic is its notebook (``notebooks/<notebook>.ipynb``), its exercise module
(``solutions/<name>.py`` → generated ``exercises/<name>.py``), its graded tests
(``tests/graded/test_<name>.py``), its wrong-answer fixtures
(``tests/fixtures/wrong/<name>/``), its library package (``labkit.<package>``, with its
views in ``labkit.<package>.views``), its benchmarks and its row in README's table of
notebooks. ``tests/test_topics.py`` checks that every topic has all of them, that its
notebook imports its package and that README agrees; ``tests/test_layers.py`` puts the
packages in the topics' layer (the warm-up's is ``labkit`` itself: the robots, through its
public names).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TOPICS", "Topic", "topic"]


@dataclass(frozen=True)
class Topic:
    """One topic of the lab (see the module docstring)."""

    name: str
    notebook: str
    #: the library package the topic teaches with, e.g. ``"labkit.rl"``
    package: str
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
    # the robots, through labkit's public names (labkit.load_arm, labkit.FrankaArm)
    Topic("warmup", "00_getting_started", "labkit", benchmarks=("benchmarks/render.py",)),
    Topic(
        "planning",
        "01_sampling_planning",
        "labkit.planning",
        benchmarks=("benchmarks/planning.py", "benchmarks/collision.py"),
    ),
    Topic(
        "potential_fields",
        "02_potential_fields",
        "labkit.reactive",
        benchmarks=("benchmarks/reactive.py",),
    ),
    Topic(
        "trajopt",
        "03_trajectory_optimisation",
        "labkit.trajopt",
        benchmarks=("benchmarks/trajopt.py",),
    ),
    Topic(
        "imitation",
        "04_imitation_learning",
        "labkit.imitation",
        benchmarks=("benchmarks/imitation.py",),
    ),
    Topic("rl", "05_reinforcement_learning", "labkit.rl", benchmarks=("benchmarks/rl.py",)),
    Topic("cito", "06_contact_implicit", "labkit.cito", benchmarks=("benchmarks/cito.py",)),
)


def topic(name: str) -> Topic:
    """The topic called ``name``; a ``ValueError`` lists the valid names."""
    for entry in TOPICS:
        if entry.name == name:
            return entry
    raise ValueError(f"unknown topic {name!r}; topics: {', '.join(t.name for t in TOPICS)}")
