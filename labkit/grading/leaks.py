"""Solution text in a release: what counts as a leak, and finding it.

The leak check counts a solution line of at least :data:`MIN_LONG_LINE`
characters, or two consecutive lines of at least :data:`MIN_SECRET_LENGTH`
(stripped), that do not also occur outside the blocks; "any line" flagged
ordinary MuJoCo calls in ``labkit/``.

A stub's hint (``# BEGIN SOLUTION hint: …``) ships in every stub, so it is checked on its
own (:func:`hint_leaks`): it may name an idea or an API (``cKDTree``, ``rng.random()``),
never a statement of its block, the right-hand side of one of its assignments, or one of its
calls with its arguments, of :data:`MIN_HINT_FRAGMENT` characters or more (spaces aside).
Measured on the 62 hints: 16 flags the three that gave a line away (``rates =
srb_dynamics(model, x, u)``, ``np.gradient(x, t, axis=0)``, ``rng.choice(n, components,
replace=False)``) and no API name; 12 also flagged ``rng.random()`` and ``cKDTree(nodes)``.
"""

from __future__ import annotations

import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path

from labkit.grading.stubs import solution_blocks
from labkit.submission import ROOT

__all__ = [
    "MIN_HINT_FRAGMENT",
    "MIN_LONG_LINE",
    "MIN_SECRET_LENGTH",
    "Leak",
    "Secrets",
    "find_leaks",
    "hint_leaks",
    "solution_secrets",
]

#: solution lines shorter than this (stripped) are too generic to count as leaks
MIN_SECRET_LENGTH = 16
_SOLUTIONS_IMPORT = re.compile(r"^\s*(from\s+solutions(\.|\s)|import\s+solutions\b)")


@dataclass(frozen=True)
class Leak:
    """A line of a solution block found in a released file."""

    path: str
    text: str


@dataclass(frozen=True)
class Secrets:
    """What counts as solution text: long lines, and pairs of consecutive lines, of the blocks.

    A single line of a block is distinctive when it is at least
    :data:`MIN_LONG_LINE` characters long (stripped); shorter lines (but at
    least :data:`MIN_SECRET_LENGTH`) count when two of them follow each other
    as in the block. Lines that also occur outside the blocks (shared code)
    never count.
    """

    lines: frozenset[str]
    pairs: frozenset[tuple[str, str]]

    def __len__(self) -> int:
        return len(self.lines) + len(self.pairs)


#: a solution line at least this long (stripped) is a leak on its own
MIN_LONG_LINE = 40


def solution_secrets(root: Path = ROOT) -> Secrets:
    """The :class:`Secrets` of every solutions file."""
    blocks, shared = [], set()
    for path in sorted((root / "solutions").glob("*.py")):
        lines = path.read_text().splitlines()
        found = solution_blocks(lines, f"solutions/{path.name}")
        rows = {i for b in found for i in range(b.begin + 1, b.end)}
        shared.update(line.strip() for i, line in enumerate(lines) if i not in rows)
        blocks += [
            [lines[i].strip() for i in range(b.begin + 1, b.end) if lines[i].strip()] for b in found
        ]
    long_lines, pairs = set(), set()
    for block in blocks:
        usable = [
            line if len(line) >= MIN_SECRET_LENGTH and line not in shared else None
            for line in block
        ]
        long_lines.update(
            line for line in usable if line is not None and len(line) >= MIN_LONG_LINE
        )
        pairs.update(
            (a, b) for a, b in itertools.pairwise(usable) if a is not None and b is not None
        )
    return Secrets(frozenset(long_lines), frozenset(pairs))


def _texts(path: Path) -> list[str]:
    try:
        text = path.read_bytes().decode("utf-8", errors="ignore")
    except OSError:
        return []
    if path.suffix == ".ipynb":
        try:
            cells = json.loads(text).get("cells", [])
        except (json.JSONDecodeError, AttributeError):
            return [text]
        parts = [text]
        for cell in cells:
            parts.append("".join(cell.get("source", [])))
            for output in cell.get("outputs", []):
                parts.append("".join(output.get("text", [])))
        return parts
    return [text]


def find_leaks(folder: Path, secrets: Secrets) -> list[Leak]:
    """Every (file, solution text) under ``folder`` that :class:`Secrets` recognises.

    A Python file that imports ``solutions`` (which a release lacks) is
    reported too, with the import line as its text.
    """
    leaks = []
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        relative = str(path.relative_to(folder))
        texts = _texts(path)
        found: set[str] = set()
        for text in texts:
            lines = [line.strip() for line in text.splitlines() if line.strip()]
            found.update(line for line in lines if line in secrets.lines)
            found.update(
                f"{a} / {b}" for a, b in itertools.pairwise(lines) if (a, b) in secrets.pairs
            )
        leaks += [Leak(relative, text) for text in sorted(found)]
        if path.suffix == ".py" and texts:
            leaks += [
                Leak(relative, line.strip())
                for line in texts[0].splitlines()
                if _SOLUTIONS_IMPORT.match(line)
            ]
    return leaks


#: a fragment of a block's code this long (spaces removed) in its hint gives the code away
MIN_HINT_FRAGMENT = 16
_CALL = re.compile(r"[\w.]+\([^()]*\)")


def _compact(text: str) -> str:
    return re.sub(r"\s+", "", text)


def _fragments(code: str) -> set[str]:
    """A statement of a block, the right-hand side of its assignment and its innermost calls,
    spaces removed."""
    code = code.split("#", 1)[0].strip()
    parts = {code}
    if "=" in code:
        parts.add(code.split("=", 1)[1])
    parts.update(m.group() for m in _CALL.finditer(code))
    return {_compact(p) for p in parts if len(_compact(p)) >= MIN_HINT_FRAGMENT}


def hint_leaks(root: Path = ROOT) -> list[Leak]:
    """Every hint of ``solutions/`` that quotes its own block's code (see the module docstring):
    ``Leak("solutions/<topic>.py:<line> hint", fragment)``."""
    leaks = []
    for path in sorted((root / "solutions").glob("*.py")):
        lines = path.read_text().splitlines()
        for block in solution_blocks(lines, f"solutions/{path.name}"):
            if not block.hint:
                continue
            hint = _compact(block.hint)
            found = {
                fragment
                for i in range(block.begin + 1, block.end)
                for fragment in _fragments(lines[i])
                if fragment in hint
            }
            leaks += [
                Leak(f"solutions/{path.name}:{block.begin + 1} hint", fragment)
                for fragment in sorted(found)
            ]
    return leaks
