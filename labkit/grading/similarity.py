"""Similar submissions (plagiarism hints): every pair, topic by topic, above a threshold.

A hint, never a verdict: a short exercise has few ways to be written, and two honest
students can write the same ten lines. It points an instructor at the pairs worth reading.

**The representation** survives renaming and reformatting: each ``<topic>.py`` is parsed
and every unit (a top-level function, a method, a class's other statements, the module's
other statements) becomes the sequence of its AST node types, in order, with

- every identifier dropped (``Name``, ``arg``, a function's name: renaming changes nothing),
  except the builtins (``range``, ``zip``: a copier cannot rename them), attribute names
  (``np.linalg.solve`` reads ``Attribute.solve``), keyword arguments and imported modules,
  which belong to the libraries called, not to the student;
- every constant replaced by ``Const``, docstrings and bare strings dropped, and the type
  annotations dropped (adding or deleting them is reformatting);
- comments, blank lines, line breaks and quotes gone (the AST has none).

**Fingerprints**: the k-grams of each unit's sequence (``K`` nodes, about one statement),
hashed; with ``WINDOW`` > 1 they are winnowed (the smallest hash of every ``WINDOW``
consecutive ones: any run of ``K + WINDOW - 1`` nodes two files share still leaves a
fingerprint in both). The default keeps every k-gram: a topic file is a few thousand nodes,
and winnowing (``WINDOW = 4``) measured a smaller margin (0.11 instead of 0.16, below).
Units are fingerprinted apart, so **reordering functions** changes nothing.

**The stub every student starts from** is no evidence: every k-gram of
``exercises/<topic>.py`` and of ``solutions/<topic>.py`` outside its ``# BEGIN SOLUTION``/
``# END SOLUTION`` blocks (:func:`~labkit.grading.stubs.strip_solutions`) is taken out of
every file before comparing (all of their k-grams, not only the winnowed ones).

**The score** of a pair is the Jaccard index of the two files' fingerprints (shared / all),
and a function's score the same index over its own. A pair is reported when its score,
or the score of one of its functions (of at least :data:`MIN_FUNCTION` fingerprints) with
its best match in the other file, is at or above :data:`THRESHOLD`: a student who copied
one function of five and wrote the rest shares a fifth of the file (a score near 0.2)
and is still worth a look. The report lists every such function ("the functions that
match"). A file with fewer than :data:`MIN_FINGERPRINTS` of its own (the stub, nearly)
is not compared: two untouched stubs are alike and say nothing. A file that does not
parse is listed, not scored.

**The threshold** was measured by ``python benchmarks/similarity.py`` on the repository's
own material (see :data:`THRESHOLD`).
"""

from __future__ import annotations

import ast
import builtins
import csv
import functools
import hashlib
import itertools
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from labkit.grading.stubs import strip_solutions
from labkit.submission import ROOT

__all__ = [
    "K",
    "MIN_FINGERPRINTS",
    "MIN_FUNCTION",
    "THRESHOLD",
    "WINDOW",
    "Fingerprint",
    "Pair",
    "SimilarityReport",
    "compare",
    "compare_folder",
    "disguise",
    "fingerprint",
    "matching_functions",
    "similarity",
    "skeleton",
    "tokens",
    "write_report",
]

#: nodes per k-gram, and hashes per winnowing window (1: every k-gram is a fingerprint)
K, WINDOW = 12, 1
#: fewer fingerprints of its own than this and a file is not compared (a stub, nearly)
MIN_FINGERPRINTS = 8
#: a function needs this many fingerprints (about 30 nodes, three or four statements) to
#: report a pair on its own: two honest one-liners may well coincide
MIN_FUNCTION = 20
#: a pair (or one of its functions) is reported at or above this score. Measured by
#: ``python benchmarks/similarity.py`` (K=12, WINDOW=1, MIN_FUNCTION=20; the counts grow with
#: tests/fixtures/wrong). Files: renamed, reordered and reformatted copies of the 7
#: references score 1.00; the 1138 pairs of wrong answers of one topic 0.21 to 1.00 (median
#: 0.87), all reported (they share the functions neither patched); the 21 pairs of different
#: topics' references at most 0.01, a stub against its reference 0.00. Functions: the 18 a
#: wrong answer copied and edited (line diff ratio >= 0.9) score 0.68 to 0.97; the 24 it
#: rewrote (ratio < 0.3: the same task written by someone else) at most 0.34; 1533 pairs of
#: functions of different topics at most 0.08. 0.5 sits 0.18 below the lowest edited copy
#: and 0.16 above the highest rewrite.
THRESHOLD = 0.5
_BUILTINS = frozenset(dir(builtins))
_SKIPPED_FIELDS = frozenset({"annotation", "returns", "type_comment", "type_params"})
_FUNCTIONS = (ast.FunctionDef, ast.AsyncFunctionDef)


def _label(node: ast.AST) -> str:
    """A node's token: its type, and the names a copier cannot rename (see the module)."""
    name = type(node).__name__
    if isinstance(node, ast.Constant):
        return "Const"
    if isinstance(node, ast.Attribute):
        return f"{name}.{node.attr}"
    if isinstance(node, ast.Name) and node.id in _BUILTINS:
        return f"{name}:{node.id}"
    if isinstance(node, ast.keyword):
        return f"{name}:{node.arg}"
    if isinstance(node, ast.alias):
        return f"{name}:{node.name}"
    if isinstance(node, ast.ImportFrom):
        return f"{name}:{node.module}"
    return name


def _bare_string(node: ast.AST) -> bool:
    return (
        isinstance(node, ast.Expr)
        and isinstance(node.value, ast.Constant)
        and isinstance(node.value.value, str)
    )


def tokens(node: ast.AST) -> list[str]:
    """The normalised sequence of ``node``'s subtree (see the module docstring)."""
    out: list[str] = []

    def visit(item: ast.AST) -> None:
        if isinstance(item, ast.expr_context) or _bare_string(item):
            return
        out.append(_label(item))
        for name, value in ast.iter_fields(item):
            if name in _SKIPPED_FIELDS:
                continue
            for child in value if isinstance(value, list) else [value]:
                if isinstance(child, ast.AST):
                    visit(child)

    visit(node)
    return out


def _units(tree: ast.Module) -> dict[str, list[ast.AST]]:
    """The units of a module: fingerprinted apart, so that their order does not matter."""
    units: dict[str, list[ast.AST]] = {}
    for node in tree.body:
        if isinstance(node, _FUNCTIONS):
            units[node.name] = [node]
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, _FUNCTIONS):
                    units[f"{node.name}.{item.name}"] = [item]
                else:
                    units.setdefault(node.name, []).append(item)
        else:
            units.setdefault("<module>", []).append(node)
    return units


def _hashes(sequence: Sequence[str], k: int) -> list[int]:
    """The 64-bit hashes of the k-grams of ``sequence`` (one of all of it when shorter):
    blake2b, not ``hash()``, so that a report is the same in every process."""
    if not sequence:
        return []
    grams = (
        [sequence]
        if len(sequence) < k
        else (sequence[i : i + k] for i in range(len(sequence) - k + 1))
    )
    return [
        int.from_bytes(hashlib.blake2b("\x1f".join(g).encode(), digest_size=8).digest(), "big")
        for g in grams
    ]


def _winnow(hashes: list[int], window: int) -> set[int]:
    if window <= 1 or len(hashes) <= window:
        return set(hashes) if window <= 1 else ({min(hashes)} if hashes else set())
    return {min(hashes[i : i + window]) for i in range(len(hashes) - window + 1)}


@dataclass(frozen=True)
class Fingerprint:
    """One file's fingerprints, by unit, the stub's already taken out."""

    units: dict[str, frozenset[int]]

    @functools.cached_property
    def all(self) -> frozenset[int]:
        """Every unit's fingerprints (computed once: a class compares each file n - 1 times)."""
        return frozenset().union(*self.units.values())


def _parse(source: str, label: str) -> ast.Module:
    try:
        return ast.parse(source, label)
    except (SyntaxError, ValueError) as error:
        raise ValueError(f"{label} does not parse ({error}): not compared") from None


def fingerprint(
    source: str,
    stub: frozenset[int] = frozenset(),
    *,
    k: int = K,
    window: int = WINDOW,
    label: str = "the file",
) -> Fingerprint:
    """The fingerprints of ``source``, unit by unit, without the k-grams in ``stub``."""
    units = {}
    for name, nodes in _units(_parse(source, label)).items():
        sequence = [token for node in nodes for token in tokens(node)]
        hashes = [h for h in _hashes(sequence, k) if h not in stub]
        units[name] = frozenset(_winnow(hashes, window))
    return Fingerprint(units)


def skeleton(topic: str, root: str | os.PathLike = ROOT, *, k: int = K) -> frozenset[int]:
    """Every k-gram of the code each student is given for ``topic``: ``exercises/<topic>.py``
    and ``solutions/<topic>.py`` without its solution blocks (those that exist)."""
    root = Path(root)
    sources = []
    if (root / "exercises" / f"{topic}.py").is_file():
        sources.append((root / "exercises" / f"{topic}.py").read_text())
    if (root / "solutions" / f"{topic}.py").is_file():
        sources.append(strip_solutions((root / "solutions" / f"{topic}.py").read_text(), topic))
    found: set[int] = set()
    for source in sources:
        for nodes in _units(ast.parse(source)).values():
            found.update(_hashes([t for node in nodes for t in tokens(node)], k))
    return frozenset(found)


def similarity(a: Fingerprint, b: Fingerprint) -> float:
    """The Jaccard index of two files' fingerprints (0 when either has too few)."""
    first, second = a.all, b.all
    if min(len(first), len(second)) < MIN_FINGERPRINTS:
        return 0.0
    return len(first & second) / len(first | second)


def matching_functions(
    a: Fingerprint, b: Fingerprint, threshold: float = THRESHOLD
) -> list[tuple[str, str, float]]:
    """``(function of a, its best match in b, score)`` for every function of ``a`` of at
    least :data:`MIN_FUNCTION` fingerprints whose best match scores at or above ``threshold``."""
    found = []
    for name, mine in a.units.items():
        if len(mine) < MIN_FUNCTION:
            continue
        score, other = max(
            ((len(mine & theirs) / len(mine | theirs), other) for other, theirs in b.units.items()),
            default=(0.0, ""),
        )
        if score >= threshold:
            found.append((name, other, score))
    return found


def _described(name: str, other: str, score: float) -> str:
    return f"{name} {score:.2f}" if name == other else f"{name}~{other} {score:.2f}"


@dataclass(frozen=True)
class Pair:
    """Two submissions' files of one topic, their score and the functions that match."""

    topic: str
    first: str
    second: str
    score: float
    shared: int
    functions: tuple[str, ...]


@dataclass
class SimilarityReport:
    """The pairs at or above ``threshold`` (highest first), how many were compared, and the
    files that were not."""

    threshold: float
    pairs: list[Pair] = field(default_factory=list)
    compared: int = 0
    skipped: list[str] = field(default_factory=list)

    def summary(self) -> str:
        line = (
            f"similarity: {len(self.pairs)} of {self.compared} pairs of files (or a function of "
            f"them) at or above {self.threshold:g}"
        )
        shown = [f"  {p.topic}: {p.first} and {p.second} {p.score:.2f}" for p in self.pairs[:10]]
        more = [f"  ... and {len(self.pairs) - 10} more"] if len(self.pairs) > 10 else []
        return "\n".join([line, *shown, *more, *(f"  {s}" for s in self.skipped)])


def compare(
    sources: Mapping[str, Mapping[str, str]],
    topics: Sequence[str],
    root: str | os.PathLike = ROOT,
    threshold: float = THRESHOLD,
) -> SimilarityReport:
    """Compare every pair of ``sources`` (student -> topic -> source) topic by topic."""
    report = SimilarityReport(threshold)
    for topic in topics:
        stub = skeleton(topic, root)
        prints = {}
        for student in sorted(sources):
            if topic not in sources[student]:
                continue
            try:
                found = fingerprint(sources[student][topic], stub, label=f"{student}/{topic}.py")
            except ValueError as error:
                report.skipped.append(str(error))
                continue
            if len(found.all) >= MIN_FINGERPRINTS:
                prints[student] = found
        for first, second in itertools.combinations(sorted(prints), 2):
            report.compared += 1
            a, b = prints[first], prints[second]
            score, shared = similarity(a, b), len(a.all & b.all)
            functions = []  # a function can only match with threshold x MIN_FUNCTION shared
            if score >= threshold or shared >= threshold * MIN_FUNCTION:
                functions = matching_functions(a, b, threshold)
            if score >= threshold or functions:
                named = tuple(_described(*match) for match in functions)
                report.pairs.append(Pair(topic, first, second, score, shared, named))
    report.pairs.sort(key=lambda p: (-p.score, p.topic, p.first, p.second))
    return report


def compare_folder(
    folder: str | os.PathLike,
    topics: Sequence[str],
    root: str | os.PathLike = ROOT,
    threshold: float = THRESHOLD,
) -> SimilarityReport:
    """:func:`compare` on a class folder (``batch.students``: a folder or zip per student);
    a submission that cannot be opened is listed, not compared."""
    from labkit.grading.archive import SubmissionArchiveError, open_submission
    from labkit.grading.batch import duplicates, students
    from labkit.grading.paths import scrub_paths

    entries = students(folder)
    clashes = duplicates(entries)
    sources: dict[str, dict[str, str]] = {}
    skipped = []
    for student, path in entries:
        key = f"{student} ({path.name})" if path in clashes else student
        try:
            with open_submission(path, topics) as submission:
                files = {t: Path(submission) / f"{t}.py" for t in topics}
                sources[key] = {
                    t: p.read_text(errors="replace") for t, p in files.items() if p.is_file()
                }
        except (SubmissionArchiveError, OSError) as error:
            skipped.append(f"{key}: not compared ({scrub_paths(str(error))})")
    report = compare(sources, topics, root, threshold)
    report.skipped[:0] = skipped
    return report


def write_report(path: str | os.PathLike, report: SimilarityReport) -> Path:
    """The pairs as CSV (``topic, first, second, score, shared, functions``), or as text
    (the summary and every pair's functions) when ``path`` does not end in ``.csv``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".csv":
        with path.open("w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(["topic", "first", "second", "score", "shared", "functions"])
            for p in report.pairs:
                writer.writerow(
                    [p.topic, p.first, p.second, f"{p.score:.2f}", p.shared, "; ".join(p.functions)]
                )
        return path
    lines = [report.summary().splitlines()[0], ""]
    for p in report.pairs:
        lines.append(
            f"{p.topic}: {p.first} and {p.second}: {p.score:.2f} ({p.shared} fingerprints)"
        )
        lines += [f"    {function}" for function in p.functions]
    lines += report.skipped
    path.write_text("\n".join(lines) + "\n")
    return path


def disguise(source: str) -> str:
    """``source`` as a student who copies it might hand it in: every local variable and
    parameter renamed (``v0``, ``v1``, ...), the top-level functions in reverse order, and
    reformatted (``ast.unparse``: no comments, other line breaks and quotes). The graded
    functions keep their names (the tests call them). Used to measure :data:`THRESHOLD`."""
    tree = ast.parse(source)
    functions = [n for n in tree.body if isinstance(n, _FUNCTIONS)]
    functions += [
        m
        for c in tree.body
        if isinstance(c, ast.ClassDef)
        for m in c.body
        if isinstance(m, _FUNCTIONS)
    ]
    for function in functions:
        local = {
            a.arg
            for n in ast.walk(function)
            if isinstance(n, ast.arguments)
            for a in (
                *n.posonlyargs,
                *n.args,
                *n.kwonlyargs,
                *(x for x in (n.vararg, n.kwarg) if x),
            )
        }
        local |= {
            n.id
            for n in ast.walk(function)
            if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)
        }
        local |= {
            n.name for n in ast.walk(function) if isinstance(n, _FUNCTIONS) and n is not function
        }
        names = {name: f"v{i}" for i, name in enumerate(sorted(local))}
        for node in ast.walk(function):
            if isinstance(node, ast.Name) and node.id in names:
                node.id = names[node.id]
            elif isinstance(node, ast.arg) and node.arg in names:
                node.arg = names[node.arg]
            elif isinstance(node, _FUNCTIONS) and node is not function and node.name in names:
                node.name = names[node.name]
    places = [i for i, n in enumerate(tree.body) if isinstance(n, _FUNCTIONS)]
    for place, node in zip(places, [tree.body[i] for i in reversed(places)], strict=True):
        tree.body[place] = node
    return ast.unparse(tree) + "\n"
